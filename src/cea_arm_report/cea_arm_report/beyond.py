"""``beyond``: the report's scenario past the report: computed torque and a payload the controller does not know.

    ros2 run cea_arm_report beyond [--payloads 0 1 2 3 4 5] [--payload-position X Y Z] [--out DIR]

For each control law (PD + gravity, computed torque; gains ``design_pd_gains`` at the 1 ms
period, the controller's defaults) and each payload mass [kg] (a point mass at
``--payload-position`` in the tool frame, ``payload.with_payload``), the model's own closed
loop (``tracking.simulate_tracking``: the law evaluated with the NOMINAL model every
1 ms and held, the arm WITH the payload on the simulator's core ``ArmSimulation``, RK4 at
0.1 ms, with its torque limits and hard stops) runs the report's Q20 scenario: holding q_di, then the quintic
q_di -> q_df in t_f = 0.5 s, then 0.5 s more holding q_df. The hold before the move is
the arm at rest where the law's torque balances the payload's weight
(``hold_equilibrium``): the controller does not know the payload, so the arm sags there
first, as it does in the simulator node after start-up. Written to ``--out``: the table
(``beyond.txt``, also printed), the numbers (``beyond.json``) and a plot (``beyond.png``) of
the largest tracking error per joint and the peak torques against the payload.

No ROS here. The simulator node takes the same payload (parameters ``payload_mass``,
``payload_position``) and the controller the same law (``law``); a test of cea_arm_control
runs the two nodes and compares their tracking error with ``scenario_run``.
"""

from __future__ import annotations

import argparse
import functools
import json
import sys
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from cea_arm_model.constants import CONTROL_PERIOD, TRACKING_TOLERANCE
from cea_arm_model.control_design import design_pd_gains, law_torque
from cea_arm_model.control_law import LAWS, check_law
from cea_arm_model.dynamics import gravity_torque
from cea_arm_model.params import ArmParams, load_params
from cea_arm_model.payload import with_payload
from cea_arm_model.trajectory import quintic

from .scenario import load_report_scenario
from .tracking import TrackingRun, simulate_tracking

#: Simulated time [s] after the quintic's end that the sweep keeps watching (the demo's settle).
SETTLE = 0.5
#: The simulator node's physics step [s] (its default), which the sweep integrates with.
PHYSICS_STEP = 1e-4
DEFAULT_PAYLOADS = (0.0, 1.0, 2.0, 3.0, 4.0, 5.0)


@dataclass(frozen=True)
class SweepRow:
    """One run: ``law``, ``payload_mass`` [kg]; max_error (6,) max_t |q_d - q| [rad];
    peak_torque (6,) max_t |tau| [N m]; saturated_updates (6,) control updates clipped per
    joint; contacts: hard-stop contacts; sag (6,): q_di - q at the start (the hold's
    deflection under the payload) [rad]."""

    law: str
    payload_mass: float
    max_error: np.ndarray
    peak_torque: np.ndarray
    saturated_updates: np.ndarray
    contacts: int
    sag: np.ndarray


def designed_gains(params: ArmParams, law: str, period: float = CONTROL_PERIOD) -> tuple[np.ndarray, np.ndarray]:
    """(kp, kd) (6,) of ``law`` designed for ``period`` (the controller's defaults at 1 ms)."""
    design = design_pd_gains(params, period, law=check_law(law))
    return design.kp, design.kd


def hold_equilibrium(params: ArmParams, plant: ArmParams, law: str, kp, kd, q_hold) -> np.ndarray:
    """The configuration (6,) [rad] where the arm ``plant`` rests while the law (with the
    controller's model ``params``) holds ``q_hold``: law torque at rest = G_plant(q).

    ``q_hold`` itself when the two models agree on gravity. Raises ValueError when no such
    rest exists within the torque limits (the law cannot hold the payload).
    """
    from scipy.optimize import root

    q_hold = np.asarray(q_hold, dtype=float)
    zero = np.zeros_like(q_hold)
    limit = np.full(q_hold.shape, np.inf)

    def residual(q):
        tau, _ = law_torque(params, law, q, zero, q_hold, zero, zero, kp, kd, limit)
        return tau - gravity_torque(plant, q)

    if np.max(np.abs(residual(q_hold))) == 0.0:
        return q_hold.copy()
    sol = root(residual, q_hold)
    tau, _ = law_torque(params, law, sol.x, zero, q_hold, zero, zero, kp, kd, limit)
    # hybr may stop at the rounding floor without claiming success: the residual [N m] is what counts
    # (1e-6 N m against stiffnesses >= 1e3 N m/rad: under 1e-9 rad).
    if np.max(np.abs(residual(sol.x))) > 1e-6 or np.any(np.abs(tau) > params.torque_limit):
        raise ValueError(f"{law}: no rest holding {q_hold.round(4).tolist()} within the torque limits "
                         f"with this payload ({sol.message})")
    return sol.x


def scenario_reference(scenario=None):
    """The report's quintic q_di -> q_df in t_f as a vectorised reference t -> (q, qdot, qddot)."""
    sc = load_report_scenario() if scenario is None else scenario
    return functools.partial(quintic, sc.q_di, sc.q_df, sc.t_f)


def scenario_run(params: ArmParams, law: str, payload_mass: float = 0.0, payload_position=(0.0, 0.0, 0.0), *,
                 gains=None, q0=None, qdot0=None, settle: float = SETTLE,
                 physics_step: float = PHYSICS_STEP) -> TrackingRun:
    """The report's scenario under ``law`` with the payload on the simulated arm only.

    gains (kp, kd): default ``designed_gains(params, law)``. q0, qdot0 (6,): the state at the
    quintic's start, default the hold's rest (``hold_equilibrium``) at rest. The run spans
    [0, t_f + settle] [s] with the quintic starting at 0.
    """
    sc = load_report_scenario()
    kp, kd = designed_gains(params, law) if gains is None else gains
    plant = with_payload(params, payload_mass, payload_position)
    if q0 is None:
        q0 = hold_equilibrium(params, plant, law, kp, kd, sc.q_di)
    return simulate_tracking(params, scenario_reference(sc), kp, kd, t_final=sc.t_f, t_end=sc.t_f + settle,
                             control_period=CONTROL_PERIOD, physics_step=physics_step, q0=q0, qdot0=qdot0,
                             law=law, plant=plant, hard_stops=True)


def sweep(params: ArmParams, payloads=DEFAULT_PAYLOADS, payload_position=(0.0, 0.0, 0.0), laws=LAWS,
          progress=None) -> list[SweepRow]:
    """``scenario_run`` for every law and payload mass [kg]; one SweepRow each (laws outer)."""
    q_di = load_report_scenario().q_di
    rows = []
    for law in laws:
        gains = designed_gains(params, law)
        for mass in payloads:
            run = scenario_run(params, law, float(mass), payload_position, gains=gains)
            rows.append(SweepRow(law=law, payload_mass=float(mass), max_error=run.max_abs_error,
                                 peak_torque=run.peak_torque, saturated_updates=run.updates_saturated,
                                 contacts=len(run.contacts), sag=q_di - run.q[0]))
            if progress is not None:
                progress(f"{law}, payload {mass:g} kg: max |error| {run.max_abs_error.max():.4f} rad")
    return rows


def format_table(rows: list[SweepRow], params: ArmParams, payload_position) -> str:
    """The sweep as a text table: per law and payload, max |error| and peak |tau| per joint."""
    joints = "".join(f"{f'j{j + 1}':>8}" for j in range(6))
    lines = [
        "The report's scenario (hold q_di, quintic q_di -> q_df in 0.5 s, 0.5 s holding q_df) with a point payload",
        f"at {list(payload_position)} m in the tool frame, unknown to the controller (its model stays nominal);",
        f"1 ms control, RK4 at {PHYSICS_STEP * 1e3:g} ms, torque limits {params.torque_limit.round(0).tolist()} N m,"
        " the simulator's hard stops; designed gains of each law.",
        f"Tracking criterion {TRACKING_TOLERANCE:g} rad. 'sat' = control updates clipped at a torque limit (all joints).",
        "",
    ]
    for law in dict.fromkeys(r.law for r in rows):
        lines.append(f"law {law}")
        lines.append(f"{'payload':>8} | max |q_d - q| [rad]{'':<29}| peak |tau| [N m]{'':<32}| {'sat':>5}")
        lines.append(f"{'[kg]':>8} |{joints} |{joints} |")
        for r in (r for r in rows if r.law == law):
            err = "".join(f"{v:>8.4f}" for v in r.max_error)
            tau = "".join(f"{v:>8.1f}" for v in r.peak_torque)
            lines.append(f"{r.payload_mass:>8g} |{err} |{tau} | {int(r.saturated_updates.sum()):>5}")
        lines.append("")
    return "\n".join(lines).rstrip() + "\n"


def plot_sweep(rows: list[SweepRow], params: ArmParams, path: Path) -> Path:
    """Max |error| per joint and peak |tau| / limit per joint against the payload, one column per law."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    laws = list(dict.fromkeys(r.law for r in rows))
    fig, axes = plt.subplots(2, len(laws), figsize=(5.5 * len(laws), 7), sharex=True, sharey="row", squeeze=False)
    for c, law in enumerate(laws):
        sel = [r for r in rows if r.law == law]
        m = np.array([r.payload_mass for r in sel])
        err = np.array([r.max_error for r in sel])
        tau = np.array([r.peak_torque for r in sel]) / params.torque_limit
        for j in range(6):
            axes[0, c].plot(m, err[:, j], marker="o", label=f"joint {j + 1}")
            axes[1, c].plot(m, tau[:, j], marker="o", label=f"joint {j + 1}")
        axes[0, c].axhline(TRACKING_TOLERANCE, color="k", ls="--", lw=0.8, label=f"{TRACKING_TOLERANCE:g} rad")
        axes[1, c].axhline(1.0, color="k", ls="--", lw=0.8, label="torque limit")
        axes[0, c].set_title(law.replace("_", " "))
        axes[1, c].set_xlabel("payload mass [kg] (unknown to the controller)")
    axes[0, 0].set_ylabel("max |q_d - q| [rad]")
    axes[1, 0].set_ylabel("peak |tau| / limit")
    axes[0, -1].legend(fontsize=8)
    for ax in axes.ravel():
        ax.grid(alpha=0.3)
    fig.suptitle("Report scenario (quintic q_di -> q_df, 0.5 s) with a payload at the tool")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def _rows_json(rows: list[SweepRow]) -> list:
    return [{"law": r.law, "payload_mass": r.payload_mass, "max_error": r.max_error.tolist(),
             "peak_torque": r.peak_torque.tolist(), "saturated_updates": r.saturated_updates.tolist(),
             "contacts": r.contacts, "sag": r.sag.tolist()} for r in rows]


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(prog="beyond", description=__doc__.splitlines()[0],
                                     usage="%(prog)s [options] (--help lists them)")  # a usage error: 2 lines
    parser.add_argument("--payloads", type=float, nargs="+", default=list(DEFAULT_PAYLOADS),
                        help="payload masses [kg], each >= 0 (default: 0 1 2 3 4 5)")
    parser.add_argument("--payload-position", type=float, nargs=3, default=[0.0, 0.0, 0.0], metavar=("X", "Y", "Z"),
                        help="payload position [m] in the tool frame (default 0 0 0: the tool point)")
    parser.add_argument("--out", type=Path, default=Path("beyond"), help="output folder (default: ./beyond)")
    parser.add_argument("--no-plot", action="store_true", help="skip the plot")
    args = parser.parse_args(argv)
    params = load_params()
    for mass in args.payloads:
        try:
            with_payload(params, mass, args.payload_position)
        except ValueError as err:
            parser.error(str(err))
    try:
        args.out.mkdir(parents=True, exist_ok=True)
        probe = args.out / ".beyond_write_test"
        probe.write_text("")
        probe.unlink()
    except OSError as err:
        print(f"beyond: cannot write to --out {args.out}: {err}", file=sys.stderr)
        return 1
    rows = sweep(params, args.payloads, args.payload_position,
                 progress=lambda text: print(f"  {text}", file=sys.stderr, flush=True))
    table = format_table(rows, params, args.payload_position)
    print(table, end="")
    (args.out / "beyond.txt").write_text(table)
    (args.out / "beyond.json").write_text(json.dumps(
        {"payload_position": list(args.payload_position), "rows": _rows_json(rows)}, indent=2))
    written = [args.out / "beyond.txt", args.out / "beyond.json"]
    if not args.no_plot:
        written.append(plot_sweep(rows, params, args.out / "beyond.png"))
    print("wrote " + ", ".join(str(p) for p in written))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
