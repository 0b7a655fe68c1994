"""The simulator's kept store: bounded, least recently used dropped first, built once."""

from __future__ import annotations

import threading

from quietloop.simulation._lru import KeptLRU


def test_the_least_recently_used_entry_is_dropped_and_a_kept_one_is_not_rebuilt():
    built = []

    def make(k):
        built.append(k)
        return k * 10

    kept = KeptLRU(2)
    assert kept.get("a", lambda: make(1)) == 10 and kept.get("b", lambda: make(2)) == 20
    assert kept.get("a", lambda: make(99)) == 10  # kept: not rebuilt, and now the most recent
    assert kept.get("c", lambda: make(3)) == 30  # drops b, the least recently used
    assert len(kept) == 2
    assert kept.get("a", lambda: make(99)) == 10
    assert kept.get("b", lambda: make(4)) == 40  # b was dropped: built again
    assert built == [1, 2, 3, 4]
    kept.clear()
    assert len(kept) == 0


def test_threads_see_one_value_per_key_and_the_bound_holds():
    kept = KeptLRU(8)
    seen: list[tuple[int, int]] = []

    def work(t):
        for i in range(200):
            k = (i * 7 + t) % 12
            seen.append((k, kept.get(k, lambda k=k: k * k)))

    threads = [threading.Thread(target=work, args=(t,)) for t in range(6)]
    for th in threads:
        th.start()
    for th in threads:
        th.join()
    assert all(v == k * k for k, v in seen) and len(seen) == 1200
    assert len(kept) <= 8
