"""Progress of a matrix where a person waits: which run is where, how many are done.

On a terminal: a matrix bar (runs done of the selection, not-ok count, ETA) and, with several
workers, one line per worker naming its run (variant · scene · seed) and when it started; with
one worker, the matrix bar names the run in flight and recon's own step bar runs below it. On
anything else (a log file, CI), plain lines, one when a run starts and one when it ends, never
`\\r` updates. The report build reports its steps through `say`.
"""

from __future__ import annotations

import sys
import time
from typing import Any, TextIO

from ablations.run.trainer import RunOutcome, RunSpec

__all__ = ["Progress", "run_name"]


def run_name(spec: RunSpec) -> str:
    return f"{spec.variant} · {spec.scene_key} · seed {spec.seed}"


class Progress:
    """Start and end events of runs, shown as bars on a terminal and as lines elsewhere."""

    def __init__(
        self, total: int, initial: int, workers: int, enabled: bool, stream: TextIO | None = None
    ):
        self.stream = stream or sys.stderr
        self.enabled = enabled
        self.tty = enabled and self.stream.isatty()
        self.total, self.done, self.bad = total, initial, 0
        self.workers = workers
        self.slots: dict[str, int] = {}  # run id -> worker slot
        self.bar: Any = None
        self.worker_bars: list[Any] = []
        if self.tty:
            from tqdm import tqdm

            self.bar = tqdm(total=total, initial=initial, desc="matrix", unit="run",
                            file=self.stream, dynamic_ncols=True)  # fmt: skip
            if workers > 1:
                self.worker_bars = [
                    tqdm(total=0, position=i + 1, bar_format="{desc}", file=self.stream,
                         desc=f"worker {i + 1}: idle", leave=False)
                    for i in range(workers)
                ]  # fmt: skip

    def say(self, msg: str) -> None:
        """One line of text (the report build's steps), above the bars on a terminal."""
        if not self.enabled:
            return
        if self.bar is not None:
            self.bar.write(msg, file=self.stream)
        else:
            print(msg, file=self.stream, flush=True)

    def start(self, slot: int, spec: RunSpec) -> None:
        self.slots[spec.run_id] = slot
        if not self.enabled:
            return
        clock = time.strftime("%H:%M:%S")
        if self.worker_bars:
            self.worker_bars[slot].set_description_str(
                f"worker {slot + 1}: {run_name(spec)} (since {clock})"
            )
        elif self.bar is not None:
            self.bar.set_description_str(f"matrix [{run_name(spec)}]")
        else:
            who = f" on worker {slot + 1}" if self.workers > 1 else ""
            self._line(f"start {run_name(spec)}{who} at {clock}")

    def finish(self, spec: RunSpec, outcome: RunOutcome) -> None:
        slot = self.slots.pop(spec.run_id, 0)
        self.done += 1
        self.bad += outcome.status != "ok"
        if not self.enabled:
            return
        if self.bar is not None:
            self.bar.update(1)
            self.bar.set_postfix_str(f"not ok: {self.bad}" if self.bad else "", refresh=True)
            if self.worker_bars:
                self.worker_bars[slot].set_description_str(f"worker {slot + 1}: idle")
            return
        took = f" in {outcome.wall_s:.0f} s" if outcome.wall_s is not None else ""
        why = f" ({outcome.reason[:100]})" if outcome.status != "ok" and outcome.reason else ""
        self._line(f"[{self.done}/{self.total}] {outcome.status} {run_name(spec)}{took}{why}")

    def _line(self, text: str) -> None:
        print(f"ablate: {text}", file=self.stream, flush=True)

    def close(self) -> None:
        for b in self.worker_bars:
            b.close()
        if self.bar is not None:
            self.bar.close()
