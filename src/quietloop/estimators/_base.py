"""What every derivative estimator provides, and what it declares to the rest of the package.

An estimator is a subclass of :class:`Estimator`, and that is all there is to add one: its
``type_name`` registers it for the scenario files (``[controller.estimator] type = ...``), its
``schema`` says the keys of its table, and its :attr:`Estimator.tunables` (each a
:class:`Tunable`) say which of its parameters the tuner searches (``[design.free]``
``"estimator.<name>"``), the certified margins scan (the scalar ones) and the designer labels and
proposes.  Simulation, certificate, deployment and analyses need only its
:meth:`Estimator.system`.
"""

from __future__ import annotations

import dataclasses
import re
from abc import ABC, abstractmethod
from dataclasses import dataclass
from typing import Any, ClassVar

from .._errors import ParameterError, ScenarioError, bad_value, invalid
from .._lib import TypeRegistry
from .._systems import DelaySystem

__all__ = ["TUNABLE_KINDS", "Estimator", "Tunable", "estimate_names", "estimator_from_dict",
           "estimator_types"]

#: how the tuner searches a parameter (:attr:`Tunable.kind`)
TUNABLE_KINDS = ("scalar", "step", "factors", "hurwitz")
#: names of the law's and the filter's own margin parameters, which no estimator parameter may take
_LAW_NAMES = re.compile(r"alpha|mu|sigma\d+")

#: the estimator types of the scenario files, filled by Estimator.__init_subclass__
ESTIMATOR_TYPES: TypeRegistry[Estimator] = TypeRegistry("estimator")


def estimate_names(order: int) -> list[str]:
    """Output names ``ybar0 .. ybar{order-1}`` (``ybar_i`` estimates the i-th derivative).

    Parameters
    ----------
    order : int
        Number of estimates.

    Returns
    -------
    list of str
    """
    return [f"ybar{i}" for i in range(order)]


@dataclass(frozen=True)
class Tunable:
    """One parameter of an estimator that the tuner may search, as the estimator declares it.

    Parameters
    ----------
    name : str
        The estimator's attribute (a dataclass field) and the key of its file table, e.g.
        ``"h"``; ``[design.free]`` names it ``"estimator.<name>"``.
    kind : {"scalar", "step", "factors", "hurwitz"}, optional
        How it is searched.  ``"scalar"``: a positive number, log-uniform between the bounds of
        ``[design.free]``; the certified margins scan it too (``certified_margin(..., name)``).
        ``"step"``: the same for a time step, rounded to a multiple of the sample time ``Ts``
        of ``[design.constraints]`` (else of 1e-7 s) so that its delays share a grid.
        ``"factors"``: an array of positive numbers (any shape), each entry log-uniform between
        the bounds times its start value (the bounds are factors, ``0 < lower <= 1 <= upper``).
        ``"hurwitz"``: the coefficients ``a_1..a_n`` of a Hurwitz polynomial
        ``lambda^n + a_1 lambda^(n-1) + ... + a_n``, searched through the parameters of its
        real factors (the bounds are factors on those): every point stays Hurwitz.
    label : str, optional
        What the designer page writes next to it (default: ``name``).
    proposed : (float, float), optional
        Factors on its value between which the designer's proposed ``[design]`` table frees it
        (a scalar only; default: not freed there).

    Raises
    ------
    ParameterError
        For an unknown kind, a name that is not an identifier, or proposed factors that do
        not satisfy ``0 < lower <= 1 <= upper``.
    """

    name: str
    kind: str = "scalar"
    label: str | None = None
    proposed: tuple[float, float] | None = None

    def __post_init__(self) -> None:
        if not isinstance(self.name, str) or not self.name.isidentifier():
            raise bad_value("name", self.name, "is not an identifier",
                            "name the estimator's attribute, e.g. 'h'")
        if self.kind not in TUNABLE_KINDS:
            raise bad_value("kind", self.kind, "is not a kind of tunable parameter",
                            f"use one of {list(TUNABLE_KINDS)}")
        if self.proposed is not None:
            lo, hi = self.proposed
            if not (self.scalar and 0 < lo <= 1 <= hi):
                raise bad_value("proposed", self.proposed, "must be factors 0 < lower <= 1 <= "
                                "upper on a scalar parameter", "write e.g. (0.25, 4.0), or None")

    @property
    def key(self) -> str:
        """Its name in ``[design.free]``: ``"estimator.<name>"``."""
        return f"estimator.{self.name}"

    @property
    def scalar(self) -> bool:
        """True for one number (``"scalar"`` or ``"step"``), False for an array."""
        return self.kind in ("scalar", "step")


def _check_tunables(cls: type[Estimator]) -> None:
    """Refuse declarations that the tuner or the margins would misread."""
    names = [t.name for t in cls.tunables]
    if len(set(names)) != len(names) or not all(isinstance(t, Tunable) for t in cls.tunables):
        raise bad_value(f"{cls.__name__}.tunables", names, "are not distinct Tunable entries",
                        "declare each parameter once, as a Tunable")
    for t in cls.tunables:
        if t.scalar and _LAW_NAMES.fullmatch(t.name):
            raise bad_value(f"{cls.__name__}.tunables", t.name, "is the name of a parameter "
                            "of the law or the filter (alpha, mu, sigma<j>)",
                            "give the estimator's parameter another name")


class Estimator(ABC):
    """A linear estimator of ``yhat, yhat', ..., yhat^(order-1)``.

    Subclasses are immutable and return their dynamics as a
    :class:`~quietloop._systems._systems.DelaySystem` with input ``"yhat"`` (plus
    ``"u"`` when :attr:`uses_input`) and outputs :func:`estimate_names`.
    """

    #: number of estimates, ybar0..ybar{order-1}; must equal the plant's relative degree
    order: int

    #: the ``type`` of this estimator in scenario files (``[controller.estimator]``)
    type_name: ClassVar[str | None] = None
    #: keys of its file table other than ``type``: (key, value kind, required)
    schema: ClassVar[tuple[tuple[str, str, bool], ...]] = ()
    #: the key whose length sets the order, if any (the order otherwise comes from ``len(d)``)
    order_key: ClassVar[str | None] = None
    #: the parameters the tuner may search, the margins scan and the designer labels (:class:`Tunable`)
    tunables: ClassVar[tuple[Tunable, ...]] = ()

    def __init_subclass__(cls, **kwargs: Any) -> None:
        super().__init_subclass__(**kwargs)
        _check_tunables(cls)
        ESTIMATOR_TYPES.add(cls)

    @classmethod
    def tunable(cls, name: str) -> Tunable | None:
        """The declaration of the parameter ``name`` (None when it is not tunable).

        Parameters
        ----------
        name : str
            The parameter's attribute name, e.g. ``"h"``.

        Returns
        -------
        Tunable or None
        """
        return next((t for t in cls.tunables if t.name == name), None)

    @classmethod
    def margin_parameters(cls) -> tuple[str, ...]:
        """The parameters whose certified margin can be searched: the scalar tunables.

        Returns
        -------
        tuple of str
            E.g. ``("h",)`` for the delayed differences, ``("ell",)`` for the observers.
        """
        return tuple(t.name for t in cls.tunables if t.scalar)

    def with_parameters(self, **values: Any) -> Estimator:
        """The same estimator with some parameters changed (validated again).

        Parameters
        ----------
        **values
            New values by attribute name, e.g. ``h=0.04``.

        Returns
        -------
        Estimator

        Raises
        ------
        ParameterError
            If the estimator is not a dataclass (override this method then), or a new
            value is refused by its constructor.
        """
        if not dataclasses.is_dataclass(self):
            raise ParameterError(invalid("estimator", type(self).__name__, "is not a dataclass, "
                                         "so its parameters cannot be replaced",
                                         "make it a frozen dataclass, or override with_parameters"))
        return dataclasses.replace(self, **values)

    @property
    def largest_delay(self) -> float:
        """The longest delay of :meth:`system` in seconds (0 for a delay-free estimator)."""
        tau = self.system().tau
        return float(max(tau)) if len(tau) else 0.0

    def to_dict(self, plant_k: float | None = None) -> dict[str, Any]:
        """The ``[controller.estimator]`` table of this estimator.

        Parameters
        ----------
        plant_k : float, optional
            The plant's high-frequency gain; parameters equal to their
            plant-derived default are left out.

        Returns
        -------
        dict

        Raises
        ------
        ScenarioError
            For an estimator type without a file form.
        """
        raise ScenarioError(invalid("controller.estimator", type(self).__name__, "cannot be "
                                    "written to a scenario file",
                                    f"use one of the types {sorted(ESTIMATOR_TYPES)}"))

    @classmethod
    def from_dict(cls, data: dict[str, Any], *, order: int, k: float = 1.0) -> Estimator:
        """Build the estimator from its file table.

        Parameters
        ----------
        data : dict
            Keys of :attr:`schema` (``type`` ignored), values of the right kinds.
        order : int
            Number of estimates (``len(d)`` of the law).
        k : float, optional
            The plant's high-frequency gain (a default for estimators that use it).

        Returns
        -------
        Estimator
        """
        return cls(order=order, **{key: v for key, v in data.items() if key != "type"})

    @property
    def uses_input(self) -> bool:
        """True when the estimator also reads the control input ``u``."""
        return False

    @abstractmethod
    def system(self, name: str = "estimator") -> DelaySystem:
        """The estimator as a DelaySystem.

        Parameters
        ----------
        name : str, optional
            Name of the returned system.
        """

    @abstractmethod
    def describe(self) -> dict:
        """JSON-able description (type, parameters and order) used in fingerprints."""


def estimator_types() -> dict[str, type[Estimator]]:
    """The estimator types that scenario files can hold: ``type_name -> class``.

    Returns
    -------
    dict
        A copy of the registry.
    """
    return ESTIMATOR_TYPES.as_dict()


def estimator_from_dict(data: dict[str, Any], *, order: int, k: float = 1.0) -> Estimator:
    """The estimator of a ``[controller.estimator]`` table, looked up by its ``type``.

    Parameters
    ----------
    data : dict
        ``{"type": type_name, ...}``.
    order : int
        Number of estimates.
    k : float, optional
        The plant's high-frequency gain.

    Returns
    -------
    Estimator

    Raises
    ------
    ScenarioError
        For an unknown ``type``.
    """
    return ESTIMATOR_TYPES.get(data.get("type")).from_dict(data, order=order, k=k)
