"""Two recorded runs compared on simulated time: what differs, per joint, and whether they agree.

The runs are aligned on the stamps both have (``header.stamp``, simulated time: every state of
a run has one, 1 ms apart), or (``align="motions"``) motion by motion: run B's stamps are
shifted, from each of its motions' start to the next, by the whole periods that put that
motion's start on run A's (the two runs must have as many motions; the hold before the first
goes with the first). That compares two runs whose goals came at different times (two demo
runs with different laws: each goal goes out a settling time after the previous plan's end);
a rerun, which replays the goals at their recorded times, aligns on the stamps. Compared per joint: the positions and the applied
torques (``joint_states``), the tracking error (``tracking_error``) and the commands
(``effort_commands``); each with its largest absolute difference and the first stamp where it
exceeds its tolerance. Each run also gets its own facts: the commands at a joint's torque limit
(saturations), its motions (the plans' receive times and durations) and its goals' outcomes
(``planner_status``). The runs agree when every difference is within its tolerance, both have
the same stamps, and their goals ended alike.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from .errors import BagError
from .reader import BagReader
from .run_data import JointStream, load_plans, load_run, stamps_ns, stream_topic

#: Tolerances of two runs that must be the same run: every difference 0.
EXACT = {"position": 0.0, "error": 0.0, "torque": 0.0}
#: (stream, field, what it is, unit, tolerance key): the quantities compared.
QUANTITIES = (
    ("joint_states", "position", "position", "rad", "position"),
    ("tracking_error", "position", "tracking error", "rad", "error"),
    ("joint_states", "effort", "applied torque", "N m", "torque"),
    ("effort_commands", "effort", "command", "N m", "torque"),
)


@dataclass
class Difference:
    """One quantity of two runs at their common stamps: ``t`` (K,) [s], the two runs' values
    ``a``, ``b`` (K, n_joints), the largest |a - b| per joint and the first time [s] it exceeded
    ``tolerance`` (None when it never did)."""

    name: str
    unit: str
    tolerance: float
    t: np.ndarray
    a: np.ndarray
    b: np.ndarray
    only_a: int  # stamps of this stream in run A only
    only_b: int

    @property
    def largest(self) -> np.ndarray:
        return np.abs(self.a - self.b).max(axis=0) if len(self.t) else np.zeros(self.a.shape[1])

    @property
    def first_beyond(self) -> float | None:
        over = np.nonzero((np.abs(self.a - self.b) > self.tolerance).any(axis=1))[0]
        return float(self.t[over[0]]) if len(over) else None

    @property
    def agrees(self) -> bool:
        return self.only_a == 0 and self.only_b == 0 and self.first_beyond is None


@dataclass
class RunFacts:
    """What one run did: saturated commands per joint, motions (receive time, duration) [s] and
    the goals' outcomes (goal id -> the result's message), in the bag's order."""

    saturations: np.ndarray
    motions: list = field(default_factory=list)
    outcomes: dict = field(default_factory=dict)


@dataclass
class Comparison:
    differences: list  # [Difference]
    facts_a: RunFacts
    facts_b: RunFacts

    @property
    def agrees(self) -> bool:
        return all(d.agrees for d in self.differences) and self.facts_a.outcomes == self.facts_b.outcomes


def motion_shift(starts_a, starts_b, period: float):
    """The function taking run B's stamps [ns] (array) onto run A's clock, motion by motion
    (``starts_*``: the motions' start times [s]); BagError if the runs have not as many motions."""
    if len(starts_a) != len(starts_b) or not len(starts_a):
        raise BagError(f"aligning on motions needs as many in both runs, got {len(starts_a)} and {len(starts_b)}")
    period_ns = int(round(period * 1e9))
    bounds = stamps_ns(starts_b)
    shifts = np.round((np.asarray(starts_a) - np.asarray(starts_b)) / period) * period_ns

    def shift(t_ns: np.ndarray) -> np.ndarray:
        k = np.clip(np.searchsorted(bounds, t_ns, side="right") - 1, 0, len(bounds) - 1)
        return t_ns + shifts[k].astype(np.int64)
    return shift


def difference(a: JointStream, b: JointStream, values: str, name: str, unit: str, tolerance: float,
               shift_b=None) -> Difference:
    """``values`` (a JointStream field) of ``a`` and ``b`` at the stamps both have (B's through
    ``shift_b`` when given, ``motion_shift``)."""
    ta, tb = stamps_ns(a.t), stamps_ns(b.t)
    if shift_b is not None:
        tb = shift_b(tb)
    common, ia, ib = np.intersect1d(ta, tb, return_indices=True)
    return Difference(name, unit, tolerance, common * 1e-9, getattr(a, values)[ia], getattr(b, values)[ib],
                      only_a=len(np.setdiff1d(ta, tb)), only_b=len(np.setdiff1d(tb, ta)))


def run_facts(bag: BagReader, streams: dict, joint_names, torque_limit, namespace: str = "/") -> RunFacts:
    """Saturations (commands at ``torque_limit`` (n,) [N m]), motions and goals' outcomes of one bag."""
    from cea_arm_ros.diagnostics import status_values

    commands = streams.get("effort_commands")
    saturations = np.zeros(len(joint_names), dtype=int)
    if commands is not None and len(commands.t):
        saturations = (np.abs(commands.effort) >= np.asarray(torque_limit) * (1 - 1e-9)).sum(axis=0)
    motions = [(plan.t_receive, plan.duration) for plan in load_plans(bag, joint_names, namespace)]
    outcomes = {}
    topic = stream_topic(bag, "planner_status", namespace)
    if topic is not None:
        for _, status in bag.deserialized(topic):
            values = status_values(status)
            if values.get("phase") == "result" and "goal" in values:
                outcomes[values["goal"]] = status.message
    return RunFacts(saturations, motions, outcomes)


def compare_bags(path_a, path_b, joint_names, torque_limit, tolerances: dict, namespace: str = "/",
                 align: str = "stamps", period: float = 1e-3) -> Comparison:
    """Compare the runs of two bags (``tolerances``: {"position", "error", "torque"} -> [rad] or
    [N m]; ``align``: "stamps" or "motions", on whole ``period`` s). BagError, naming the bag, when
    one cannot be read or has no joint_states."""
    if align not in ("stamps", "motions"):
        raise BagError(f"align: expected stamps or motions, got {align!r}")
    loaded = []
    for path in (path_a, path_b):
        with BagReader(path) as bag:
            try:
                streams = load_run(bag, joint_names, namespace)
                if "joint_states" not in streams or not len(streams["joint_states"].t):
                    raise BagError(f"no joint_states messages under namespace '{namespace}'")
                facts = run_facts(bag, streams, joint_names, torque_limit, namespace)
            except BagError as err:
                raise BagError(f"{path}: {err}") from err
        loaded.append((streams, facts))
    (a, facts_a), (b, facts_b) = loaded
    shift = None
    if align == "motions":
        shift = motion_shift([m[0] for m in facts_a.motions], [m[0] for m in facts_b.motions], period)
    differences = [difference(a[stream], b[stream], values, name, unit, tolerances[key], shift)
                   for stream, values, name, unit, key in QUANTITIES if stream in a and stream in b]
    return Comparison(differences, facts_a, facts_b)


def report_lines(comparison: Comparison, joint_names, label_a: str = "A", label_b: str = "B") -> list[str]:
    """The comparison in words: a line per quantity and per run fact, then the verdict."""
    lines = []
    for d in comparison.differences:
        largest = ", ".join(f"{n} {v:.3g}" for n, v in zip(joint_names, d.largest))
        first = "never" if d.first_beyond is None else f"first at {d.first_beyond:.3f} s"
        extra = f"; stamps only in {label_a}: {d.only_a}, only in {label_b}: {d.only_b}" if d.only_a or d.only_b else ""
        lines.append(f"{d.name} [{d.unit}] over {len(d.t)} common stamps: largest |{label_a} - {label_b}| "
                     f"{largest}; beyond {d.tolerance:g} {first}{extra}")
    for label, facts in ((label_a, comparison.facts_a), (label_b, comparison.facts_b)):
        motions = ", ".join(f"{start:.3f} s + {duration:.3f} s" for start, duration in facts.motions) or "none"
        outcomes = ", ".join(f"goal {g}: {m}" for g, m in facts.outcomes.items()) or "none recorded"
        lines.append(f"{label}: saturated commands per joint {facts.saturations.tolist()}; motions {motions}; "
                     f"outcomes {outcomes}")
    if comparison.facts_a.outcomes != comparison.facts_b.outcomes:
        lines.append("the goals' outcomes differ")
    lines.append("AGREE: every difference within its tolerance" if comparison.agrees
                 else "DIFFER: beyond a tolerance, stamps or outcomes (above)")
    return lines
