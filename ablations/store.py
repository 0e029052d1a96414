"""The results store: one SQLite file (results.sqlite) in the output folder.

Tables (schema version 1, `PRAGMA user_version`):
- runs: one row per run id (hash of resolved config + scene + scene overrides + seed) with the
  variant/scene/seed, status (ok | failed | diverged | timeout), reason, metrics / cost / config /
  overrides / env as JSON, the run folder and its mesh / log file names, attempts, started /
  finished (unix time), wall_s.
- sessions: one row per `ablate` invocation that ran something (matrix, its hash, wall time so
  far from the invocation's start, runs done); updated after every run and every few seconds
  in between, so a killed session still counts its time.
- matrices: the text of every matrix file seen (by hash), for provenance.
Each write is one transaction: a killed process leaves the store as of its last finished run.
Only the parent process writes; workers return outcomes.
"""

from __future__ import annotations

import json
import sqlite3
import time
from collections.abc import Iterable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from ablations.run.trainer import RunOutcome, RunSpec

__all__ = ["Store", "RunRecord", "FINISHED", "STORE_NAME"]

STORE_NAME = "results.sqlite"
FINISHED = ("ok", "diverged")  # a rerun skips these; failed and timeout runs are retried
_SCHEMA = """
CREATE TABLE IF NOT EXISTS runs (
  id TEXT PRIMARY KEY,
  matrix TEXT NOT NULL,
  variant TEXT NOT NULL,
  label TEXT NOT NULL,
  scene TEXT NOT NULL,
  scene_key TEXT NOT NULL,
  scene_overrides TEXT NOT NULL,
  seed INTEGER NOT NULL,
  status TEXT NOT NULL CHECK (status IN ('ok', 'failed', 'diverged', 'timeout')),
  reason TEXT NOT NULL,
  metrics TEXT NOT NULL,
  cost TEXT NOT NULL,
  config TEXT NOT NULL,
  overrides TEXT NOT NULL,
  env TEXT NOT NULL,
  run_dir TEXT,
  mesh TEXT,
  log TEXT,
  attempts INTEGER NOT NULL DEFAULT 1,
  started REAL,
  finished REAL,
  wall_s REAL
);
CREATE TABLE IF NOT EXISTS sessions (
  id INTEGER PRIMARY KEY AUTOINCREMENT,
  matrix TEXT NOT NULL,
  matrix_hash TEXT NOT NULL,
  started REAL NOT NULL,
  finished REAL,
  wall_s REAL NOT NULL DEFAULT 0,
  runs_done INTEGER NOT NULL DEFAULT 0,
  env TEXT NOT NULL
);
CREATE TABLE IF NOT EXISTS matrices (
  hash TEXT PRIMARY KEY,
  name TEXT NOT NULL,
  path TEXT NOT NULL,
  text TEXT NOT NULL,
  first_seen REAL NOT NULL
);
"""


@dataclass(frozen=True)
class RunRecord:
    """One row of the runs table, JSON columns decoded."""

    id: str
    matrix: str
    variant: str
    label: str
    scene: str
    scene_key: str
    scene_overrides: dict[str, Any]
    seed: int
    status: str
    reason: str
    metrics: dict[str, Any]
    cost: dict[str, Any]
    config: dict[str, Any]
    overrides: dict[str, Any]
    env: dict[str, Any]
    run_dir: str | None  # relative to the output folder
    mesh: str | None  # file name inside run_dir
    log: str | None
    attempts: int
    started: float | None
    finished: float | None
    wall_s: float | None

    @property
    def finished_ok(self) -> bool:
        return self.status in FINISHED


_JSON_COLS = ("scene_overrides", "metrics", "cost", "config", "overrides", "env")


def _dumps(v: Any) -> str:
    # allow_nan: a diverged run may carry NaN metrics; SQLite stores the text as is.
    return json.dumps(v, sort_keys=True, default=str)


class Store:
    """The SQLite results store of one output folder."""

    def __init__(self, path: str | Path, *, readonly: bool = False):
        self.path = Path(path)
        if readonly:
            self._db = sqlite3.connect(f"file:{self.path}?mode=ro", uri=True)
        else:
            self.path.parent.mkdir(parents=True, exist_ok=True)
            self._db = sqlite3.connect(self.path, timeout=30)
            with self._db:
                self._db.executescript(_SCHEMA)
                self._db.execute("PRAGMA user_version = 1")
        self._db.row_factory = sqlite3.Row

    def close(self) -> None:
        self._db.close()

    def __enter__(self) -> Store:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def record_run(self, spec: RunSpec, outcome: RunOutcome, matrix: str) -> None:
        """Insert or replace the row of `spec.run_id` (attempts counts every recorded try)."""
        metrics = {k: v for k, v in outcome.metrics.items() if k != "cost"}
        row = {
            "id": spec.run_id, "matrix": matrix, "variant": spec.variant, "label": spec.label,
            "scene": spec.scene, "scene_key": spec.scene_key,
            "scene_overrides": _dumps(spec.scene_overrides), "seed": spec.seed,
            "status": outcome.status, "reason": outcome.reason, "metrics": _dumps(metrics),
            "cost": _dumps(outcome.metrics.get("cost") or {}), "config": _dumps(spec.config),
            "overrides": _dumps(spec.overrides), "env": _dumps(outcome.env),
            "run_dir": outcome.run_dir, "mesh": outcome.mesh, "log": outcome.log,
            "started": outcome.started, "finished": outcome.finished, "wall_s": outcome.wall_s,
        }  # fmt: skip
        cols = ", ".join(row)
        marks = ", ".join(f":{k}" for k in row)
        update = ", ".join(f"{k} = excluded.{k}" for k in row if k != "id")
        with self._db:
            self._db.execute(
                f"INSERT INTO runs ({cols}) VALUES ({marks}) ON CONFLICT(id) DO UPDATE SET "
                f"{update}, attempts = runs.attempts + 1",
                row,
            )

    def get(self, run_id: str) -> RunRecord | None:
        row = self._db.execute("SELECT * FROM runs WHERE id = ?", (run_id,)).fetchone()
        return _record(row) if row else None

    def planned(self, runs: Iterable[RunSpec]) -> dict[str, RunRecord]:
        """The record of each planned run, by its planned id: its own record, else the same run's
        on the other implementation (ablations/matrix/plan.py IMPLEMENTATION); the record keeps
        its own `id`."""
        runs = list(runs)
        got = self.runs({s.run_id for s in runs} | {a for s in runs for a in s.alias_ids})
        out = {}
        for s in runs:
            rec = got.get(s.run_id) or next((got[a] for a in s.alias_ids if a in got), None)
            if rec is not None:
                out[s.run_id] = rec
        return out

    def runs(self, ids: Iterable[str] | None = None) -> dict[str, RunRecord]:
        """Rows by id (all rows, or those of `ids` that exist)."""
        rows = self._db.execute("SELECT * FROM runs ORDER BY id").fetchall()
        wanted = set(ids) if ids is not None else None
        return {r["id"]: _record(r) for r in rows if wanted is None or r["id"] in wanted}

    def record_matrix(self, name: str, path: str, text: str, digest: str) -> None:
        with self._db:
            self._db.execute(
                "INSERT OR IGNORE INTO matrices (hash, name, path, text, first_seen) "
                "VALUES (?, ?, ?, ?, ?)",
                (digest, name, path, text, time.time()),
            )

    def start_session(
        self, matrix: str, digest: str, env: dict[str, Any], started: float | None = None
    ) -> int:
        """A new session row; `started` is when the invocation began (default: now), so that
        its wall time covers validation and the first run's set-up too."""
        with self._db:
            cur = self._db.execute(
                "INSERT INTO sessions (matrix, matrix_hash, started, finished, env) "
                "VALUES (?, ?, ?, ?, ?)",
                (matrix, digest, started or time.time(), time.time(), _dumps(env)),
            )
        return int(cur.lastrowid)

    def touch_session(self, session: int, runs_done: int) -> None:
        """Record the session's wall time so far: after every run, at the end, and every few
        seconds from the runner's session clock (a kill loses at most that much)."""
        now = time.time()
        with self._db:
            self._db.execute(
                "UPDATE sessions SET finished = ?, wall_s = ? - started, runs_done = ? "
                "WHERE id = ?",
                (now, now, runs_done, session),
            )

    def total_wall_s(self, matrix: str) -> float:
        row = self._db.execute(
            "SELECT COALESCE(SUM(wall_s), 0) FROM sessions WHERE matrix = ?", (matrix,)
        ).fetchone()
        return float(row[0])

    def integrity_ok(self) -> bool:
        return self._db.execute("PRAGMA integrity_check").fetchone()[0] == "ok"


def _record(row: sqlite3.Row) -> RunRecord:
    d = dict(row)
    for k in _JSON_COLS:
        d[k] = json.loads(d[k])
    return RunRecord(**d)
