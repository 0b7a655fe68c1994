"""The witness of a certificate: a member of the (scaled) box shown unstable, and how.

A :class:`Witness` is what the upper end of ``m*`` (or of ``beta*``) rests on: a member of the
box scaled by :attr:`~Witness.scale` about the reference point whose characteristic function has
a zero right of the certificate's line.  It is built where the certificate finds it (the value
sets' critical point, :mod:`~quietloop.analysis._characteristic._exclusion`, whose records
:meth:`Witness.from_dict` reads; the search of
:mod:`~quietloop.analysis._certificate._member_search`; the subdivision) and written to JSON by
:meth:`Witness.to_dict`, the ``witness`` record of ``quietloop certify --json``
(``docs/schema/certify.schema.json``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

from ..._errors import ParameterError, invalid

__all__ = ["Witness", "witness_or_none"]


@dataclass(frozen=True, kw_only=True)
class Witness:
    """A member of the box (scaled by :attr:`scale`) with a zero right of the certificate's line.

    Attributes
    ----------
    params : dict of str to float
        The member's parameter values, in the box's name order.
    root : complex or None
        Its zero right of the line, refined by Newton (floats); None for the reference member
        itself (scale 0), whose zeros right of the line are counted, not located.
    scale : float
        The scale of the box about its reference point that holds the member (0: the
        reference member); the upper end of ``m*`` it gives.
    root_radius : float or None
        Half-side of the square about :attr:`root` that holds a zero of the member, proved in
        ball arithmetic (Krawczyk); None when that proof did not succeed, and always without a
        :attr:`root`.
    proved : bool
        True when the member's unstable zero is proved in ball arithmetic: within
        :attr:`root_radius` of :attr:`root`, or, for the reference member, its zero count right
        of the line by the argument principle on certified intervals.
    abscissa : float or None
        The member's spectral abscissa from its rightmost characteristic roots (1/s), an
        independent check asked for with ``witness_roots=True`` (or a margin's confirmation);
        None when not asked for, NaN where the roots could not be certified.
    found_by : str or None
        How a nonlinear family's witness was found (``"search over N members"``,
        ``"subdivision: the centre of a piece"``); None for the value sets' witness.
    """

    params: dict[str, float]
    root: complex | None = None
    scale: float
    root_radius: float | None = None
    proved: bool
    abscissa: float | None = None
    found_by: str | None = None

    def __post_init__(self) -> None:
        if self.root is None and self.root_radius is not None:
            raise ParameterError(invalid("root_radius", self.root_radius,
                                         "is the radius about a root, and there is no root",
                                         "give the root, or root_radius=None"))
        put = object.__setattr__
        put(self, "params", {str(k): float(v) for k, v in self.params.items()})
        put(self, "scale", float(self.scale))
        put(self, "proved", bool(self.proved))
        if self.root is not None:
            put(self, "root", complex(self.root))
        if self.root_radius is not None:
            put(self, "root_radius", float(self.root_radius))
        if self.abscissa is not None:
            put(self, "abscissa", float(self.abscissa))

    def to_dict(self) -> dict[str, Any]:
        """The JSON record (``docs/schema/certify.schema.json``'s ``witness``).

        Returns
        -------
        dict
            ``params``, ``root`` (``[re, im]`` or None), ``scale``, ``root_radius`` (only with a
            root), ``proved``, ``abscissa`` and, where set, ``found_by``, in that order.  Numbers
            are kept as they are (a NaN abscissa included): the strict JSON writer writes a
            number that is not finite as null.
        """
        out: dict[str, Any] = {"params": dict(self.params),
                               "root": None if self.root is None else [self.root.real,
                                                                       self.root.imag],
                               "scale": self.scale}
        if self.root is not None:
            out["root_radius"] = self.root_radius
        out.update(proved=self.proved, abscissa=self.abscissa)
        if self.found_by is not None:
            out["found_by"] = self.found_by
        return out

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> Witness:
        """The witness of a record as :meth:`to_dict` writes it (and the certificate's kernels).

        Parameters
        ----------
        data : dict
            ``params``, ``scale`` and ``proved``; optionally ``root`` (``[re, im]``),
            ``root_radius``, ``abscissa`` and ``found_by``.

        Returns
        -------
        Witness

        Raises
        ------
        ParameterError
            When a required key is missing, or ``root_radius`` is given without a root.
        """
        missing = [key for key in ("params", "scale", "proved") if key not in data]
        if missing:
            raise ParameterError(invalid("witness", sorted(data), f"lacks {', '.join(missing)}",
                                         "give params, scale and proved"))
        root = data.get("root")
        return cls(params=data["params"], root=None if root is None else complex(*root),
                   scale=data["scale"], root_radius=data.get("root_radius"),
                   proved=data["proved"], abscissa=data.get("abscissa"),
                   found_by=data.get("found_by"))

    @property
    def finite_abscissa(self) -> bool:
        """True when :attr:`abscissa` was computed and is a finite number."""
        return self.abscissa is not None and math.isfinite(self.abscissa)


def witness_or_none(record: dict[str, Any] | None) -> Witness | None:
    """:meth:`Witness.from_dict` of a record that may be None (no witness).

    Parameters
    ----------
    record : dict or None

    Returns
    -------
    Witness or None
    """
    return None if record is None else Witness.from_dict(record)
