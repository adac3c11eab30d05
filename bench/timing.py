"""Timing helper shared by the benchmarks: median seconds per call over several repeats."""

from __future__ import annotations

import statistics
import time


def per_call(fn, *, number: int, repeat: int = 7) -> tuple[float, float]:
    """(median, min) wall time of one call of ``fn()`` [s], from ``repeat`` runs of ``number`` calls."""
    fn()  # warm-up (JIT compile / cache load, allocations)
    runs = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        for _ in range(number):
            fn()
        runs.append((time.perf_counter() - t0) / number)
    return statistics.median(runs), min(runs)


def report(label: str, ours: float, ref: float, goal: str) -> None:
    """Print one ratio line: ours / reference and the goal."""
    print(f"{label}: ours {ours * 1e6:10.2f} us, reference {ref * 1e6:10.2f} us, ratio {ours / ref:6.2f}x  (goal {goal})")


def load_line() -> str:
    """The machine's 1-minute load average and core count, the line every benchmark ends with."""
    import os

    return f"machine load average (1 min): {os.getloadavg()[0]:.2f} on {os.cpu_count()} cores"
