"""Checks on a recorded run's data: tracking error bound, torque limits, gaps in a stream.

One implementation for ``bag check`` and for the demo's verdicts
(``cea_arm_bringup.demo_analysis``, which adds its scenario's own expectations). Each
check takes plain arrays (a ``run_data.JointStream``'s fields) and returns ``Check``
records: what was measured, against which threshold, pass or fail, and a line of text.
Angles [rad], torques [N m], times [s].
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class Check:
    """One checked property: the measured ``value`` against ``threshold`` [``unit``],
    ``passed``, and ``detail``, a sentence saying what was measured against what."""

    name: str
    value: float
    threshold: float
    passed: bool
    unit: str = ""
    detail: str = ""

    def line(self) -> str:
        return f"{'PASS' if self.passed else 'FAIL'}  {self.name}: {self.detail}"


def peak_per_joint(values: np.ndarray) -> np.ndarray:
    """max over samples of |values| (N, n) per joint, (n,); NaN entries (a field a message
    left empty) are ignored."""
    return np.nanmax(np.abs(values), axis=0)


def check_tracking(error: np.ndarray | None, joint_names, max_error: float,
                   name: str = "max tracking error {joint}") -> list[Check]:
    """Per joint, max |q_d - q| over ``error`` (N, 6) (tracking_error.position) <= ``max_error``
    [rad]; ``name`` formats each check's name from ``joint``."""
    if error is None or len(error) == 0:
        return [Check("tracking error", float("nan"), max_error, False, "rad", "no tracking_error messages in the bag")]
    return [Check(name.format(joint=j), float(e), max_error, bool(e <= max_error), "rad",
                  f"{e:.4f} rad (limit {max_error:g})")
            for j, e in zip(joint_names, peak_per_joint(error))]


def check_applied_torques(effort: np.ndarray | None, joint_names, torque_limit, name: str = "torque {joint}",
                  saturation_fails: bool = False) -> list[Check]:
    """Per joint, max |applied torque| over ``effort`` (N, 6) (joint_states.effort) against
    ``torque_limit`` (6,) [N m]: within the limit passes, or, with ``saturation_fails``,
    only strictly below it (a torque at the limit is a command the simulator saturated)."""
    if effort is None or len(effort) == 0:
        return [Check("torque limits", float("nan"), float("nan"), False, "N m", "no joint_states messages in the bag")]
    checks = []
    for j, p, lim in zip(joint_names, peak_per_joint(effort), np.asarray(torque_limit, dtype=float)):
        passed = p < lim if saturation_fails else p <= lim * (1 + 1e-9)
        checks.append(Check(name.format(joint=j), float(p), float(lim), bool(passed), "N m",
                            f"max |tau| {p:.2f} N m (limit {lim:g})"))
    return checks


def check_gaps(t: np.ndarray | None, period: float, name: str, tolerance: float = 0.5,
               allow_repeats: bool = False) -> Check:
    """No step between consecutive stamps ``t`` (N,) [s] longer than ``(1 + tolerance) *
    period`` [s]; the value is the largest step. Stamps must increase, or with
    ``allow_repeats`` not decrease (a re-sent message repeats its stamp)."""
    threshold = (1 + tolerance) * period
    if t is None or len(t) < 2:
        return Check(name, float("inf"), threshold, False, "s", "fewer than 2 messages")
    steps = np.diff(t)
    worst = float(np.max(steps))
    out_of_order = steps < 0 if allow_repeats else steps <= 0
    if np.any(out_of_order):
        return Check(name, worst, threshold, False, "s", f"{int(np.sum(out_of_order))} non-increasing stamps")
    bad = steps > threshold
    missing = int(np.sum(np.round(steps[bad] / period) - 1))
    return Check(name, worst, threshold, not bool(np.any(bad)), "s",
                 f"{len(t)} messages, {int(np.sum(bad))} gaps (~{missing} missing), "
                 f"largest step {worst * 1e3:.3f} ms (period {period * 1e3:g} ms)")


#: The 1 kHz streams ``bag check`` looks at for gaps and stamps, by default.
CHECKED_STREAMS = ("joint_states", "effort_commands", "tracking_error")


def bag_checks(streams: dict, joint_names, torque_limit, max_tracking_error: float, period: float,
               stream_names=CHECKED_STREAMS) -> list[Check]:
    """The verdicts of ``bag check`` on a run's streams (``run_data.load_run``: name ->
    JointStream): tracking error of ``tracking_error`` within ``max_tracking_error`` [rad],
    applied torques (``joint_states.effort``) within ``torque_limit`` (6,) [N m], and for
    each of ``stream_names`` strictly increasing stamps with no step longer than 1.5
    ``period`` [s]."""
    error, states = streams.get("tracking_error"), streams.get("joint_states")
    verdicts = check_tracking(None if error is None else error.position, joint_names, max_tracking_error)
    verdicts += check_applied_torques(None if states is None else states.effort, joint_names, torque_limit)
    for stream in stream_names:
        verdicts.append(check_gaps(streams[stream].t if stream in streams else None, period, f"no gaps in {stream}"))
    return verdicts
