"""Per-update compute times of the controller: a fixed-size ring of durations [ns] and
their percentiles as a fraction of the control period. No ROS here."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class TimingSummary:
    """count updates; p50, p99, max durations [s]; period [s] they are compared with."""

    count: int
    p50: float
    p99: float
    max: float
    period: float

    def line(self, what: str = "update compute time") -> str:
        """One log line: the numbers in ms and as fractions of the period."""
        if self.count == 0:
            return f"{what}: no updates"
        f = self.period
        return (f"{what} over {self.count} updates: p50 {self.p50 * 1e3:.4f} ms "
                f"({self.p50 / f:.3f} of the {f * 1e3:g} ms period), p99 {self.p99 * 1e3:.4f} ms "
                f"({self.p99 / f:.3f}), max {self.max * 1e3:.4f} ms ({self.max / f:.3f})")


class UpdateTimer:
    """Keeps the newest ``capacity`` durations [ns]."""

    def __init__(self, period: float, capacity: int = 120_000):
        if not period > 0:
            raise ValueError(f"period: must be > 0 s, got {period!r}")
        self.period = float(period)
        self._ring = np.zeros(int(capacity), dtype=np.int64)
        self._count = 0

    def add(self, duration_ns: int) -> None:
        self._ring[self._count % self._ring.size] = duration_ns
        self._count += 1

    @property
    def count(self) -> int:
        return self._count

    def summary(self, since: int = 0) -> TimingSummary:
        """Percentiles of the durations added after the first ``since`` (default all kept; at most
        ``capacity``); ``count`` is the number of those durations."""
        n = min(self._count - min(since, self._count), self._ring.size)
        if n == 0:
            return TimingSummary(0, float("nan"), float("nan"), float("nan"), self.period)
        end = self._count % self._ring.size
        d = (self._ring[:n] if self._count <= self._ring.size and since == 0
             else np.take(self._ring, np.arange(end - n, end), mode="wrap")) * 1e-9
        p50, p99 = np.percentile(d, [50, 99])
        return TimingSummary(self._count if since == 0 else n, float(p50), float(p99), float(d.max()), self.period)
