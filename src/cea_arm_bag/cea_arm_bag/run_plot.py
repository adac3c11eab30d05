"""PNG figures of a recorded run (the report's figures 15-17 and joint velocities)."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from .run_data import JointStream


def _grid(plt, title: str):
    fig, axes = plt.subplots(3, 2, figsize=(11, 9), sharex=True)
    fig.suptitle(title)
    return fig, axes.ravel()


def plot_run(run: dict[str, JointStream], params, out_dir) -> list[Path]:
    """Write positions.png (fig. 15), tracking_error.png (fig. 16), torques.png (fig. 17),
    velocities.png into ``out_dir``; returns the paths written."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    names = params.joint_names
    written = []
    js = run.get("joint_states")
    te = run.get("tracking_error")
    t0 = min(s.t[0] for s in run.values() if len(s.t))

    def save(fig, name):
        path = out_dir / name
        fig.tight_layout()
        fig.savefig(path, dpi=110)
        plt.close(fig)
        written.append(path)

    def panels(title, t, values, unit, name, symmetric_limits=None):
        """One subplot per joint of ``values`` (M, 6) against ``t`` (M,) [s], lines at +-limits."""
        fig, axes = _grid(plt, title)
        for k, ax in enumerate(axes):
            ax.plot(t - t0, values[:, k])
            if symmetric_limits is not None:
                lim = symmetric_limits[k]
                ax.axhline(lim, color="r", lw=0.8); ax.axhline(-lim, color="r", lw=0.8)
            ax.set_title(names[k]); ax.set_ylabel(unit); ax.grid(True)
        axes[-1].set_xlabel("t [s]"); axes[-2].set_xlabel("t [s]")
        save(fig, name)

    if js is not None and len(js.t):
        fig, axes = _grid(plt, "Joint positions (fig. 15)")
        for k, ax in enumerate(axes):
            ax.plot(js.t - t0, js.position[:, k], label="q")
            if te is not None and len(te.t):
                q_at = np.interp(te.t, js.t, js.position[:, k])
                ax.plot(te.t - t0, q_at + te.position[:, k], "--", label="q_d")
            ax.axhline(params.q_min[k], color="r", lw=0.8, label="limits")
            ax.axhline(params.q_max[k], color="r", lw=0.8)
            ax.set_title(names[k]); ax.set_ylabel("rad"); ax.grid(True)
        axes[0].legend(); axes[-1].set_xlabel("t [s]"); axes[-2].set_xlabel("t [s]")
        save(fig, "positions.png")

        panels("Joint velocities", js.t, js.velocity, "rad/s", "velocities.png")
        panels("Applied joint torques (fig. 17)", js.t, js.effort, "N m", "torques.png", params.torque_limit)

    if te is not None and len(te.t):
        panels("Tracking error q_d - q (fig. 16)", te.t, te.position, "rad", "tracking_error.png")
    return written
