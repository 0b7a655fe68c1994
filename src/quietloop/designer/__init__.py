"""The interactive design page: ``quietloop designer [FILE]``, or ``ql.designer(scenario)`` in a notebook.

Load a scenario, move the design parameters (alpha, D, the estimator's own parameters, r,
mu, sigma, the noise band) and see at once, as float estimates that say so: the margin curve
m*(omega) with its critical frequency, the value set there with the origin, the noise gains
``|w -> e_i(j omega)|`` and ``|w -> u(j omega)|`` at the nominal plant and worst over the
box, the time response at the nominal plant and at the box corner the certificate's witness
points to, and the certificate's verdict line.  When the inputs rest, the rigorous
certificate runs in the background and replaces the estimate with the verdict of
``quietloop certify``.  The page tunes (``quietloop tune`` on its ``[design]`` table, with a
progress bar and a cancel button) and exports the scenario TOML, the certificate JSON and
the C controller; the design parameters live in the URL query (``?alpha=7&h=0.05``).

The page is built with Panel (HoloViz, on Bokeh), an optional dependency: install
``quietloop[designer]``.  Importing this package does not import Panel.

* :func:`serve` — the local server (binds 127.0.0.1, one independent page per tab);
* :func:`designer` — the page in a notebook cell;
* :class:`DesignState` — the page's state without a browser: the design parameters by name,
  the URL query, the scenario TOML;
* :func:`float_panels` (:class:`FloatPanels`) — what the live panels show, from the
  package's own functions.

``ql.designer`` is this package, and calling it calls :func:`designer`:
``ql.designer(scenario)`` shows the page in a notebook, ``ql.designer.serve()`` serves it.
"""

import sys as _sys
import types as _types

from ._compute import FloatPanels, float_panels, verdict_head
from ._params import Parameter
from ._serve import DEFAULT_SCENARIO, designer, load_state, serve
from ._state import DesignState

__all__ = ["DEFAULT_SCENARIO", "DesignState", "FloatPanels", "Parameter", "designer", "float_panels",
           "load_state", "serve", "verdict_head"]


class _CallableModule(_types.ModuleType):
    """This package, callable: ``ql.designer(scenario)`` is :func:`designer`."""

    def __call__(self, *args: object, **kwargs: object) -> object:
        return designer(*args, **kwargs)


_sys.modules[__name__].__class__ = _CallableModule
