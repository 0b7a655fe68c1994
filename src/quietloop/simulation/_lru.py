"""A small keyed store for what the simulator keeps between calls (:mod:`._kept` lists them).

``functools.lru_cache`` needs hashable arguments; the simulator's entries are keyed on the
bytes of arrays (a loop's matrices, its input tones), computed by the caller.  :class:`KeptLRU`
holds at most ``size`` of them, drops the least recently used first, and keeps its
bookkeeping whole when threads use it at once (a design page's server simulates from several).
"""

from __future__ import annotations

import threading
from collections import OrderedDict
from collections.abc import Callable, Hashable
from typing import Any

__all__ = ["KeptLRU"]


class KeptLRU:
    """At most ``size`` values by key, least recently used dropped first, thread-safe.

    Parameters
    ----------
    size : int
        Entries kept at most.
    """

    def __init__(self, size: int) -> None:
        self.size = int(size)
        self._items: OrderedDict[Hashable, Any] = OrderedDict()
        self._lock = threading.Lock()

    def get(self, key: Hashable, build: Callable[[], Any]) -> Any:
        """The value kept for ``key``, else ``build()`` (called without the lock held: two
        threads may both build a missing entry, and either result is the same value)."""
        with self._lock:
            if key in self._items:
                self._items.move_to_end(key)
                return self._items[key]
        value = build()
        with self._lock:
            self._items[key] = value
            self._items.move_to_end(key)
            while len(self._items) > self.size:
                self._items.popitem(last=False)
        return value

    def clear(self) -> None:
        """Drop every entry."""
        with self._lock:
            self._items.clear()

    def __len__(self) -> int:
        return len(self._items)
