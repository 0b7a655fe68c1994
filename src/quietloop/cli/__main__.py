"""``python -m quietloop.cli``: the ``quietloop`` command line."""

from ._main import main

raise SystemExit(main())
