"""Starting the designer: ``quietloop designer [FILE]`` (a local server), ``ql.designer()`` (a notebook)."""

from __future__ import annotations

import sys
import tomllib
from collections.abc import Callable
from os import PathLike
from pathlib import Path
from typing import Any

from .._errors import ScenarioError, invalid
from .._scenario import Scenario
from ._state import DesignState

__all__ = ["DEFAULT_SCENARIO", "designer", "load_state", "serve"]

#: what the page opens without a file: the paper's r = 5 design (Table 1, row 4) with its box
DEFAULT_SCENARIO = "table1_proposed_r5"


def _require_panel() -> None:
    try:
        import panel  # noqa: F401
    except ImportError as exc:  # pragma: no cover - panel is in the test extra
        raise ScenarioError(invalid("designer", None, f"needs Panel, which is not installed ({exc})",
                                    'install it: pip install "quietloop[designer]"')) from None


def load_state(source: str | PathLike | Scenario | DesignState | None = None) -> DesignState:
    """The design a page starts from.

    Parameters
    ----------
    source : path, str, Scenario or DesignState, optional
        A scenario TOML file (with or without ``[design]``), the name of a packaged scenario,
        a Scenario, or a state (copied).  Default: :data:`DEFAULT_SCENARIO`.  Only the file
        named here is read.

    Returns
    -------
    DesignState

    Raises
    ------
    ScenarioError
        For a file that cannot be read or is not a valid scenario (the loader's message).
    """
    from .._scenario import PACKAGED_SCENARIOS, load_scenario

    if isinstance(source, DesignState):
        return source.copy()
    if isinstance(source, Scenario):
        return DesignState.from_scenario(source)
    name = DEFAULT_SCENARIO if source is None else source
    path = Path(name)
    if not path.exists() and str(name) in PACKAGED_SCENARIOS:
        path = PACKAGED_SCENARIOS[str(name)]
    scenario = load_scenario(path)  # reads the file, resolves its sampled signals' paths
    design = tomllib.loads(path.read_text(encoding="utf-8")).get("design")
    return DesignState.from_scenario(scenario, design, source=str(name))


def _warm_up(state: DesignState) -> None:
    """Start the workers' forkserver and compute the float panels once, so that the first page
    waits neither for the package's imports nor for compiled code."""
    from ._compute import float_panels
    from ._jobs import warm_up

    warm_up()

    try:
        float_panels(state.scenario(), state.band())
    except Exception:  # a bad start file is reported by the page itself
        pass


def designer(scenario: str | PathLike | Scenario | DesignState | None = None, **kwargs: Any) -> Any:
    """The designer page as a Panel object, for a notebook cell (``ql.designer(scenario)``).

    Parameters
    ----------
    scenario : path, str, Scenario or DesignState, optional
        What to start from (see :func:`load_state`; default the paper's r = 5 design).
    **kwargs
        Passed to :class:`~quietloop.designer._app.DesignerApp` (``debounce``, ``worker``).

    Returns
    -------
    panel.layout.Row
        Displayed by the notebook; its ``app`` attribute is the
        :class:`~quietloop.designer._app.DesignerApp`.

    Raises
    ------
    ScenarioError
        Without Panel (install ``quietloop[designer]``) or for a bad scenario.
    """
    _require_panel()
    import panel as pn

    from ._app import DesignerApp

    pn.extension()
    app = DesignerApp(load_state(scenario), **kwargs)
    layout = app.layout
    layout.app = app
    return layout


def serve(scenario: str | PathLike | Scenario | DesignState | None = None, *, port: int = 5006,
          address: str = "127.0.0.1", open_browser: bool = True,
          announce: Callable[[str], None] | None = None, start: bool = True) -> Any:
    """Serve the designer on ``http://address:port/`` (one independent page per browser tab).

    Parameters
    ----------
    scenario : path, str, Scenario or DesignState, optional
        What every new page starts from (see :func:`load_state`); a URL query
        (``?alpha=7&h=0.05``) changes it per page.
    port : int, optional
        TCP port (0: any free port).
    address : str, optional
        Interface to bind; the default accepts connections from this machine only.
    open_browser : bool, optional
        Open the page in the default browser.
    announce : callable, optional
        Receives the URL line (default: print it to stdout).
    start : bool, optional
        Run the server until interrupted (default); False: return it started but without
        running its event loop (tests).

    Returns
    -------
    bokeh.server.server.Server

    Raises
    ------
    ScenarioError
        Without Panel, or for a bad start scenario.
    """
    _require_panel()
    import panel as pn

    from ._app import DesignerApp

    base = load_state(scenario)
    _warm_up(base)

    def page() -> Any:
        args = {k: [v.decode("utf-8", "replace") for v in vals]
                for k, vals in (pn.state.session_args or {}).items()}
        return DesignerApp(base.copy(), query=args).page()

    if not port:  # a free port, so that the websocket can be limited to this page's origin
        import socket

        with socket.socket() as sock:
            sock.bind((address, 0))
            port = sock.getsockname()[1]
    origins = [f"{address}:{port}", f"localhost:{port}"]
    server = pn.serve({"/": page}, port=port, address=address, show=False, start=False,
                      title="quietloop designer", websocket_origin=origins, threaded=False)
    server.start()
    url = f"http://{address}:{server.port}/"
    (announce or (lambda line: print(line, flush=True)))(
        f"quietloop designer: serving {base.data.get('name')} on {url} (Ctrl-C stops it)")
    if open_browser:
        import webbrowser

        server.io_loop.add_callback(webbrowser.open, url)
    if start:
        try:
            server.io_loop.start()
        except KeyboardInterrupt:  # pragma: no cover - interactive
            print("quietloop designer: stopped", file=sys.stderr)
        finally:
            server.stop()
    return server
