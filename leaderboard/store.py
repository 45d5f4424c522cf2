"""The run store: SQLite (stdlib), one writer, one transaction per run.

Only the evaluator process opens the store; detector processes never get a handle or the path
(it is hidden from them, see :mod:`leaderboard.sandbox`). Runs are only ever inserted: a new
run, failed or not, never changes a recorded one.

A row name (:data:`leaderboard.untrusted.NAME_PATTERN`) is bound to the submission recorded
first under it (its ``submission_sha256``): a run of another submission under a taken name is
refused (:class:`NameTakenError`) unless the operator asks to replace the binding, and then
the run records the identity it replaced (``replaces_sha256``) and the name is bound to it.

A finished run is data and is never dropped for its name (:meth:`Store.record`, what the
commands use). The commands refuse a taken name before they evaluate, but two evaluations
under the same new name can both pass that check; the first one recorded gets the name, and
the other is recorded under a name of its own, :func:`own_name` (the name asked for, ``+``
and the first 12 hex digits of its SHA-256), bound to its submission, with the name it asked
for in ``requested_name`` and the identity holding it in ``name_bound_to``. Not unnamed: the
board, the bindings and ``view --run`` key on names, and a row without one would be neither
shown nor reachable; not under the contested name either: that would put another
submission's scores under a name that is not its own.
"""

from __future__ import annotations

import json
import os
import sqlite3
from collections.abc import Iterator, Mapping
from contextlib import contextmanager
from pathlib import Path
from typing import Any, NamedTuple

from leaderboard.untrusted import check_name

DEFAULT_STORE_ENV = "FDI_LEADERBOARD_STORE"

_SCHEMA = """
CREATE TABLE IF NOT EXISTS runs (
    id INTEGER PRIMARY KEY AUTOINCREMENT,
    name TEXT NOT NULL,
    detector TEXT NOT NULL,
    submission_kind TEXT NOT NULL,
    submission_sha256 TEXT NOT NULL,
    env_id TEXT NOT NULL,
    env_version TEXT NOT NULL,
    split TEXT NOT NULL,
    suite TEXT NOT NULL,
    n_episodes INTEGER NOT NULL,
    episode_steps INTEGER NOT NULL,
    official INTEGER NOT NULL,
    public INTEGER NOT NULL,
    seed_commitment TEXT NOT NULL,
    isolation_tier TEXT NOT NULL,
    limits_json TEXT NOT NULL,
    versions_json TEXT NOT NULL,
    git_commit TEXT NOT NULL,
    started_at TEXT NOT NULL,
    finished_at TEXT NOT NULL,
    status TEXT NOT NULL CHECK (status IN ('ok', 'failed')),
    message TEXT NOT NULL,
    isolation_score REAL,
    detection_score REAL,
    aggregate_json TEXT,
    episodes_json TEXT NOT NULL,
    run_json TEXT NOT NULL
);
"""

_COLUMNS = (
    "name",
    "detector",
    "submission_kind",
    "submission_sha256",
    "env_id",
    "env_version",
    "split",
    "suite",
    "n_episodes",
    "episode_steps",
    "official",
    "public",
    "seed_commitment",
    "isolation_tier",
    "started_at",
    "finished_at",
    "status",
    "message",
    "git_commit",
)


#: The store's companion files (rollback journal, write-ahead log and its index).
COMPANION_SUFFIXES = ("-journal", "-wal", "-shm")


class NameTakenError(ValueError):
    """A run under a name that is bound to another submission."""


class Recorded(NamedTuple):
    """Where :meth:`Store.record` put a run: its id, the name it is recorded under, and the
    name it asked for when that was taken meanwhile (None: recorded under its own name)."""

    id: int
    name: str
    requested_name: str | None = None


#: Hex digits of the SHA-256 in :func:`own_name` (48 bits: a collision between two
#: submissions that race for one name is not a concern).
OWN_NAME_DIGITS = 12


def own_name(name: str, sha256: str, attempt: int = 0) -> str:
    """The name a run of ``sha256`` asking for the taken ``name`` is recorded under: ``name``
    (cut to fit), ``+``, the first :data:`OWN_NAME_DIGITS` hex digits of ``sha256``, and
    ``.N`` for ``attempt`` N >= 1 (when that name is bound to another submission too). A
    valid row name; the same for every run of one submission, so they share one row."""
    suffix = "+" + sha256[:OWN_NAME_DIGITS] + (f".{attempt}" if attempt else "")
    return check_name(name[: 64 - len(suffix)] + suffix)


def default_store_path() -> Path:
    value = os.environ.get(DEFAULT_STORE_ENV)
    if value:
        return Path(value)
    return Path.home() / ".local" / "share" / "fdi-gym" / "leaderboard.sqlite"


class Store:
    """The SQLite run store at ``path`` (created, mode 0600, on first use)."""

    def __init__(self, path: str | os.PathLike[str]) -> None:
        self.path = Path(path)

    @contextmanager
    def _connect(self) -> Iterator[sqlite3.Connection]:
        self.path.parent.mkdir(parents=True, exist_ok=True)
        fresh = not self.path.exists()
        connection = sqlite3.connect(self.path, timeout=30, isolation_level=None)
        try:
            if fresh:
                os.chmod(self.path, 0o600)
            connection.execute(_SCHEMA)
            yield connection
        finally:
            connection.close()

    @staticmethod
    def _binding(connection: sqlite3.Connection, name: str) -> str | None:
        rows = connection.execute(
            "SELECT submission_sha256, run_json FROM runs WHERE name = ? ORDER BY id", (name,)
        ).fetchall()
        bound = rows[0][0] if rows else None
        for sha256, run_json in rows[1:]:
            if json.loads(run_json).get("replaces_sha256"):
                bound = sha256
        return bound

    def binding(self, name: str) -> str | None:
        """The submission SHA-256 ``name`` is bound to (None: the name is free)."""
        if not self.path.exists():
            return None
        with self._connect() as connection:
            return self._binding(connection, name)

    def check_binding(self, name: str, sha256: str, replace: bool = False) -> str | None:
        """Raise :class:`NameTakenError` if ``name`` is bound to another submission than
        ``sha256`` and not ``replace``; returns the identity a replacement would replace."""
        check_name(name)
        bound = self.binding(name)
        return _checked(name, bound, sha256, replace)

    def add(self, run: Mapping[str, Any], replace: bool = False) -> int:
        """Insert ``run`` (the output of :func:`leaderboard.evaluate.evaluate`); its id.

        Refuses (:class:`NameTakenError`) a run whose name is bound to another submission,
        unless ``replace`` (the operator's ``--replace``): the run then records
        ``replaces_sha256`` and the name is bound to its submission. The commands use
        :meth:`record`, which keeps such a run under a name of its own instead.
        """
        return self._insert(run, replace, keep=False).id

    def record(self, run: Mapping[str, Any], replace: bool = False) -> Recorded:
        """Insert ``run`` as :meth:`add` does, except that a run whose name was bound to another
        submission after the command checked it (two evaluations racing for one new name)
        is kept, under :func:`own_name` (see the module docstring), never dropped."""
        return self._insert(run, replace, keep=True)

    def _insert(self, given: Mapping[str, Any], replace: bool, keep: bool) -> Recorded:
        check_name(given["name"])
        run = dict(given)
        aggregate = run.get("aggregate")
        macro = aggregate["macro"] if aggregate else {}
        with self._connect() as connection:
            connection.execute("BEGIN IMMEDIATE")  # one writer at a time
            try:
                # Checked inside the write transaction: no other writer can bind the name
                # between the check and the insert (nor the own name chosen below).
                requested, sha256 = run["name"], run["submission_sha256"]
                renamed_from = None
                bound = self._binding(connection, requested)
                if keep and not replace and bound not in (None, sha256):
                    attempt = 0
                    while self._binding(connection, own_name(requested, sha256, attempt)) not in (
                        None,
                        sha256,
                    ):
                        attempt += 1
                    run.update(
                        name=own_name(requested, sha256, attempt),
                        requested_name=requested,
                        name_bound_to=bound,
                    )
                    renamed_from, bound = requested, None  # (own name: free, or already its)
                replaced = _checked(run["name"], bound, sha256, replace)
                if replaced:
                    run["replaces_sha256"] = replaced
                values = {key: run[key] for key in _COLUMNS}
                values["official"] = int(bool(run["official"]))
                values["public"] = int(bool(run["public"]))
                values.update(
                    limits_json=json.dumps(run["limits"], sort_keys=True),
                    versions_json=json.dumps(run["versions"], sort_keys=True),
                    isolation_score=macro.get("isolation_score"),
                    detection_score=macro.get("detection_score"),
                    aggregate_json=json.dumps(aggregate, sort_keys=True) if aggregate else None,
                    episodes_json=json.dumps(run["episodes"], allow_nan=False),
                    run_json=json.dumps(
                        {k: v for k, v in run.items() if k != "episodes"},
                        sort_keys=True,
                        allow_nan=False,
                    ),
                )
                names = ", ".join(values)
                marks = ", ".join("?" for _ in values)
                cursor = connection.execute(
                    f"INSERT INTO runs ({names}) VALUES ({marks})", tuple(values.values())
                )
                connection.execute("COMMIT")
            except BaseException:
                connection.execute("ROLLBACK")
                raise
            assert cursor.lastrowid is not None  # (set by every INSERT)
            return Recorded(cursor.lastrowid, run["name"], renamed_from)

    def runs(self) -> list[dict[str, Any]]:
        """Every run, oldest first, as dicts (JSON columns decoded)."""
        if not self.path.exists():
            return []
        with self._connect() as connection:
            connection.row_factory = sqlite3.Row
            rows = connection.execute("SELECT * FROM runs ORDER BY id").fetchall()
        out = []
        for row in rows:
            record = dict(row)
            for key in (
                "limits_json",
                "versions_json",
                "aggregate_json",
                "episodes_json",
                "run_json",
            ):
                value = record.pop(key)
                record[key[: -len("_json")]] = json.loads(value) if value else None
            out.append(record)
        return out


def _checked(name: str, bound: str | None, sha256: str, replace: bool) -> str | None:
    """The identity a run of ``sha256`` under ``name`` replaces (None: nothing to replace);
    :class:`NameTakenError` when it would replace one without ``replace``."""
    if bound is None or bound == sha256:
        return None
    if not replace:
        raise NameTakenError(
            f"the name {name!r} is bound to another submission (sha256 {bound[:12]}...); "
            "choose another --name, or, as the operator, pass --replace to rebind it to this "
            f"submission (sha256 {sha256[:12]}...)"
        )
    return bound
