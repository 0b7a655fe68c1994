"""What every derivative estimator provides."""

from __future__ import annotations

from abc import ABC, abstractmethod
from typing import Any, ClassVar

from .._errors import ScenarioError, invalid
from .._registry import TypeRegistry
from .._systems import DelaySystem

__all__ = ["Estimator", "estimate_names", "estimator_from_dict", "estimator_types"]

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


class Estimator(ABC):
    """A linear estimator of ``yhat, yhat', ..., yhat^(order-1)``.

    Subclasses are immutable and return their dynamics as a
    :class:`~quietloop._systems.DelaySystem` with input ``"yhat"`` (plus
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

    def __init_subclass__(cls, **kwargs: Any) -> None:
        super().__init_subclass__(**kwargs)
        ESTIMATOR_TYPES.add(cls)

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
