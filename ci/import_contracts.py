"""An import-linter contract of the project: packages talk through their faces.

``type = "faces"``: a module outside a package ``quietloop.X`` may import ``quietloop.X``
itself (its ``__init__``: the names it exports), never a module inside it
(``quietloop.X._y`` or ``quietloop.X.sub``).  Inside a package anything goes (the other
contracts keep it acyclic and layered).  Registered in ``pyproject.toml``'s
``[tool.importlinter]`` as ``contract_types = ["faces: ci.import_contracts.FacesContract"]``;
``lint-imports`` puts the working directory on the path, so run it from the repository root.
"""

from __future__ import annotations

from typing import Any

from importlinter.application import output
from importlinter.domain import fields
from importlinter.domain.contract import Contract, ContractCheck


class FacesContract(Contract):
    """Between the children of ``root``, import only a package's face.

    Options
    -------
    root : module
        The package whose child packages are checked (e.g. ``quietloop``).
    """

    type_name = "faces"

    root = fields.ModuleField()

    def check(self, graph: Any, verbose: bool, **kwargs: Any) -> ContractCheck:
        root = self.root.name  # type: ignore[attr-defined]
        packages = sorted(child for child in graph.find_children(root)
                          if graph.find_children(child))
        broken = []
        for package in packages:
            inside = graph.find_descendants(package)
            for imported in sorted(inside):
                for importer in sorted(graph.find_modules_that_directly_import(imported)):
                    if importer == package or importer.startswith(package + "."):
                        continue
                    for d in graph.get_import_details(importer=importer, imported=imported):
                        broken.append((importer, imported, package, d["line_number"],
                                       d["line_contents"]))
        return ContractCheck(kept=not broken, metadata={"broken": broken})

    def render_broken_contract(self, check: ContractCheck) -> None:
        for importer, imported, package, line, text in check.metadata["broken"]:
            output.print_error(f"{importer} imports {imported} (line {line}: {text}); "
                               f"import it from {package} (add the name to its face)",
                               bold=False)
        output.new_line()
