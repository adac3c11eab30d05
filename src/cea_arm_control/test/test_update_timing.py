"""The controller's update timing statistics (``update_timing.UpdateTimer``)."""

import numpy as np
import pytest

from cea_arm_control.update_timing import UpdateTimer


def test_update_timer_percentiles_match_numpy():
    rng = np.random.default_rng(0)
    d = rng.integers(10_000, 500_000, 1000)
    timer = UpdateTimer(1e-3, capacity=600)
    for v in d:
        timer.add(int(v))
    s = timer.summary()
    kept = d[400:]  # the ring keeps the newest 600 (in rotated order; percentiles do not care)
    assert s.count == 1000
    assert s.p50 == pytest.approx(np.percentile(kept, 50) * 1e-9)
    assert s.p99 == pytest.approx(np.percentile(kept, 99) * 1e-9)
    assert s.max == pytest.approx(kept.max() * 1e-9)
    assert "of the 1 ms period" in s.line()
    recent = timer.summary(since=900)  # the last 100 (what /diagnostics reports per period)
    assert recent.count == 100
    assert recent.p99 == pytest.approx(np.percentile(d[900:], 99) * 1e-9)
    assert recent.max == pytest.approx(d[900:].max() * 1e-9)
    assert timer.summary(since=1000).count == 0
    assert timer.summary(since=100).count == 600  # at most what the ring keeps
