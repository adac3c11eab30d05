"""Re-simulate a recorded run: its applied torques through the simulator core, its states compared.

The bag's ``<namespace>/cea_arm_sim/run_parameters`` (``cea_arm_ros.run_parameters``) says what
the run was simulated with: the model file (its SHA-256 must be this install's), the payload,
the physics step and the publish rate. ``cea_arm_model.simulation.ArmSimulation`` is built
with them, from the first recorded state, and each recorded ``joint_states`` message's effort,
the torque the simulator applied over the period that ended at its stamp, is applied again for
one period (a period the brakes held, recorded as zero torque and zero velocity at an unchanged
position, is re-run braked). The simulated positions and velocities are compared with the
recorded ones at every stamp, bit for bit; the simulation runs on from its own states, so a
divergence shows how far it grows. The simulator is deterministic in both modes given the
torques it applied, so a run recorded in realtime re-simulates identically too; what realtime
cannot give again is which command arrived in which period, which the recorded torques carry.
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np

from .errors import BagError
from .reader import BagReader
from .run_data import load_run, stamps_ns, stream_topic

#: Where the simulator's run parameters are, under the run's namespace.
RUN_PARAMETERS = "cea_arm_sim/run_parameters"


@dataclass
class Resimulation:
    """The outcome: ``periods`` re-simulated (``braked`` of them with the brakes on), the first
    stamp [s] whose state differs (None: identical), the largest |recorded - re-simulated|
    position [rad] and velocity [rad/s] per joint, and the simulated / wall time of the core."""

    record: dict
    periods: int
    braked: int
    first_divergence: float | None
    largest_position: np.ndarray
    largest_velocity: np.ndarray
    simulated: float
    wall: float

    @property
    def identical(self) -> bool:
        return self.first_divergence is None


def read_run_parameters(bag: BagReader, namespace: str = "/") -> dict:
    """The first run-parameters record of the bag; BagError when it has none or it is unreadable."""
    from cea_arm_ros.run_parameters import decode

    topic = stream_topic(bag, RUN_PARAMETERS, namespace)
    if topic is None:
        raise BagError(f"no {RUN_PARAMETERS} under namespace '{namespace}': the run's simulator parameters "
                       "were not recorded (a bag from before they were), so it cannot be re-simulated")
    for _, msg in bag.deserialized(topic):
        try:
            return decode(msg.data)
        except ValueError as err:
            raise BagError(f"{topic}: {err}") from err
    raise BagError(f"{topic}: no message")


def read_this_arms_run_parameters(bag: BagReader, params, namespace: str = "/") -> dict:
    """``read_run_parameters``, checked to be of this install's arm ``params``: BagError when the
    run was simulated with another model file (its SHA-256) or another robot's joints."""
    from cea_arm_model.params import params_digest

    record = read_run_parameters(bag, namespace)
    if record["model_sha256"] != params_digest():
        raise BagError(f"simulated with another model file (sha256 {record['model_sha256'][:12]}...) than this "
                       f"install's cea_arm.toml ({params_digest()[:12]}...)")
    if record["joint_names"] != list(params.joint_names):
        raise BagError(f"another robot's joints: the run's {record['joint_names']}, this arm's "
                       f"{list(params.joint_names)}")
    return record


def resimulate(path, namespace: str = "/") -> Resimulation:
    """Re-simulate the run of the bag at ``path`` (see the module docstring). BagError naming
    what is wrong: no run parameters, another model file or robot, no joint_states, a gap."""
    from cea_arm_model import load_params
    from cea_arm_model.payload import with_payload
    from cea_arm_model.simulation import ArmSimulation

    params = load_params()
    with BagReader(path) as bag:
        record = read_this_arms_run_parameters(bag, params, namespace)
        streams = load_run(bag, params.joint_names, namespace)
    states = streams.get("joint_states")
    if states is None or len(states.t) < 2:
        raise BagError(f"fewer than two joint_states messages under namespace '{namespace}'")
    stamps = stamps_ns(states.t)
    order = np.argsort(stamps, kind="stable")
    keep = order[np.concatenate(([True], np.diff(stamps[order]) != 0))]   # a state sent twice (start-up): once
    stamps, q, qdot, tau = stamps[keep], states.position[keep], states.velocity[keep], states.effort[keep]
    arm = with_payload(params, record["payload_mass"], record["payload_position"])
    limit = np.maximum(np.asarray(record["torque_limits"]), np.abs(tau).max(axis=0))   # never re-saturate
    sim = ArmSimulation(arm, record["physics_step"], record["publish_rate"], q[0], qdot[0], limit)
    gaps = np.nonzero(np.diff(stamps) != sim.period_ns)[0]
    if len(gaps):
        k = gaps[0]
        raise BagError(f"joint_states jumps from {stamps[k] * 1e-9:.6f} s to {stamps[k + 1] * 1e-9:.6f} s "
                       f"(the period is {sim.period_ns * 1e-9:g} s): the torques of the periods between are not recorded")
    braked = (~tau.any(axis=1)) & (~qdot.any(axis=1))
    braked[1:] &= (q[1:] == q[:-1]).all(axis=1)
    braked[0] = False
    position, velocity = np.empty_like(q[1:]), np.empty_like(qdot[1:])
    started = time.perf_counter()
    for k in range(1, len(stamps)):
        sim.advance(tau[k], braked=bool(braked[k]))
        position[k - 1], velocity[k - 1] = sim.q, sim.qdot
    wall = time.perf_counter() - started
    differs = np.nonzero(((position != q[1:]) | (velocity != qdot[1:])).any(axis=1))[0]
    return Resimulation(record, len(stamps) - 1, int(braked.sum()),
                        float(stamps[differs[0] + 1] * 1e-9) if len(differs) else None,
                        np.abs(position - q[1:]).max(axis=0), np.abs(velocity - qdot[1:]).max(axis=0),
                        (len(stamps) - 1) * sim.period_ns * 1e-9, wall)
