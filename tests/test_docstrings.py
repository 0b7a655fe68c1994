"""Every public function and method documents each of its parameters (numpydoc), as python-control does.

"Public" is what a user reaches: the ``__all__`` of the package and of its subpackages, and the
public methods of the classes listed there.
"""

from __future__ import annotations

import importlib
import inspect
import warnings

import pytest
from numpydoc.docscrape import FunctionDoc

PUBLIC_MODULES = [
    "quietloop", "quietloop.analysis", "quietloop.simulation", "quietloop.estimators",
    "quietloop.tuning", "quietloop.campaign", "quietloop.deploy", "quietloop.app", "quietloop.designer",
    "quietloop.cli",
]


def _public_callables() -> dict[str, object]:
    found: dict[str, object] = {}
    for name in PUBLIC_MODULES:
        mod = importlib.import_module(name)
        for attr in mod.__all__:
            obj = getattr(mod, attr, None)
            if inspect.isfunction(obj):
                found.setdefault(f"{obj.__module__}.{obj.__qualname__}", obj)
            elif inspect.isclass(obj) and obj.__module__.startswith("quietloop"):
                for meth_name, meth in vars(obj).items():
                    if meth_name.startswith("_"):
                        continue
                    fn = meth.__func__ if isinstance(meth, classmethod | staticmethod) else meth
                    if inspect.isfunction(fn):
                        found.setdefault(f"{obj.__module__}.{obj.__qualname__}.{meth_name}", fn)
    return found


CALLABLES = _public_callables()


def _parameters(fn: object) -> list[str]:
    skip = {"self", "cls"}
    return [("*" if p.kind is p.VAR_POSITIONAL else "**" if p.kind is p.VAR_KEYWORD else "") + p.name
            for p in inspect.signature(fn).parameters.values() if p.name not in skip]


def _documented(fn: object) -> set[str]:
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # numpydoc warns about unknown sections; we check names
        doc = FunctionDoc(fn)
    names = set()
    for section in ("Parameters", "Other Parameters"):
        for p in doc[section]:
            names |= {n.strip().lstrip("*") for n in p.name.split(",")}
    return names


def test_there_is_something_to_check():
    assert len(CALLABLES) > 150


@pytest.mark.parametrize("qualname", sorted(CALLABLES))
def test_every_parameter_is_documented(qualname):
    fn = CALLABLES[qualname]
    missing = [p for p in _parameters(fn) if p.lstrip("*") not in _documented(fn)]
    assert not missing, f"{qualname} does not document {missing} in its Parameters section"


def test_the_check_catches_an_undocumented_parameter():
    def f(a: int, b: int, *rest: int, **kw: int) -> None:
        """Do nothing.

        Parameters
        ----------
        a : int
            Documented.
        *rest : int
            Documented too.
        """

    assert [p for p in _parameters(f) if p.lstrip("*") not in _documented(f)] == ["b", "**kw"]
