"""Under what load a store's timings were taken (docs/ablations.md, "Timings and load").

Each run records the machine's 1-minute load average when it started and when it ended, and the
machine's core count (its env). A load above the core count means more runnable threads than
cores: a run's train_s then includes time spent waiting for a core, so its timings (and the
time-to-quality figures built on them) are slower than the same run alone would be. A run counts
as crowded when the mean of its two loads exceeds CROWDED × its cores: at 1.5, half again as
much runnable work as cores, a run got at most two thirds of a core (a matrix's own workers,
one per core, keep the load near the core count: that is not crowding). The report says how many
runs that concerns instead of leaving a reader to assume a quiet machine.
"""

from __future__ import annotations

from dataclasses import dataclass

from ablations.store import RunRecord

__all__ = ["CROWDED", "TimingLoad", "timing_load"]

CROWDED = 1.5  # a run's mean load over its machine's cores beyond which it waited for a core


@dataclass(frozen=True)
class TimingLoad:
    runs: int  # ok runs with a recorded load average
    low: float  # the least 1-minute load average seen at a run's start or end
    high: float  # the largest
    cores: tuple[int, ...]  # the machines' core counts
    crowded: int  # runs whose mean of start and end load exceeded CROWDED × their cores

    def provenance(self) -> str:
        cores = "/".join(str(c) for c in self.cores)
        return (
            f"1-minute load average {self.low:.2f}–{self.high:.2f} at the {self.runs} ok runs' "
            f"starts and ends, on {cores} cores; {self.crowded} of them crowded (the mean of the "
            f"two above {CROWDED:g}× the cores)"
        )

    def note(self) -> str | None:
        """A first-screen line when some timings include waiting for a core; None when none do."""
        if not self.crowded:
            return None
        return (
            f"Timings: {self.crowded} of {self.runs} runs ran crowded (a load average above "
            f"{CROWDED:g}× the core count, the mean of their start and end: other work shared the "
            "cores), so their training seconds include waiting for a core; compare times within "
            "a store, and take a timing a claim rests on alone (see Provenance)."
        )


def timing_load(recs: list[RunRecord]) -> TimingLoad | None:
    """The load the ok runs among `recs` ran under; None when none recorded it."""
    runs, loads, cores, crowded = 0, [], set(), 0
    for r in recs:
        start, end = r.env.get("loadavg_start"), r.env.get("loadavg_end")
        n = r.env.get("cpu_count")
        if r.status != "ok" or not start or not end or not n:
            continue
        runs += 1
        seen = (float(start[0]), float(end[0]))
        loads += seen
        cores.add(int(n))
        crowded += sum(seen) / 2 > CROWDED * n
    if not runs:
        return None
    return TimingLoad(runs, min(loads), max(loads), tuple(sorted(cores)), crowded)
