"""The on-disk campaign store: one SQLite file (standard library), written chunk by chunk.

Tables
------
``meta(key, value)``
    ``format``, ``name``, ``scenario_json``, ``scenario_hash``, ``campaign_json``,
    ``campaign_hash``, ``code_version``, ``seed``, ``samples``, ``n_points``,
    ``n_chunks``, ``order``, ``box_names``, ``grid_keys``, ``created``.
``runs(run_id, started, finished, executor, pid, code_version)``
    One row per invocation of :func:`~quietloop.campaign.run_campaign`.
``chunks(chunk, start, stop, run_id, worker, finished)``
    One row per *completed* chunk, with the run and the worker that computed it.
``results``
    Columns ``idx, chunk, grid_index, <box names>, <grid keys>, status, stable,
    sup_z<i>, sup_e<i>, sup_u, growth_rate, t_end, message``.
    One row per point (``idx`` is the primary key: no point is stored twice);
    grid values are JSON text, NaN is stored as NULL.
``trajectories(idx, data)``
    ``numpy.savez_compressed`` bytes, only when the campaign keeps trajectories.

A chunk's ``chunks`` row, its results and its trajectories are committed in
one transaction (WAL journal), so a process killed at any moment leaves
whole chunks only; resuming skips the chunks listed in ``chunks``.  While a
run writes to a store it holds an advisory lock (``flock``) on the file, so a
second run on the same store is refused instead of duplicating work.
"""

from __future__ import annotations

import json
import os
import sqlite3
import time
from collections.abc import Iterable, Mapping
from dataclasses import dataclass, field
from os import PathLike
from pathlib import Path
from types import MappingProxyType
from typing import Any

import numpy as np

from .._errors import ParameterError, QuietloopError, ScenarioError, invalid
from .._version import __version__
from ._point import result_fields
from ._spec import Campaign, Chunk

try:  # POSIX only; elsewhere two runs on one store are not detected
    import fcntl
except ImportError:  # pragma: no cover
    fcntl = None  # type: ignore[assignment]

__all__ = ["CampaignStore", "StoreContents", "check_store", "load_trajectory", "read_store"]

FORMAT = "quietloop-campaign-store/1"
_TABLES = ("meta", "runs", "chunks", "results", "trajectories")
_FIX = "give another --store path, or pass --overwrite to replace it"


def _q(name: str) -> str:
    """A quoted SQL identifier."""
    return '"' + name.replace('"', '""') + '"'


def _columns(campaign: Campaign) -> list[tuple[str, str]]:
    """(name, SQL type) of the results columns after idx and chunk."""
    cols = [("grid_index", "INTEGER NOT NULL")]
    cols += [(n, "REAL") for n in campaign.box_names]
    cols += [(k, "TEXT") for k in campaign.grid_keys]
    cols += [("status", "TEXT NOT NULL"), ("stable", "INTEGER NOT NULL")]
    cols += [(n, "REAL") for n in result_fields(campaign.order)]
    cols += [("message", "TEXT")]
    return cols


def _meta(campaign: Campaign) -> dict[str, str]:
    return {
        "format": FORMAT, "name": campaign.name, "scenario_json": campaign.scenario_json,
        "scenario_hash": campaign.scenario_hash,
        "campaign_json": json.dumps(campaign.to_dict(), sort_keys=True),
        "campaign_hash": campaign.campaign_hash, "code_version": __version__,
        "seed": str(campaign.seed), "samples": str(campaign.samples),
        "n_points": str(campaign.n_points), "n_chunks": str(campaign.n_chunks),
        "order": str(campaign.order), "box_names": json.dumps(list(campaign.box_names)),
        "grid_keys": json.dumps(list(campaign.grid_keys)), "created": repr(time.time()),
    }


def _not_a_store(path: Path, why: str) -> ParameterError:
    return ParameterError(invalid("store", str(path), f"is not a usable quietloop campaign "
                                  f"store ({why})", _FIX))


def _table_names(conn: sqlite3.Connection, path: Path) -> set[str]:
    """Tables of an open SQLite file (checked for damage first)."""
    try:
        check = conn.execute("PRAGMA quick_check").fetchone()[0]
        names = {r[0] for r in conn.execute("SELECT name FROM sqlite_master WHERE type='table'")}
    except sqlite3.DatabaseError as exc:
        raise _not_a_store(path, f"SQLite says: {exc}") from exc
    if check != "ok":
        raise _not_a_store(path, f"the file is damaged: {check}")
    return names


def _read_meta(conn: sqlite3.Connection, path: Path) -> dict[str, str]:
    """Meta of an open store; raises a clear error for a damaged or foreign file."""
    names = _table_names(conn, path)
    missing = [t for t in _TABLES if t not in names]
    if missing:
        raise _not_a_store(path, f"it lacks the tables {missing}")
    try:
        meta = dict(conn.execute("SELECT key, value FROM meta").fetchall())
    except sqlite3.DatabaseError as exc:
        raise _not_a_store(path, f"SQLite says: {exc}") from exc
    if meta.get("format") != FORMAT:
        raise _not_a_store(path, f"format {meta.get('format')!r}, expected {FORMAT!r}")
    return meta


def _check_meta(meta: Mapping[str, str], campaign: Campaign, path: Path) -> None:
    """Refuse to mix results of another scenario, campaign or code version."""
    fix = "use a new --store path or --overwrite"
    if meta.get("scenario_hash") != campaign.scenario_hash:
        old, new = json.loads(meta.get("scenario_json", "{}")), campaign.scenario
        diff = sorted(k for k in set(old) | set(new) if old.get(k) != new.get(k))
        raise ScenarioError(f"store {path} was made for a different scenario (keys that differ: "
                            f"{diff}); its results cannot be mixed with this campaign's. "
                            f"Fix: {fix}.")
    if meta.get("campaign_hash") != campaign.campaign_hash:
        old = json.loads(meta.get("campaign_json", "{}"))
        new = campaign.to_dict()
        diff = {k: (old.get(k), new.get(k)) for k in sorted(set(old) | set(new))
                if old.get(k) != new.get(k)}
        raise ScenarioError(f"store {path} was made for a different campaign (stored vs now: "
                            f"{diff}); its results cannot be mixed with this campaign's. "
                            f"Fix: {fix}.")
    if meta.get("code_version") != __version__:
        raise ScenarioError(f"store {path} was made by quietloop {meta.get('code_version')}, "
                            f"this is {__version__}: results of two code versions would be mixed. "
                            f"Fix: {fix}.")


def _writable_target(path: Path) -> None:
    if path.is_dir():
        raise ParameterError(invalid("store", str(path), "is a folder", "give a file path, "
                                     "e.g. out/campaign.sqlite"))
    ancestor = path.parent
    while not ancestor.exists() and ancestor != ancestor.parent:
        ancestor = ancestor.parent
    if not ancestor.is_dir():
        raise ParameterError(invalid("store", str(path), f"cannot be created: {ancestor} is not "
                                     "a folder", "give a path inside a writable folder"))
    if not os.access(ancestor, os.W_OK | os.X_OK):
        raise ParameterError(invalid("store", str(path), f"cannot be created: the folder "
                                     f"{ancestor} is not writable", "give a path inside a "
                                     "writable folder"))
    if path.exists() and not os.access(path, os.R_OK | os.W_OK):
        raise ParameterError(invalid("store", str(path), "exists but is not readable and "
                                     "writable", "fix its permissions or give another --store"))


def check_store(path: str | PathLike, campaign: Campaign, overwrite: bool = False) -> None:
    """Check, without creating anything, that a store can be created or resumed for ``campaign``.

    Parameters
    ----------
    path : path
        The store file (SQLite).
    campaign : Campaign
        The campaign to run into it.
    overwrite : bool, optional
        Allow replacing a store of another campaign.

    Raises
    ------
    ParameterError
        If the path is not writable or the file is not a campaign store.
    ScenarioError
        If the store belongs to another scenario, campaign or code version.
    """
    p = Path(path)
    _writable_target(p)
    if p.exists() and not overwrite:
        conn = _connect(p)
        try:
            if _table_names(conn, p):  # no table at all: killed while creating it, start afresh
                _check_meta(_read_meta(conn, p), campaign, p)
        finally:
            conn.close()


def _connect(path: Path) -> sqlite3.Connection:
    try:
        conn = sqlite3.connect(str(path), isolation_level=None, timeout=30.0)
    except (sqlite3.Error, OSError) as exc:
        raise ParameterError(invalid("store", str(path), f"cannot be opened ({exc})",
                                     "give a path inside a writable folder")) from exc
    return conn


@dataclass
class CampaignStore:
    """An open store for one campaign (use :meth:`open`; close it, or use ``with``)."""

    path: Path
    campaign: Campaign
    conn: sqlite3.Connection = field(repr=False)
    _lock: int | None = field(default=None, repr=False)

    @classmethod
    def open(cls, path: str | PathLike, campaign: Campaign, *, overwrite: bool = False
             ) -> CampaignStore:
        """Create the store, or reopen it to resume.

        Parameters
        ----------
        path : path
            The SQLite file (created with its parent folders when missing).
        campaign : Campaign
        overwrite : bool, optional
            Delete an existing file first.

        Raises
        ------
        ParameterError
            Path not writable, file not a store, or another run holds the store.
        ScenarioError
            The store belongs to another scenario, campaign or code version.
        """
        p = Path(path)
        _writable_target(p)
        if overwrite and p.exists():
            held = _lock(p)
            try:
                for suffix in ("", "-wal", "-shm"):
                    Path(str(p) + suffix).unlink(missing_ok=True)
            finally:
                if held is not None:
                    os.close(held)
        try:
            p.parent.mkdir(parents=True, exist_ok=True)
        except OSError as exc:
            raise ParameterError(invalid("store", str(p), f"cannot be created ({exc})",
                                         "give a path inside a writable folder")) from exc
        conn = _connect(p)
        store = cls(p, campaign, conn)
        try:
            store._lock = _lock(p)
            if not _table_names(conn, p):  # new, or killed before its tables were committed
                store._create()
            else:
                _check_meta(_read_meta(conn, p), campaign, p)
            conn.execute("PRAGMA journal_mode=WAL")
            conn.execute("PRAGMA synchronous=NORMAL")
        except BaseException:
            store.close()
            raise
        return store

    def _create(self) -> None:
        cols = ", ".join(f"{_q(n)} {t}" for n, t in _columns(self.campaign))
        script = [
            "CREATE TABLE meta (key TEXT PRIMARY KEY, value TEXT NOT NULL)",
            "CREATE TABLE runs (run_id TEXT PRIMARY KEY, started REAL, finished REAL, "
            "executor TEXT, pid INTEGER, code_version TEXT)",
            "CREATE TABLE chunks (chunk INTEGER PRIMARY KEY, start INTEGER NOT NULL, "
            "stop INTEGER NOT NULL, run_id TEXT NOT NULL, worker TEXT, finished REAL)",
            f"CREATE TABLE results (idx INTEGER PRIMARY KEY, chunk INTEGER NOT NULL, {cols})",
            "CREATE TABLE trajectories (idx INTEGER PRIMARY KEY, data BLOB NOT NULL)",
        ]
        try:
            self.conn.execute("BEGIN IMMEDIATE")
            for stmt in script:
                self.conn.execute(stmt)
            self.conn.executemany("INSERT INTO meta VALUES (?, ?)", _meta(self.campaign).items())
            self.conn.execute("COMMIT")
        except sqlite3.Error as exc:
            raise ParameterError(invalid("store", str(self.path), f"cannot be written ({exc})",
                                         "give a path inside a writable folder")) from exc

    # ------------------------------------------------------------ writing
    def completed_chunks(self) -> dict[int, str]:
        """``{chunk id: run_id}`` of the chunks already stored."""
        return dict(self.conn.execute("SELECT chunk, run_id FROM chunks").fetchall())

    def begin_run(self, run_id: str, executor: str) -> None:
        """Record the start of a run.

        Parameters
        ----------
        run_id : str
            Identifier of the run.
        executor : str
            Description of the executor that runs it.
        """
        self.conn.execute("INSERT INTO runs VALUES (?, ?, NULL, ?, ?, ?)",
                          (run_id, time.time(), executor, os.getpid(), __version__))

    def finish_run(self, run_id: str) -> None:
        """Record the end of a run.

        Parameters
        ----------
        run_id : str
            Identifier of the run.
        """
        self.conn.execute("UPDATE runs SET finished = ? WHERE run_id = ?", (time.time(), run_id))

    def write_chunk(self, chunk: Chunk, rows: Iterable[Mapping[str, Any]], run_id: str,
                    worker: str = "") -> None:
        """Store one completed chunk in a single transaction.

        Parameters
        ----------
        chunk : Chunk
            The chunk the rows belong to.
        rows : iterable of mapping
            One result row per point of the chunk.
        run_id : str
            Identifier of the run that computed them.
        worker : str, optional
            Where they were computed (``host:pid``).

        Raises
        ------
        QuietloopError
            If the rows are not exactly the chunk's points, or the chunk is already stored.
        """
        rows = sorted(rows, key=lambda r: r["index"])
        got = [r["index"] for r in rows]
        if got != list(range(chunk.start, chunk.stop)):
            raise QuietloopError(f"chunk {chunk.id} came back with the points {got[:5]}... "
                                 f"instead of {chunk.start}..{chunk.stop - 1}. Fix: a custom point "
                                 "function must return one row per point with its 'index'.")
        names = [n for n, _ in _columns(self.campaign)]
        grid = set(self.campaign.grid_keys)
        sql = (f"INSERT INTO results (idx, chunk, {', '.join(_q(n) for n in names)}) "
               f"VALUES ({', '.join('?' * (len(names) + 2))})")

        def value(row: Mapping[str, Any], name: str) -> Any:
            v = row.get(name)
            if name in grid:
                return json.dumps(v)
            if name == "stable":
                return int(bool(v))
            return v  # NaN becomes NULL, +-inf are kept

        values = [(r["index"], chunk.id, *[value(r, n) for n in names]) for r in rows]
        trajectories = [(r["index"], r["trajectory"]) for r in rows if r.get("trajectory")]
        try:
            self.conn.execute("BEGIN IMMEDIATE")
            self.conn.execute("INSERT INTO chunks VALUES (?, ?, ?, ?, ?, ?)",
                              (chunk.id, chunk.start, chunk.stop, run_id, worker, time.time()))
            self.conn.executemany(sql, values)
            self.conn.executemany("INSERT INTO trajectories VALUES (?, ?)", trajectories)
            self.conn.execute("COMMIT")
        except sqlite3.IntegrityError as exc:
            self.conn.execute("ROLLBACK")
            raise QuietloopError(f"store {self.path}: chunk {chunk.id} is already stored ({exc})."
                                 " Fix: do not run two campaigns on one store at once.") from exc
        except sqlite3.Error as exc:
            if self.conn.in_transaction:
                self.conn.execute("ROLLBACK")
            raise QuietloopError(f"store {self.path}: writing chunk {chunk.id} failed ({exc}). "
                                 "Fix: check the disk (space, permissions), then rerun the same "
                                 "command to resume.") from exc

    def close(self) -> None:
        """Close the connection, then release the lock (in that order: see SQLite's notes
        on POSIX locks)."""
        try:
            self.conn.close()
        finally:
            if self._lock is not None:
                os.close(self._lock)
                self._lock = None

    def __enter__(self) -> CampaignStore:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


def _lock(path: Path) -> int | None:
    if fcntl is None:  # pragma: no cover
        return None
    fd = os.open(path, os.O_RDONLY)
    try:
        fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
    except OSError as exc:
        os.close(fd)
        raise ParameterError(invalid("store", str(path), "is being written by another campaign "
                                     "run right now", "wait for it to finish, or give another "
                                     "--store path")) from exc
    return fd


# --------------------------------------------------------------------------- reading
@dataclass(frozen=True)
class StoreContents:
    """What a store holds.

    Attributes
    ----------
    path : Path
    meta : mapping of str to str
    columns : mapping of str to ndarray
        One array per results column, rows in index order (``idx`` included;
        numbers as float with NaN for NULL, ``stable`` as bool, text and grid
        values as object arrays; grid values decoded from JSON).
    chunks : tuple of dict
        ``chunk, start, stop, run_id, worker, finished`` of each stored chunk.
    runs : tuple of dict
        ``run_id, started, finished, executor, pid, code_version``.
    """

    path: Path
    meta: Mapping[str, str]
    columns: Mapping[str, np.ndarray] = field(repr=False)
    chunks: tuple[dict[str, Any], ...] = field(repr=False)
    runs: tuple[dict[str, Any], ...] = field(repr=False)

    @property
    def n_rows(self) -> int:
        """Points stored."""
        return int(self.columns["idx"].size)

    def rows(self) -> list[dict[str, Any]]:
        """The results as one dict per point."""
        names = list(self.columns)
        return [{n: self.columns[n][i] for n in names} for i in range(self.n_rows)]


def read_store(path: str | PathLike) -> StoreContents:
    """Read everything but the trajectories from a store.

    Parameters
    ----------
    path : path
        The store file.

    Raises
    ------
    ParameterError
        If the file does not exist or is not a campaign store.
    """
    p = Path(path)
    if not p.is_file():
        raise ParameterError(invalid("store", str(p), "does not exist", "give the path of a "
                                     "campaign store (the --store of `quietloop campaign`)"))
    conn = _connect(p)
    try:
        meta = _read_meta(conn, p)
        cur = conn.execute("SELECT * FROM results ORDER BY idx")
        names = [d[0] for d in cur.description]
        data = cur.fetchall()
        chunks = _dicts(conn.execute("SELECT * FROM chunks ORDER BY chunk"))
        runs = _dicts(conn.execute("SELECT * FROM runs ORDER BY started"))
    except sqlite3.DatabaseError as exc:
        raise _not_a_store(p, f"SQLite says: {exc}") from exc
    finally:
        conn.close()
    grid = set(json.loads(meta["grid_keys"]))
    columns: dict[str, np.ndarray] = {}
    for j, name in enumerate(names):
        col = [r[j] for r in data]
        if name in grid:
            arr = np.empty(len(col), dtype=object)
            arr[:] = [json.loads(v) for v in col] if col else []
        elif name in ("status", "message"):
            arr = np.array(col, dtype=object)
        elif name == "stable":
            arr = np.array(col, dtype=bool)
        elif name in ("idx", "chunk", "grid_index"):
            arr = np.array(col, dtype=np.int64)
        else:
            arr = np.array([np.nan if v is None else v for v in col], dtype=float)
        arr.setflags(write=False)
        columns[name] = arr
    return StoreContents(p, MappingProxyType(meta), MappingProxyType(columns), chunks, runs)


def _dicts(cur: sqlite3.Cursor) -> tuple[dict[str, Any], ...]:
    names = [d[0] for d in cur.description]
    return tuple(dict(zip(names, r, strict=True)) for r in cur.fetchall())


def load_trajectory(path: str | PathLike, index: int) -> dict[str, np.ndarray]:
    """The stored trajectory of point ``index`` (``t``, ``z<i>``, ``e<i>``, ``u``).

    Parameters
    ----------
    path : path
        The store file.
    index : int
        Point index.

    Raises
    ------
    ParameterError
        If the store has no trajectory for that point (campaign run without
        ``keep_trajectories = true``, or the point is not computed yet).
    """
    import io

    p = Path(path)
    contents_meta = read_store(p).meta  # validates the file
    conn = _connect(p)
    try:
        row = conn.execute("SELECT data FROM trajectories WHERE idx = ?", (int(index),)).fetchone()
    finally:
        conn.close()
    if row is None:
        raise ParameterError(invalid("index", index, f"has no stored trajectory in {p} "
                                     f"(campaign {contents_meta['name']!r})", "run the campaign "
                                     "with keep_trajectories = true, to completion"))
    with np.load(io.BytesIO(row[0])) as npz:
        return {k: npz[k] for k in npz.files}
