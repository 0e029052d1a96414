"""The peak resident memory of one run inside a long-lived worker (docs/ablations.md, "Executors").

ru_maxrss is a process's peak since it started, and a worker runs many runs; `PeakMemory` resets
the kernel's high-water mark before a run and reads it after, or samples where the reset is
refused.
"""

from __future__ import annotations

import os
import sys
import threading

__all__ = ["PeakMemory", "statm_rss_kib"]


def _status_kib(field: str) -> float | None:
    """A `VmXXX:` figure of /proc/self/status in KiB (Linux), else None."""
    try:
        with open("/proc/self/status") as f:
            for line in f:
                if line.startswith(f"{field}:"):
                    return float(line.split()[1])
    except OSError:
        return None
    return None


def statm_rss_kib() -> float | None:
    try:
        with open("/proc/self/statm") as f:
            return int(f.read().split()[1]) * os.sysconf("SC_PAGE_SIZE") / 1024.0
    except (OSError, ValueError, IndexError):
        return None


class PeakMemory:
    """The peak resident memory of this process from `start()` to `stop()`, in MB.

    A worker runs many runs, and ru_maxrss is the process's peak since it started (in a
    spawned process it even starts at the parent's peak, inherited across exec), so it is not
    one run's figure. Linux can reset the peak: writing 5 to /proc/self/clear_refs sets VmHWM
    to the current RSS, and VmHWM is then exact (kept by the kernel, no sampling gap). Where
    the reset is refused, a thread samples /proc/self/statm every `interval_s` (it misses
    peaks shorter than that); without /proc the figure is None. `source` says which held.
    On CUDA the trainer's own figure (torch.cuda.max_memory_allocated) is the one to keep; its
    counter is reset here too.
    """

    def __init__(self, interval_s: float = 0.01):
        self.interval_s = interval_s
        self.source: str | None = None
        self._peak_kib = 0.0
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None

    def start(self) -> PeakMemory:
        _reset_cuda_peak()
        if _reset_high_water_mark() and _status_kib("VmHWM") is not None:
            self.source = "VmHWM"
        elif statm_rss_kib() is not None:
            self.source = "sampled"
            self._thread = threading.Thread(target=self._sample, daemon=True)
            self._thread.start()
        return self

    def _sample(self) -> None:
        while True:
            self._peak_kib = max(self._peak_kib, statm_rss_kib() or 0.0)
            if self._stop.wait(self.interval_s):
                return

    def stop(self) -> float | None:
        if self.source == "VmHWM":
            kib = _status_kib("VmHWM")
            return None if kib is None else kib / 1024.0
        if self._thread is not None:
            self._stop.set()
            self._thread.join()
            return max(self._peak_kib, statm_rss_kib() or 0.0) / 1024.0
        return None


def _reset_high_water_mark() -> bool:
    try:
        with open("/proc/self/clear_refs", "w") as f:
            f.write("5")
    except OSError:  # not Linux, or the kernel refuses it here
        return False
    return True


def _reset_cuda_peak() -> None:
    torch = sys.modules.get("torch")  # a run that uses CUDA has imported torch by now
    if torch is not None and torch.cuda.is_available():
        torch.cuda.reset_peak_memory_stats()
