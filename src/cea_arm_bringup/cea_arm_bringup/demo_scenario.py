"""The report's demo scenario: three motions, in order, as goals for the planner.

1. the quintic of Q18/Q19 from ``q_di`` to ``q_df`` in 0.5 s (the simulator starts at q_di,
   its default ``initial_positions``, read from the same model data);
2. a minimum-time joint move to ``q_i`` (``time_from_start`` zero);
3. the straight line of Q9-Q11 from the tool position at ``q_i``, (-0.1, -0.7, 0.3) m,
   to (0.64, -0.10, 1.14) m at the planner's Cartesian speed (default 1 m/s) with
   null-space joint-limit avoidance.

Angles [rad], positions [m] in the base frame 0, durations [s]. The numbers are those of
the report's, read from its scenario file (``cea_arm_report.scenario``).
``play`` sends them to the planner one after the other and follows each to its end. Held
(``held_run.HeldRun``: lockstep on one host), each goal goes out while the run holds at a
simulated time fixed by the motions before it (the first after ``settle`` of holding q_di, each
next one ``settle`` after the previous motion's planned end), so two runs are identical.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from cea_arm_report.scenario import load_report_scenario


@dataclass(frozen=True)
class JointMove:
    """A ``joint_goal``: goal configuration (6,) [rad], duration [s] (0 = minimum time)."""

    name: str
    goal: np.ndarray
    duration: float


@dataclass(frozen=True)
class CartesianLine:
    """A ``cartesian_goal``: target tool position (3,) [m] in frame 0."""

    name: str
    target: np.ndarray


@dataclass(frozen=True)
class Scenario:
    """The motions, in order."""

    motions: tuple


def report_scenario() -> Scenario:
    """The report's scenario, numbers from ``cea_arm_report.scenario.load_report_scenario``."""
    rep = load_report_scenario()
    end = ", ".join(f"{v:.2f}" for v in rep.line_end)
    return Scenario(
        motions=(
            JointMove(f"quintic q_di -> q_df in {rep.t_f:g} s", np.array(rep.q_df), float(rep.t_f)),
            JointMove("minimum-time joint move -> q_i", np.array(rep.q_i), 0.0),
            CartesianLine(f"straight line -> ({end}) m at the planner's speed", np.array(rep.line_end)),
        ),
    )


#: Wall time [s] a held run waits at a motion's end for the controller's result (sent by then
#: if it was sent at all: the run holds) before it runs on for another ``settle``.
RESULT_WAIT = 2.0


def play(client, group, scenario: Scenario, settle: float, timeout: float, progress,
         held=None) -> tuple[float, float]:
    """Play ``scenario``'s motions in order through ``client`` (``demo_client.ScenarioClient``)
    while the processes of ``group`` run, ``held`` (a ``held_run.HeldRun``, the simulator held
    at its first period) or not; (simulated, wall) duration [s] of the whole."""
    import time

    wall_start, sim_start = time.monotonic(), client.sim_time
    if held is not None:
        held.wait_matched()
        held.hold_at(held.whole_periods(settle), "the first goal")
    for k, motion in enumerate(scenario.motions, 1):
        progress(f"motion {k}/{len(scenario.motions)}: {motion.name}")
        execute(client, group, motion, settle, timeout, progress, held)
        progress(f"motion {k} done at t = {client.sim_time:.3f} s")
    return client.sim_time - sim_start, time.monotonic() - wall_start


def execute(client, group, motion, settle: float, timeout: float, progress, held=None) -> None:
    """Send one motion's goal, wait for the planner's answer and for the motion's end plus
    ``settle`` [s] of simulated time (``held``: hold there; see ``play``); ``demo_stack.RunFailed``
    if the planner refuses it. A goal the controller accepted through its action (phase
    ``accepted``) must then have succeeded: its result is waited for, and any other is
    RunFailed with the controller's words."""
    from diagnostic_msgs.msg import DiagnosticStatus

    from cea_arm_ros.messages import to_seconds

    from cea_arm_ros.diagnostics import status_values

    from .demo_client import status_duration
    from .demo_stack import RunFailed, spin_until
    from .held_run import POLL

    n_status, n_traj = len(client.statuses), len(client.trajectories)
    if isinstance(motion, JointMove):
        client.send_joint_goal(motion.goal, motion.duration)
    else:
        client.send_cartesian_goal(motion.target)

    def answers():  # a goal's answer (accepted, sent or refused), not an earlier goal's result
        return [s for s in client.statuses[n_status:] if status_values(s).get("phase") != "result"]

    spin_until(client, group, answers, timeout, f"planner_status after the goal '{motion.name}'",
               POLL if held is not None else 0.02)
    status = answers()[0]
    t_begin = client.sim_time
    if status.level != DiagnosticStatus.OK:
        raise RunFailed(f"the planner refused '{motion.name}': {status.message}")
    duration = status_duration(status)
    if duration is None:  # the status carries no duration: take it from the plan itself
        spin_until(client, group, lambda: len(client.trajectories) > n_traj, 10.0,
                   f"planned_trajectory for '{motion.name}'")
        duration = to_seconds(client.trajectories[-1].points[-1].time_from_start)
    progress(f"planned: {status.message} (duration {duration:.4f} s, starting at t = {t_begin:.3f} s)")
    if held is None:
        wait_sim_time(client, group, t_begin + duration + settle, timeout, 15.0, progress)
    else:  # taken over in the next period; the next goal goes out settle after the planned end
        held.hold_at(held.clock_ns() + held.period_ns + held.whole_periods(duration + settle),
                     f"the end of '{motion.name}'")
    if status_values(status).get("phase") != "accepted":  # sent on joint_trajectory: no result comes
        return
    goal = status_values(status).get("goal")

    def result():
        return [s for s in client.statuses if status_values(s).get("phase") == "result"
                and status_values(s).get("goal") == goal]

    if held is not None:
        import time

        deadline = time.monotonic() + timeout
        while True:
            try:
                spin_until(client, group, result, RESULT_WAIT, "a result", POLL)
                break
            except RunFailed:
                if time.monotonic() > deadline:
                    raise RunFailed(f"timed out after {timeout:.0f} s waiting for the controller's result of "
                                    f"'{motion.name}' (goal {goal})") from None
                held.hold_at(held.clock_ns() + held.whole_periods(settle), f"the result of '{motion.name}'")
    spin_until(client, group, result, timeout, f"the controller's result of '{motion.name}' (goal {goal})")
    outcome = result()[0]
    if status_values(outcome).get("result") != "succeeded":
        raise RunFailed(f"the controller did not complete '{motion.name}': {outcome.message}")
    progress(f"the controller completed '{motion.name}' (goal {goal}: {outcome.message})")


def wait_sim_time(client, group, t_end: float, timeout: float, stall: float, progress) -> None:
    """Follow the simulator's clock until ``t_end`` [s], a progress line every 2 s of wall time;
    RunFailed if it stalls for ``stall`` s of wall time or ``timeout`` passes."""
    import time

    from .demo_stack import RunFailed, check_alive, poll

    deadline = time.monotonic() + timeout
    last_t, last_change, last_print = client.sim_time, time.monotonic(), time.monotonic()
    while client.sim_time is None or client.sim_time < t_end:
        poll(client)
        now = time.monotonic()
        if client.sim_time != last_t:
            last_t, last_change = client.sim_time, now
        elif now - last_change > stall:
            raise RunFailed(f"the simulator's clock stopped at t = {last_t} s for {stall:.0f} s of wall time")
        if now > deadline:
            raise RunFailed(f"timed out after {timeout:.0f} s waiting for simulated time {t_end:.3f} s "
                            f"(now {client.sim_time} s)")
        if now - last_print > 2.0:
            last_print = now
            progress(f"  simulated t = {client.sim_time:.3f} s / {t_end:.3f} s")
        check_alive(group)
