"""Verdicts on a recorded run: tracking error, torque limits, gaps in the 1 kHz streams."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .run_data import JointStream


@dataclass(frozen=True)
class Verdict:
    """One checked property: ``passed``, and a line saying what was measured against what."""

    name: str
    passed: bool
    detail: str

    def line(self) -> str:
        return f"{'PASS' if self.passed else 'FAIL'}  {self.name}: {self.detail}"


def check_tracking(stream: JointStream | None, joint_names, max_error: float) -> list[Verdict]:
    """Max |q_d - q| per joint (tracking_error.position) against ``max_error`` [rad]."""
    if stream is None or len(stream.t) == 0:
        return [Verdict("tracking error", False, "no tracking_error messages in the bag")]
    peak = np.nanmax(np.abs(stream.position), axis=0)
    return [Verdict(f"max tracking error {j}", bool(e <= max_error), f"{e:.4f} rad (limit {max_error:g})")
            for j, e in zip(joint_names, peak)]


def check_torques(stream: JointStream | None, joint_names, torque_limit) -> list[Verdict]:
    """Max |applied torque| per joint (joint_states.effort) against the joint torque limits [N m]."""
    if stream is None or len(stream.t) == 0:
        return [Verdict("torque limits", False, "no joint_states messages in the bag")]
    peak = np.nanmax(np.abs(stream.effort), axis=0)
    return [Verdict(f"torque {j}", bool(p <= lim * (1 + 1e-9)), f"max |tau| {p:.2f} N m (limit {lim:g})")
            for j, p, lim in zip(joint_names, peak, torque_limit)]


def check_gaps(stream: JointStream | None, name: str, period: float, tolerance: float = 0.5) -> Verdict:
    """No step between consecutive stamps longer than ``(1 + tolerance) * period`` [s]."""
    if stream is None or len(stream.t) < 2:
        return Verdict(f"no gaps in {name}", False, "fewer than 2 messages")
    steps = np.diff(stream.t)
    bad = steps > (1 + tolerance) * period
    missing = int(np.sum(np.round(steps[bad] / period) - 1))
    worst = float(np.max(steps)) if len(steps) else 0.0
    if np.any(steps <= 0):
        return Verdict(f"no gaps in {name}", False, f"{int(np.sum(steps <= 0))} non-increasing stamps")
    return Verdict(f"no gaps in {name}", not bool(np.any(bad)),
                   f"{len(stream.t)} messages, {int(np.sum(bad))} gaps (~{missing} missing), "
                   f"largest step {worst * 1e3:.3f} ms (period {period * 1e3:g} ms)")
