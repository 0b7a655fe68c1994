"""examples/tutorial.ipynb runs from top to bottom with the project's kernel (nbclient)."""

from __future__ import annotations

import copy
from importlib import import_module
from pathlib import Path

import pytest

nbformat = pytest.importorskip("nbformat")
nbclient = pytest.importorskip("nbclient")

NOTEBOOK = Path(__file__).resolve().parents[1] / "examples" / "tutorial.ipynb"

#: cells that need entry points landing from other work: tag -> (module, name)
NEEDS = {
    "needs-certificate": ("quietloop.analysis._certificate._certificate", "robust_stability_margin"),
    "needs-tuner": ("quietloop.tuning", "tune"),
}


def missing_entry_points() -> dict[str, str]:
    """Tags whose entry point this installation lacks, with the missing name."""
    out = {}
    for tag, (module, name) in NEEDS.items():
        try:
            ok = hasattr(import_module(module), name)
        except ModuleNotFoundError:
            ok = False
        if not ok:
            out[tag] = f"{module}.{name}"
    return out


def run_notebook(path: Path, workdir: Path, skip_tags: set[str]) -> object:
    """Execute the notebook (cells tagged with ``skip_tags`` left out); returns the executed copy."""
    nb = nbformat.read(path, as_version=4)
    kept = copy.deepcopy(nb)
    kept.cells = [c for c in nb.cells if not skip_tags & set(c.get("metadata", {}).get("tags", []))]
    client = nbclient.NotebookClient(kept, kernel_name="python3", timeout=600,
                                     resources={"metadata": {"path": str(workdir)}})
    client.execute()  # raises CellExecutionError naming the failing cell
    return kept


def test_the_tutorial_is_shipped_with_outputs():
    nb = nbformat.read(NOTEBOOK, as_version=4)
    code = [c for c in nb.cells if c.cell_type == "code"]
    untagged = [c for c in code if not set(c.metadata.get("tags", [])) & set(NEEDS)]
    assert untagged and all(c.outputs for c in untagged)
    assert any(o.get("output_type") == "display_data" and "image/png" in o.get("data", {})
               for c in untagged for o in c.outputs)  # figures are there to read unexecuted


@pytest.mark.slow
def test_the_tutorial_runs(tmp_path):
    missing = missing_entry_points()
    run_notebook(NOTEBOOK, tmp_path, set(missing))
    if missing:
        pytest.skip("tutorial cells " + ", ".join(sorted(missing)) + " not run: missing entry point "
                    + ", ".join(sorted(missing.values())) + " (lands with its branch)")


if __name__ == "__main__":  # refresh the shipped outputs: python tests/test_tutorial.py
    import tempfile

    missing = missing_entry_points()
    with tempfile.TemporaryDirectory() as tmp:
        done = run_notebook(NOTEBOOK, Path(tmp), set(missing))
    full = nbformat.read(NOTEBOOK, as_version=4)
    executed = iter(done.cells)
    for cell in full.cells:
        if set(cell.get("metadata", {}).get("tags", [])) & set(missing):
            continue  # left without outputs until its entry point lands
        ran = next(executed)
        if cell.cell_type == "code":
            cell.outputs, cell.execution_count = ran.outputs, ran.execution_count
    nbformat.write(full, NOTEBOOK)
    print(f"wrote {NOTEBOOK}; not run: {sorted(missing.values()) or 'none'}")
