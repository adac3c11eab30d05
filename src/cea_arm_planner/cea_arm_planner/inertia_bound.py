"""The inertia bound mu2 (largest eigenvalue of A(q) over the joint box) that seeds minimum times.

Computed by the model (``cea_arm_model.bounds.grid_bounds``) on a coarse grid and kept
in a small JSON cache keyed by the model's parameters and the grid, so a restart reads
it instead of recomputing. On the report's 4-per-joint grid mu2 = 10.1986 kg m^2, the
same as on 7 per joint (doc/reference.md, Q14). A grid only gives a lower bound of the true
maximum, which is one more reason the planner checks every plan by inverse dynamics.
"""

from __future__ import annotations

import hashlib
import json
import os
from pathlib import Path

import numpy as np

from cea_arm_model import ArmParams
from cea_arm_model.bounds import grid_bounds

CACHE_VERSION = 1


def default_cache_dir() -> Path:
    """``$ROS_HOME/cea_arm_planner`` (ROS_HOME defaults to ~/.ros, as ROS 2 uses it)."""
    ros_home = os.environ.get("ROS_HOME") or os.path.join(os.path.expanduser("~"), ".ros")
    return Path(ros_home) / "cea_arm_planner"


def _params_key(params: ArmParams, samples_per_joint: int) -> str:
    """A hash of everything A(q) depends on, the joint box and the grid."""
    digest = hashlib.sha256()
    for name in ("alpha", "d", "theta_offset", "r", "q_min", "q_max", "mass", "com", "inertia_com",
                 "reflected_inertia"):
        digest.update(name.encode())
        digest.update(np.ascontiguousarray(getattr(params, name), dtype=np.float64).tobytes())
    digest.update(f"{samples_per_joint}:{CACHE_VERSION}".encode())
    return digest.hexdigest()[:32]


def compute_inertia_bound(params: ArmParams, samples_per_joint: int) -> float:
    """mu2 [kg m^2] on a grid of ``samples_per_joint`` per joint, computed by the model."""
    return float(grid_bounds(params, samples_per_joint).mu2)


def inertia_bound(params: ArmParams, samples_per_joint: int = 4, cache_dir: Path | None = None) -> tuple[float, str]:
    """mu2 [kg m^2] from the cache when present, else computed and cached.

    Returns (mu2, where) with ``where`` 'cache <path>' or 'computed'. A cache that
    cannot be read or written is ignored (the value is then computed every time).
    """
    if int(samples_per_joint) != samples_per_joint or samples_per_joint < 2:
        raise ValueError(f"samples_per_joint: must be an integer >= 2, got {samples_per_joint!r}")
    directory = default_cache_dir() if cache_dir is None else Path(cache_dir)
    path = directory / f"mu2-{_params_key(params, int(samples_per_joint))}.json"
    try:
        cached = json.loads(path.read_text())
        mu2 = float(cached["mu2"])
        if np.isfinite(mu2) and mu2 > 0:
            return mu2, f"cache {path}"
    except (OSError, ValueError, KeyError, TypeError):
        pass
    mu2 = compute_inertia_bound(params, int(samples_per_joint))
    try:
        directory.mkdir(parents=True, exist_ok=True)
        tmp = path.with_suffix(f".{os.getpid()}.tmp")
        tmp.write_text(json.dumps({"mu2": mu2, "samples_per_joint": int(samples_per_joint)}))
        tmp.replace(path)
    except OSError:
        pass
    return mu2, "computed"
