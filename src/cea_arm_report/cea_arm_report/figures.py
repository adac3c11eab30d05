"""PNG figures of the report's results, drawn from ``reproduce.compute(...).data``.

Call with matplotlib's Agg backend selected (``reproduce.write_figures`` does it).
Lengths [m], angles [rad], times [s], torques [N m]; 3D plots in frame 0.
"""

from __future__ import annotations

from pathlib import Path

import matplotlib.pyplot as plt
import numpy as np

from cea_arm_model.cartesian import DEFAULT_ALPHA
from cea_arm_model.constants import TRACKING_TOLERANCE
from cea_arm_model.kinematics import link_frames
from cea_arm_model.params import ArmParams

_JOINT_COLOURS = plt.get_cmap("tab10").colors[:6]


def _save(fig, path: Path) -> Path:
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def _equal_axes(ax, points: np.ndarray) -> None:
    centre = (points.max(axis=0) + points.min(axis=0)) / 2.0
    half = max(float((points.max(axis=0) - points.min(axis=0)).max()) / 2.0, 0.1)
    for setter, c in zip((ax.set_xlim, ax.set_ylim, ax.set_zlim), centre):
        setter(c - half, c + half)
    ax.set_xlabel("x0 [m]")
    ax.set_ylabel("y0 [m]")
    ax.set_zlabel("z0 [m]")


def _frame(ax, g: np.ndarray, length: float, label: str) -> None:
    for k, colour in enumerate(("r", "g", "b")):
        ax.quiver(*g[:3, 3], *(length * g[:3, k]), color=colour, linewidth=2)
    ax.text(*g[:3, 3], f" {label}")


def pose(params: ArmParams, q, g_tool, axis, phi, title: str, path: Path) -> Path:
    """Robot skeleton (frame origins O_0..O_E), base and tool frames, rotation axis n."""
    frames = link_frames(params, q)
    origins = np.vstack([np.zeros(3), frames[:, :3, 3]])
    fig = plt.figure(figsize=(7, 6))
    ax = fig.add_subplot(projection="3d")
    ax.plot(*origins.T, "r--o", label="robot (frame origins O_0 .. O_E)")
    _frame(ax, np.eye(4), 0.25, "R_0")
    _frame(ax, g_tool, 0.2, "R_E")
    ax.quiver(*g_tool[:3, 3], *(0.35 * np.asarray(axis)), color="m", linewidth=2,
              label=f"rotation axis n, phi = {np.degrees(phi):.1f} deg")
    _equal_axes(ax, np.vstack([origins, origins[-1] + 0.35 * np.asarray(axis)]))
    ax.set_title(title + "\nframe axes: x red, y green, z blue")
    ax.legend(loc="upper left", fontsize=8)
    return _save(fig, path)


def ellipsoid(params: ArmParams, q, manip, title: str, path: Path) -> Path:
    """Velocity ellipsoid of Jv at O_E (semi-axes sigma_i along U_i) [m/s per rad/s]."""
    g = link_frames(params, q)[-1]
    u, v = np.meshgrid(np.linspace(0, 2 * np.pi, 40), np.linspace(0, np.pi, 20))
    sphere = np.stack([np.cos(u) * np.sin(v), np.sin(u) * np.sin(v), np.cos(v)], axis=-1)
    pts = g[:3, 3] + (sphere * manip.singular_values) @ manip.axes.T
    fig = plt.figure(figsize=(7, 6))
    ax = fig.add_subplot(projection="3d")
    ax.plot_surface(pts[..., 0], pts[..., 1], pts[..., 2], alpha=0.25, color="tab:blue")
    for k, colour in enumerate(("r", "g", "b")):
        s = manip.singular_values[k]
        ax.quiver(*g[:3, 3], *(s * manip.axes[:, k]), color=colour, linewidth=2,
                  label=f"U{k + 1} = ({', '.join(f'{c:.3f}' for c in manip.axes[:, k])}), "
                        f"sigma{k + 1} = {s:.4f} m/s per rad/s")
    _equal_axes(ax, pts.reshape(-1, 3))
    ax.set_title(f"{title}\nw = s1 s2 s3 = {manip.w:.4f}; semi-axes sigma_i in m/s per rad/s,\n"
                 "drawn from O_E on the metre axes (1 m/s per rad/s as 1 m)", fontsize=9)
    ax.legend(loc="upper left", fontsize=7)
    return _save(fig, path)


def line(x_des: np.ndarray, x_ik: np.ndarray, x_closed: np.ndarray, path: Path) -> Path:
    """Q9: the desired straight line and the tool path of the IK solutions."""
    fig = plt.figure(figsize=(7, 6))
    ax = fig.add_subplot(projection="3d")
    ax.plot(*x_des.T, "k-", linewidth=4, alpha=0.3, label="desired line")
    ax.plot(*x_ik.T, "b-", label="p_0E(q_d,k), Newton IK per sample (Q9)")
    ax.plot(*x_closed.T, "g--", label="closed-loop IK with joint-limit avoidance")
    ax.scatter(*x_des[0], color="k", label="start")
    ax.scatter(*x_des[-1], color="r", label="goal")
    _equal_axes(ax, np.vstack([x_des, x_ik]))
    ax.set_title(f"Q9: straight tool line, {x_des.shape[0]} samples")
    ax.legend(loc="upper left", fontsize=8)
    return _save(fig, path)


def joints(params: ArmParams, t: np.ndarray, curves: list, title: str, path: Path) -> Path:
    """Joint evolutions (label, q (M, 6), style) against each joint's limits."""
    fig, axes = plt.subplots(2, 3, figsize=(12, 6.5), sharex=True)
    for j, ax in enumerate(axes.ravel()):
        for label, q, style in curves:
            ax.plot(t[: q.shape[0]], q[:, j], style, label=label)
        ax.axhline(params.q_min[j], color="r", linestyle=":", label="limits")
        ax.axhline(params.q_max[j], color="r", linestyle=":")
        ax.set_title(f"joint {j + 1}")
        ax.set_ylabel("q [rad]")
        ax.grid(alpha=0.3)
    for ax in axes[1]:
        ax.set_xlabel("t [s]")
    axes[0, 0].legend(fontsize=7)
    fig.suptitle(title)
    fig.subplots_adjust(left=0.06, right=0.99, bottom=0.08, top=0.9, wspace=0.3, hspace=0.25)
    return _save(fig, path)


def _group_label(group) -> str:
    return "all six joints" if len(group) == 6 else "joints " + ", ".join(str(j + 1) for j in group)


def quintic_figure(t, q, qd, qdd, path: Path, coinciding: dict | None = None) -> Path:
    """Q19: the quintic's positions, velocities and accelerations per joint.

    ``coinciding``: {"q" | "qdot" | "qddot": groups of 0-based joints with equal curves}
    (``reproduce.coinciding_joints``); each panel says which curves lie on one another,
    and those are drawn with decreasing widths so every colour stays visible.
    """
    coinciding = coinciding or {}
    fig, axes = plt.subplots(1, 3, figsize=(13, 4.4))
    for name, data, ax, label in zip(("q", "qdot", "qddot"), (q, qd, qdd), axes,
                                     ("q [rad]", "qdot [rad/s]", "qddot [rad/s^2]")):
        groups = coinciding.get(name, [])
        for j in range(6):
            group = next((g for g in groups if j in g), [j])
            width = 1.5 + 2.0 * (len(group) - 1 - group.index(j))  # the first of a group widest
            ax.plot(t, data[:, j], color=_JOINT_COLOURS[j], linewidth=width, label=f"joint {j + 1}")
        ax.set_xlabel("t [s]")
        ax.set_ylabel(label)
        ax.grid(alpha=0.3)
        if groups:
            ax.set_title("; ".join(f"{_group_label(g)}: one curve" for g in groups), fontsize=9)
    axes[0].legend(fontsize=8)
    fig.suptitle(f"Q19: quintic q_di -> q_df, t_f = {t[-1]:g} s")
    fig.subplots_adjust(left=0.06, right=0.99, bottom=0.13, top=0.84, wspace=0.3)
    return _save(fig, path)


def tracking(run, title: str, path: Path) -> Path:
    """Q20: position vs reference, error, and applied torque (with limits) per joint.

    Curves are drawn at the control updates (the torque is constant in between).
    """
    stride = max(1, int(round(run.control_period / run.physics_step)))
    t = run.t[::stride]
    fig, axes = plt.subplots(3, 6, figsize=(18, 8), sharex=True)
    for j in range(6):
        c = _JOINT_COLOURS[j]
        axes[0, j].plot(t, run.q_d[::stride, j], "k--", linewidth=1, label="q_d")
        axes[0, j].plot(t, run.q[::stride, j], color=c, label="q")
        axes[0, j].set_title(f"joint {j + 1}")
        axes[1, j].plot(t, run.error[::stride, j], color=c)
        axes[1, j].axhline(TRACKING_TOLERANCE, color="r", linestyle=":")
        axes[1, j].axhline(-TRACKING_TOLERANCE, color="r", linestyle=":")
        axes[1, j].set_title(f"max |e| = {run.max_abs_error[j]:.4f} rad", fontsize=9)
        axes[2, j].step(t, run.tau[::stride, j], where="post", color=c)
        axes[2, j].axhline(run.torque_limit[j], color="r", linestyle=":")
        axes[2, j].axhline(-run.torque_limit[j], color="r", linestyle=":")
        n_sat = int(run.updates_saturated[j])
        if n_sat:
            axes[2, j].set_title(f"peak {run.peak_torque[j]:.0f} N m: SATURATED\non {n_sat} of {run.n_updates} "
                                 "updates", fontsize=9, color="r")
        else:
            axes[2, j].set_title(f"peak {run.peak_torque[j]:.0f} N m", fontsize=9)
        axes[2, j].set_xlabel("t [s]")
        for ax in axes[:, j]:
            ax.grid(alpha=0.3)
    axes[0, 0].set_ylabel("q [rad]")
    axes[1, 0].set_ylabel(f"error q_d - q [rad]\n(dotted: {TRACKING_TOLERANCE:g})")
    axes[2, 0].set_ylabel("torque [N m]\n(dotted: limit)")
    axes[0, 0].legend(fontsize=8)
    kp = ", ".join(f"{v:.0f}" for v in run.kp)
    kd = ", ".join(f"{v:.1f}" for v in run.kd)
    saturated = [j for j in range(6) if run.updates_saturated[j]]
    warning = (f"; torque held on its limit (saturated) on joint{'s' if len(saturated) > 1 else ''} "
               f"{', '.join(str(j + 1) for j in saturated)}" if saturated else "")
    fig.suptitle(f"{title}: control every {run.control_period * 1e3:g} ms (torque held), RK4 at "
                 f"{run.physics_step * 1e3:g} ms{warning}\nKp = ({kp}), Kd = ({kd})")
    fig.subplots_adjust(left=0.05, right=0.99, bottom=0.07, top=0.88, wspace=0.35, hspace=0.3)
    return _save(fig, path)


def draw_all(data: dict, params: ArmParams, sc, out_dir: Path) -> list:
    """Every figure of the reproduction into ``out_dir``; returns the paths in order."""
    out = []
    for name in ("q_i", "q_f"):
        q, g, n, phi = data[f"pose_{name}"]
        out.append(pose(params, q, g, n, phi, f"Q5: pose at {name} = {np.round(q, 4).tolist()}",
                        out_dir / f"pose_{name}.png"))
        q, manip = data[f"ellipsoid_{name}"]
        out.append(ellipsoid(params, q, manip, f"Q7: velocity ellipsoid at {name}", out_dir / f"ellipsoid_{name}.png"))
    open_loop, closed = data["open_loop"], data["closed_loop"]
    out.append(line(open_loop.x_des, data["x_ik"], closed.x, out_dir / "line_q9.png"))
    out.append(joints(params, open_loop.t, [("Newton IK per sample, no avoidance", open_loop.q_ik, "b-")],
                      "Q10: joints along the line without joint-limit avoidance", out_dir / "joints_q10.png"))
    out.append(joints(params, open_loop.t, [
        ("no avoidance (Q10)", open_loop.q_ik, "b:"),
        (f"report's open loop, alpha = {sc.line_alpha_report:g}", open_loop.q, "m-"),
        (f"closed-loop IK, alpha = {DEFAULT_ALPHA:g} (project)", closed.q, "g-"),
    ], "Q11: joints with joint-limit avoidance (report's open-loop method vs closed loop)",
        out_dir / "joints_q11.png"))
    out.append(quintic_figure(*data["quintic"], out_dir / "quintic_q19.png", data.get("quintic_coinciding")))
    titles = {"report_0.1ms": "Q20, report's gains, 0.1 ms loop", "report_1ms": "Q20, report's gains, 1 ms loop",
              "designed_1ms": "Q20, gains designed for 1 ms, 1 ms loop"}
    for key, run in data["tracking"].items():
        out.append(tracking(run, titles[key], out_dir / f"tracking_{key}.png"))
    return out
