"""A plan reaches the controller or its goal is answered ERROR, whatever order the stack starts in.

The stack (simulator, controller, planner) and a ``joint_trajectory`` reader of the test's
own are started in a random order (seeded), a goal sent the moment the planner's goal
subscription matches; later rounds restart a random part of them (plan_rounds.py says how).
Every round's plan is executed (the arm reaches the goal on joint_states) or its goal
refused; none is reported OK and left unexecuted: with the planner's ``command_interface``
``topic`` (another reader matching ``joint_trajectory`` before the controller's must not let a
plan go out unheard) and ``action`` (a goal of the controller's follow_joint_trajectory
action), half the rounds each. Then the same with the stack split over two hosts (network
namespaces, ``part:=robot`` / ``part:=workstation``'s placement).
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

import pytest

ROUNDS_SCRIPT = Path(__file__).with_name("plan_rounds.py")
ROUNDS, SEED = 20, 20261223
#: The planner's two ways of sending a plan, ROUNDS // 2 rounds each (a round costs the same in both).
COMMAND_INTERFACES = ("topic", "action")


def run_rounds(group, command_prefix, rounds: int, seed: int, log_dir: Path, timeout: float, extra=()) -> dict:
    """Run plan_rounds.py (after ``command_prefix``) in ``group``; its RESULT counts and round lines."""
    proc = group.start_command([*command_prefix, sys.executable, str(ROUNDS_SCRIPT), "--rounds", str(rounds),
                                "--seed", str(seed), "--log-dir", str(log_dir), *extra], name="plan_rounds")
    code = proc.popen.wait(timeout=timeout)
    text = proc.log_text()
    assert code == 0, f"plan_rounds exited {code}:\n{text[-4000:]}"
    lines = [line for line in text.splitlines() if line.startswith("RESULT ")]
    assert lines, text[-4000:]
    result = json.loads(lines[-1][len("RESULT "):])
    result["lines"] = [json.loads(line[len("round "):]) for line in text.splitlines() if line.startswith("round {")]
    return result


def check_rounds(result: dict, rounds: int, where: str) -> None:
    """Every round executed or refused, none lost; the counts printed for the record."""
    print(f"{where}: {rounds} rounds: {result['executed']} executed, {result['error']} ERROR "
          f"({result['refusals']}), {result['lost']} OK but not executed; "
          f"{result['received_by_own_reader']} plans at the test's own reader")
    for r in result["lines"]:
        print(f"  round {r['round']:2d}: {' '.join(r['order']):34s} {r['outcome']:8s} {r.get('refusal') or '':14s} "
              f"stop {r['stop']:.1f} s, goal {r['goal_after']:.1f} s after the last start, answer {r['answer_after']:.2f} s")
    lost = [r for r in result["lines"] if r["outcome"] == "lost"]
    assert not lost, f"plans reported OK but never executed: {lost}"
    assert result["rounds"] == rounds and result["executed"] + result["error"] == rounds, result
    assert result["executed"] > 0, f"no plan executed at all: {result['lines']}"


@pytest.mark.slow
@pytest.mark.timeout(900)
@pytest.mark.parametrize("command_interface", COMMAND_INTERFACES)
def test_every_plan_is_executed_or_refused_whatever_the_start_order(processes, tmp_path, command_interface):
    result = run_rounds(processes, (), ROUNDS // 2, SEED, tmp_path / "stack", timeout=850,
                        extra=("--command-interface", command_interface))
    check_rounds(result, ROUNDS // 2, f"one host, {command_interface}")


#: Rounds over two hosts: as many as on one host (each costs about as much: process starts dominate).
TWO_HOST_ROUNDS = ROUNDS


@pytest.mark.slow
@pytest.mark.timeout(900)
@pytest.mark.parametrize("command_interface", COMMAND_INTERFACES)
def test_every_plan_is_executed_or_refused_across_two_hosts(on_hosts, tmp_path, command_interface):
    """The robot (simulator, controller) and the workstation (planner, the test's reader and goals)
    on two network namespaces, talking over the veth only (conftest.hosts_env)."""
    from cea_arm_ros.netns import TwoHosts

    hosts, group = on_hosts
    robot = " ".join(hosts.exec_prefix(TwoHosts.ROBOT))
    result = run_rounds(group, hosts.exec_prefix(TwoHosts.WORKSTATION), TWO_HOST_ROUNDS // 2, SEED,
                        tmp_path / "stack", timeout=850,
                        extra=("--robot-prefix", robot, "--command-interface", command_interface))
    check_rounds(result, TWO_HOST_ROUNDS // 2, f"two hosts, {command_interface}")
