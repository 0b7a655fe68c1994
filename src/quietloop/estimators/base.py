"""What every derivative estimator provides."""

from __future__ import annotations

from abc import ABC, abstractmethod

from ..systems import DelaySystem

__all__ = ["Estimator", "estimate_names"]


def estimate_names(order: int) -> list[str]:
    """Output names ``ybar0 .. ybar{order-1}`` (``ybar_i`` estimates the i-th derivative)."""
    return [f"ybar{i}" for i in range(order)]


class Estimator(ABC):
    """A linear estimator of ``yhat, yhat', ..., yhat^(order-1)``.

    Subclasses are immutable and return their dynamics as a
    :class:`~quietloop.systems.DelaySystem` with input ``"yhat"`` (plus
    ``"u"`` when :attr:`uses_input`) and outputs :func:`estimate_names`.
    """

    #: number of estimates, ybar0..ybar{order-1}; must equal the plant's relative degree
    order: int

    @property
    def uses_input(self) -> bool:
        """True when the estimator also reads the control input ``u``."""
        return False

    @abstractmethod
    def system(self, name: str = "estimator") -> DelaySystem:
        """The estimator as a DelaySystem."""

    @abstractmethod
    def describe(self) -> dict:
        """JSON-able description (type and parameters)."""
