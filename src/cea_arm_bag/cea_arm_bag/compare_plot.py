"""Overlay plots of two compared runs (``compare.Comparison``): per quantity, a figure with a
row per joint, both runs on the same axes (left) and their difference (right)."""

from __future__ import annotations

from pathlib import Path


def plot_comparison(comparison, joint_names, out_dir, label_a: str = "A", label_b: str = "B") -> list[Path]:
    """One PNG per compared quantity in ``out_dir`` (``compare_<quantity>.png``); the paths written."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    written = []
    for d in comparison.differences:
        if not len(d.t):
            continue
        t = d.t - d.t[0]
        fig, axes = plt.subplots(len(joint_names), 2, figsize=(12, 2.2 * len(joint_names)), sharex=True)
        fig.suptitle(f"{d.name}: {label_a} and {label_b} (left), {label_a} - {label_b} (right)")
        for k, name in enumerate(joint_names):
            left, right = axes[k]
            left.plot(t, d.a[:, k], label=label_a)
            left.plot(t, d.b[:, k], "--", label=label_b)
            left.set_ylabel(f"{name} [{d.unit}]")
            right.plot(t, d.a[:, k] - d.b[:, k], color="tab:red")
            if d.tolerance > 0:
                right.axhline(d.tolerance, color="k", lw=0.6)
                right.axhline(-d.tolerance, color="k", lw=0.6)
            for ax in (left, right):
                ax.grid(True)
        axes[0][0].legend(loc="best")
        for ax in axes[-1]:
            ax.set_xlabel("t [s] from the first common stamp")
        fig.tight_layout()
        path = out_dir / f"compare_{d.name.replace(' ', '_')}.png"
        fig.savefig(path, dpi=90)
        plt.close(fig)
        written.append(path)
    return written
