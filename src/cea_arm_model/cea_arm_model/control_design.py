"""Sampled-data joint control (PD + gravity, computed torque): gain design for a sampling
period, stability of given gains, and the laws at one state (``law_torque``).

The control law is the report's ``Gamma = Kp (q_d - q) + Kd (qdot_d - qdot) + G(q)``
(``control_law.pd_gravity_torque``), evaluated from the state at each sampling instant t_k = k T and HELD (zero-order hold)
over [t_k, t_k + T], as the simulator node applies a command stamped t_k. There is no
extra delay: the command computed from the state at t_k acts from t_k.

Gain design: with G(q) compensated, each axis j is modelled as ``J_j qddot + Fv_j qdot = u``
with J_j anywhere in [min, max] of A_jj(q) over the joint box. The plant is discretised
exactly (ZOH) for the period T; the closed loop ``x_{k+1} = (Ad - Bd [Kp Kd]) x_k`` is a
2 x 2 matrix per joint whose eigenvalues (the discrete poles) are checked over the whole
inertia range. See ``design_pd_gains`` for the criteria.

Computed torque (``control_law.computed_torque``) cancels A, C, G and friction with the
controller's model, leaving each axis ``qddot = r v`` with v = Kp e + Kd edot (plus the fed
forward qddot_d) and r the ratio of the true to the modelled inertia (1 for an exact model).
The same design applies to that axis: unit inertia, ratio range [1/(1+m), 1+m], no friction
(``design_pd_gains(..., law="computed_torque")``); Kp [1/s^2] and Kd [1/s] then act on
accelerations.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from .checks import joint_vector
from .constants import TRACKING_TOLERANCE
from .control_law import check_law, computed_torque, pd_gravity_torque
from .dynamics import coriolis_torque, gravity_torque, inertia_and_gravity, inertia_matrix
from .joints import N_JOINTS
from .params import ArmParams

# ----------------------------------------------------------------------------------------
# Discrete single-axis model


def axis_zoh(inertia, friction, period):
    """Exact ZOH discretisation of ``J qddot + Fv qdot = u`` for state (q, qdot).

    ``inertia`` J [kg m^2] and ``friction`` Fv [N m s/rad] broadcast together; returns
    ``(ad, bd)`` with ad (..., 2, 2) and bd (..., 2) such that
    x_{k+1} = ad x_k + bd u_k for u held over one period [s].
    """
    j = np.asarray(inertia, dtype=float)
    fv = np.asarray(friction, dtype=float)
    j, fv = np.broadcast_arrays(j, fv)
    t = float(period)
    a = fv / j  # [1/s]
    small = a * t < 1e-8
    a_safe = np.where(small, 1.0, a)
    phi = np.exp(-a * t)
    # (1 - e^{-aT}) / a and (T - (1 - e^{-aT}) / a) / a, with their a -> 0 limits
    g1 = np.where(small, t, -np.expm1(-a_safe * t) / a_safe)
    g2 = np.where(small, t * t / 2.0, (t - g1) / a_safe)
    ad = np.zeros(j.shape + (2, 2))
    ad[..., 0, 0] = 1.0
    ad[..., 0, 1] = g1
    ad[..., 1, 1] = phi
    bd = np.stack([g2 / j, g1 / j], axis=-1)
    return ad, bd


def closed_loop_poles(inertia, friction, kp, kd, period) -> np.ndarray:
    """Discrete closed-loop poles (..., 2) complex of one axis under sampled PD.

    u_k = -Kp q_k - Kd qdot_k (regulation error dynamics); all inputs broadcast.
    """
    ad, bd = axis_zoh(inertia, friction, period)
    kp = np.asarray(kp, dtype=float)
    kd = np.asarray(kd, dtype=float)
    m11 = ad[..., 0, 0] - bd[..., 0] * kp
    m12 = ad[..., 0, 1] - bd[..., 0] * kd
    m21 = -bd[..., 1] * kp
    m22 = ad[..., 1, 1] - bd[..., 1] * kd
    half_trace = (m11 + m22) / 2.0
    det = m11 * m22 - m12 * m21
    root = np.sqrt(half_trace**2 - det + 0j)
    return np.stack([half_trace + root, half_trace - root], axis=-1)


def equivalent_s_poles(z, period) -> np.ndarray:
    """Continuous equivalents s = ln(z) / T [1/s] of discrete poles z (principal branch)."""
    z = np.asarray(z, dtype=complex)
    with np.errstate(divide="ignore"):
        return np.log(np.where(z == 0, 1e-300, z)) / float(period)


def damping_ratio(z) -> np.ndarray:
    """Damping ratio -Re(s)/|s| of the continuous equivalent s = ln(z)/T of each pole z.

    Independent of T: zeta = -ln|z| / sqrt(ln|z|^2 + arg(z)^2); 1 for 0 < z < 1, and
    negative outside the unit circle.
    """
    z = np.asarray(z, dtype=complex)
    with np.errstate(divide="ignore", invalid="ignore"):
        log_r = np.log(np.maximum(np.abs(z), 1e-300))
        return -log_r / np.maximum(np.hypot(log_r, np.angle(z)), 1e-300)


# ----------------------------------------------------------------------------------------
# Inertia range of each axis


def axis_inertia_range(params: ArmParams, *, samples_per_joint: int = 5) -> tuple[np.ndarray, np.ndarray]:
    """Min and max of each diagonal entry A_jj(q) [kg m^2] over a grid of the joint box.

    ``samples_per_joint`` evenly spaced values per joint including the limits (5 gives
    3125 configurations). Returns (j_min (6,), j_max (6,)). A_jj only depends on the joints
    after j, so the limits are part of the grid where the extremes of the revolute terms
    lie; the design widens this range by a margin anyway.
    """
    if int(samples_per_joint) < 2:
        raise ValueError(f"samples_per_joint: need at least 2, got {samples_per_joint!r}")
    axes = [np.linspace(lo, hi, int(samples_per_joint)) for lo, hi in zip(params.q_min, params.q_max)]
    grid = np.stack(np.meshgrid(*axes, indexing="ij"), axis=-1).reshape(-1, N_JOINTS)
    diag = np.diagonal(inertia_matrix(params, grid), axis1=1, axis2=2)
    return diag.min(axis=0), diag.max(axis=0)


def _checked_range(params, inertia_range, samples_per_joint):
    if inertia_range is None:
        return axis_inertia_range(params, samples_per_joint=samples_per_joint)
    arr = np.asarray(inertia_range, dtype=float)
    if arr.shape != (2, N_JOINTS):
        raise ValueError(f"inertia_range: expected shape (2, {N_JOINTS}) (min row, max row), got {arr.shape}")
    if not np.all(np.isfinite(arr)) or np.any(arr[0] <= 0) or np.any(arr[1] < arr[0]):
        raise ValueError("inertia_range: need finite 0 < min <= max on every joint")
    return arr[0].copy(), arr[1].copy()


def check_period(period) -> float:
    try:
        t = float(period)
    except (TypeError, ValueError) as err:
        raise ValueError(f"period: expected a number of seconds, got {period!r}") from err
    if not (np.isfinite(t) and t > 0):
        raise ValueError(f"period: must be a positive finite time [s], got {period!r}")
    return t


def gain_vector(value, name: str, *, positive: bool) -> np.ndarray:
    arr = joint_vector(value, name)
    if positive and np.any(arr <= 0):
        raise ValueError(f"{name}: every gain must be > 0, got {arr.tolist()}")
    if np.any(arr < 0):
        raise ValueError(f"{name}: gains must be >= 0, got {arr.tolist()}")
    return arr


# ----------------------------------------------------------------------------------------
# Stability of given gains


@dataclass(frozen=True, eq=False)
class StabilityReport:
    """Discrete closed-loop poles of each axis over its inertia range, for gains at a period.

    inertia (6, M) [kg m^2]: the inertias checked (log-spaced over [min, max]);
    spectral_radius (6, M): max |z| of the two poles at each inertia;
    worst_radius (6,), worst_inertia (6,): the maximum over the range and where it is;
    stable (6,) bool: worst_radius < 1.
    """

    kp: np.ndarray
    kd: np.ndarray
    period: float
    inertia: np.ndarray
    spectral_radius: np.ndarray
    worst_radius: np.ndarray = field(init=False)
    worst_inertia: np.ndarray = field(init=False)
    stable: np.ndarray = field(init=False)

    def __post_init__(self):
        idx = np.argmax(self.spectral_radius, axis=1)
        rows = np.arange(self.spectral_radius.shape[0])
        object.__setattr__(self, "worst_radius", self.spectral_radius[rows, idx])
        object.__setattr__(self, "worst_inertia", self.inertia[rows, idx])
        object.__setattr__(self, "stable", self.worst_radius < 1.0)

    @property
    def all_stable(self) -> bool:
        return bool(np.all(self.stable))

    def unstable_inertia(self) -> list:
        """Per joint, the (min, max) inertia [kg m^2] checked where the loop is unstable, or None."""
        out = []
        for j in range(self.inertia.shape[0]):
            bad = self.spectral_radius[j] >= 1.0
            out.append((float(self.inertia[j][bad].min()), float(self.inertia[j][bad].max())) if bad.any() else None)
        return out

    def describe(self) -> str:
        lines = [f"sampled PD at T = {self.period * 1e3:g} ms (torque held): discrete spectral radius per joint",
                 "joint  Kp [N m/rad]  Kd [N m s/rad]  inertia range [kg m^2]  worst radius (at inertia)  verdict"]
        for j in range(self.inertia.shape[0]):
            verdict = "stable" if self.stable[j] else "UNSTABLE"
            bad = self.unstable_inertia()[j]
            if bad is not None:
                verdict += f" for A_jj in [{bad[0]:.4g}, {bad[1]:.4g}]"
            lines.append(
                f"{j + 1:>5}  {self.kp[j]:>12.5g}  {self.kd[j]:>14.5g}  [{self.inertia[j, 0]:.4g}, {self.inertia[j, -1]:.4g}]"
                f"{'':>6}{self.worst_radius[j]:>8.4f} ({self.worst_inertia[j]:.4g})        {verdict}"
            )
        return "\n".join(lines)


def stability_report(
    params: ArmParams,
    kp,
    kd,
    period: float,
    *,
    inertia_range=None,
    samples_per_joint: int = 5,
    n_inertia: int = 101,
) -> StabilityReport:
    """Per-joint discrete spectral radius of sampled PD with gains ``kp``, ``kd`` (6,).

    ``inertia_range`` (2, 6) [kg m^2] (min row, max row); by default the range of A_jj
    over a ``samples_per_joint`` grid of the joint box (``axis_inertia_range``).
    """
    t = check_period(period)
    kp = gain_vector(kp, "kp", positive=True)
    kd = gain_vector(kd, "kd", positive=False)
    j_min, j_max = _checked_range(params, inertia_range, samples_per_joint)
    return _stability(params.viscous_friction, kp, kd, t, j_min, j_max, n_inertia)


def _stability(friction, kp, kd, t, j_min, j_max, n_inertia: int = 101) -> StabilityReport:
    """StabilityReport of the axes ``J qddot + friction qdot = u`` for J over [j_min, j_max] (6,)."""
    inertia = np.geomspace(j_min, j_max, int(n_inertia), axis=1)  # (6, M)
    z = closed_loop_poles(inertia, np.asarray(friction, dtype=float)[:, None], kp[:, None], kd[:, None], t)
    radius = np.abs(z).max(axis=-1)
    return StabilityReport(kp=kp, kd=kd, period=t, inertia=inertia, spectral_radius=radius)


# ----------------------------------------------------------------------------------------
# Gain design


@dataclass(frozen=True, eq=False)
class PDGains:
    """Sampled PD gains designed for ``period`` and the design data behind them.

    kp (6,) [N m/rad], kd (6,) [N m s/rad]; inertia_min, inertia_max (6,) [kg m^2]: the
    axis inertia range designed for (A_jj's range over the joint box widened by
    inertia_margin); the criteria zeta_min, gain_margin, bandwidth [rad/s],
    saturation_error [rad] and the resulting kp_cap (6,) (see design_pd_gains);
    worst_radius (6,): max discrete spectral radius over the range; min_damping (6,):
    smallest equivalent damping ratio there; max_frequency (6,) [rad/s]: largest |s| of
    the poles' continuous equivalents; stability: the full StabilityReport.
    """

    kp: np.ndarray
    kd: np.ndarray
    period: float
    inertia_min: np.ndarray
    inertia_max: np.ndarray
    zeta_min: float
    gain_margin: float
    bandwidth: float
    saturation_error: float
    inertia_margin: float
    kp_cap: np.ndarray
    worst_radius: np.ndarray
    min_damping: np.ndarray
    max_frequency: np.ndarray
    stability: StabilityReport
    law: str = "pd_gravity"

    def describe(self) -> str:
        if self.law == "computed_torque":
            return self._describe_computed_torque()
        head = (
            f"PD gains designed for T = {self.period * 1e3:g} ms, torque held (ZOH). For every axis inertia in\n"
            f"  [min/(1+m), max*(1+m)] of A_jj over the joint box (m = {self.inertia_margin:g}): discrete poles with"
            f" damping >= {self.zeta_min:g},\n  stable with both gains x {self.gain_margin:g}; Kp maximised up to"
            f" min(J_lo w^2, tau_max / {self.saturation_error:g} rad), w = {self.bandwidth:.4g} rad/s;"
            " Kd minimises the worst spectral radius.\n"
            "joint  Kp [N m/rad]  Kd [N m s/rad]  inertia [kg m^2]     Kp cap   radius  damping"
        )
        rows = [
            f"{j + 1:>5}  {self.kp[j]:>12.5g}  {self.kd[j]:>14.5g}  [{self.inertia_min[j]:.4g}, {self.inertia_max[j]:.4g}]"
            f"  {self.kp_cap[j]:>9.5g}  {self.worst_radius[j]:>7.4f}  {self.min_damping[j]:>7.3f}"
            for j in range(N_JOINTS)
        ]
        return "\n".join([head, *rows])

    def _describe_computed_torque(self) -> str:
        head = (
            f"Computed-torque gains designed for T = {self.period * 1e3:g} ms, torque held (ZOH). With A, C, G and"
            " friction fed\n  forward by the model, each axis is qddot = r v, r = true / modelled inertia; for every r"
            f" in [1/(1+m), 1+m]\n  (m = {self.inertia_margin:g}): discrete poles with damping >= {self.zeta_min:g},"
            f" stable with both gains x {self.gain_margin:g}; Kp maximised up to\n  min(r_lo w^2,"
            f" tau_max / (A_jj,max (1+m) {self.saturation_error:g} rad)), w = {self.bandwidth:.4g} rad/s;"
            " Kd minimises the worst spectral radius.\n"
            "joint  Kp [1/s^2]    Kd [1/s]        ratio r              Kp cap   radius  damping"
        )
        rows = [
            f"{j + 1:>5}  {self.kp[j]:>10.5g}  {self.kd[j]:>10.5g}  [{self.inertia_min[j]:.4g}, {self.inertia_max[j]:.4g}]"
            f"  {self.kp_cap[j]:>9.5g}  {self.worst_radius[j]:>7.4f}  {self.min_damping[j]:>7.3f}"
            for j in range(N_JOINTS)
        ]
        return "\n".join([head, *rows])


def _axis_feasible(inertia, friction, kp, kd, period, zeta_min, gain_margin):
    """Mask over broadcast (kp, kd) candidates meeting the criteria at every inertia (M,),
    and the worst spectral radius of each candidate."""
    z = closed_loop_poles(inertia, friction, kp[..., None], kd[..., None], period)  # (..., M, 2)
    radius = np.abs(z)
    ok = (radius < 1.0) & (damping_ratio(z) >= zeta_min)
    z_margin = closed_loop_poles(inertia, friction, gain_margin * kp[..., None], gain_margin * kd[..., None], period)
    ok &= np.abs(z_margin) < 1.0
    return ok.all(axis=(-1, -2)), radius.max(axis=(-1, -2))


def _design_axis(j_lo, j_hi, friction, period, zeta_min, gain_margin, kp_cap, n_inertia=25):
    """Largest Kp <= kp_cap meeting the criteria over [j_lo, j_hi], and with it the Kd
    giving the smallest worst-case spectral radius."""
    inertia = np.geomspace(j_lo, j_hi, n_inertia)
    kd_lo, kd_hi = 1e-4 * j_lo / period, 4.0 * j_hi / period  # Kd T / J spans (1e-4, 4)
    kds = np.geomspace(kd_lo, kd_hi, 160)
    kp_lo, kp_hi = kp_cap * 1e-5, kp_cap
    kp_best = None
    for _ in range(5):  # successive zooms of a log grid in Kp
        kps = np.geomspace(kp_lo, kp_hi, 40)
        ok, _ = _axis_feasible(inertia, friction, kps[:, None], kds[None, :], period, zeta_min, gain_margin)
        rows = np.nonzero(ok.any(axis=1))[0]
        if rows.size == 0:
            break
        i = int(rows.max())
        kp_best = kps[i]
        if i == kps.size - 1:
            break
        kp_lo, kp_hi = kps[i], kps[i + 1]
    if kp_best is None:
        raise ValueError(
            f"no PD gains meet damping >= {zeta_min} and gain margin {gain_margin} for axis inertia in"
            f" [{j_lo:.4g}, {j_hi:.4g}] kg m^2 at T = {period} s"
        )
    ok, radius = _axis_feasible(inertia, friction, np.array([kp_best]), kds, period, zeta_min, gain_margin)
    k = int(np.argmin(np.where(ok, radius, np.inf)))
    lo, hi = kds[max(k - 1, 0)], kds[min(k + 1, kds.size - 1)]
    fine = np.geomspace(lo, hi, 200)
    ok, radius = _axis_feasible(inertia, friction, np.array([kp_best]), fine, period, zeta_min, gain_margin)
    if ok.any():
        return kp_best, float(fine[int(np.argmin(np.where(ok, radius, np.inf)))])
    return kp_best, float(kds[k])


def design_pd_gains(
    params: ArmParams,
    period: float,
    *,
    zeta_min: float = 0.6,
    gain_margin: float = 2.0,
    bandwidth_ratio: float = 0.3,
    saturation_error: float = TRACKING_TOLERANCE,
    inertia_margin: float = 0.2,
    inertia_range=None,
    samples_per_joint: int = 5,
    law: str = "pd_gravity",
) -> PDGains:
    """Sampled PD gains for ``period`` T [s] with the torque held between samples.

    Per joint j, for every axis inertia J in [J_min/(1+m), J_max*(1+m)] (m =
    ``inertia_margin``; J_min, J_max the range of A_jj(q) over the joint box, or
    ``inertia_range`` (2, 6)), the exact ZOH closed loop of ``J qddot + Fv qdot = u``
    under ``u = -Kp q - Kd qdot`` must have both discrete poles inside the unit circle
    with equivalent damping ratio >= ``zeta_min``, and stay stable with both gains
    multiplied by ``gain_margin`` (room for the coupling and model error a per-axis model
    ignores). Kp is the largest such value (stiffness maximised) up to a cap,
    ``min(J_lo (bandwidth_ratio / T)^2, torque_limit / saturation_error)``: the natural
    frequency sqrt(Kp / J) stays below bandwidth_ratio / T (0.3 / T: the sampling
    angular frequency over 21), and an error of ``saturation_error`` [rad] alone does not
    saturate the drive. With that Kp, Kd minimises the worst spectral radius over the
    range. Raises ValueError if no gains meet the criteria.

    ``law="computed_torque"``: the gains of ``control_law.computed_torque`` (Kp [1/s^2],
    Kd [1/s]), by the same criteria on the axis the model's feedforward leaves, ``r qddot =
    u`` with no friction and r in [1/(1+m), 1+m] (the inertia error the margin stands for);
    the cap is ``min(r_lo (bandwidth_ratio / T)^2, torque_limit / (A_max saturation_error))``
    with A_max the largest A_jj(q) of the widened range (the feedback torque on joint j is
    about A_jj Kp e). ``inertia_min``, ``inertia_max`` then hold the ratio range.
    """
    check_law(law)
    t = check_period(period)
    for name, value, lo in (("zeta_min", zeta_min, 0.0), ("gain_margin", gain_margin, 1.0),
                            ("bandwidth_ratio", bandwidth_ratio, 0.0), ("saturation_error", saturation_error, 0.0),
                            ("inertia_margin", inertia_margin, 0.0)):
        if not (isinstance(value, (int, float)) and np.isfinite(value) and value >= lo):
            raise ValueError(f"{name}: must be a finite number >= {lo}, got {value!r}")
    if not zeta_min < 1.0:
        raise ValueError(f"zeta_min: must be below 1, got {zeta_min!r}")
    if not 0 < bandwidth_ratio < np.pi:
        raise ValueError(f"bandwidth_ratio: must be in (0, pi), got {bandwidth_ratio!r}")
    if not saturation_error > 0:
        raise ValueError(f"saturation_error: must be > 0 rad, got {saturation_error!r}")
    j_min, j_max = _checked_range(params, inertia_range, samples_per_joint)
    lo = j_min / (1.0 + inertia_margin)
    hi = j_max * (1.0 + inertia_margin)
    w_max = bandwidth_ratio / t
    if law == "computed_torque":
        # The axis the feedforward leaves: unit inertia up to the ratio r, friction cancelled.
        torque_cap = params.torque_limit / (hi * saturation_error)
        lo = np.full(N_JOINTS, 1.0 / (1.0 + inertia_margin))
        hi = np.full(N_JOINTS, 1.0 + inertia_margin)
        friction = np.zeros(N_JOINTS)
    else:
        torque_cap = params.torque_limit / saturation_error
        friction = np.array(params.viscous_friction)
    kp_cap = np.minimum(lo * w_max**2, torque_cap)
    kp = np.empty(N_JOINTS)
    kd = np.empty(N_JOINTS)
    for j in range(N_JOINTS):
        kp[j], kd[j] = _design_axis(lo[j], hi[j], friction[j], t, zeta_min, gain_margin, kp_cap[j])

    stab = _stability(friction, kp, kd, t, lo, hi)
    z = closed_loop_poles(stab.inertia, friction[:, None], kp[:, None], kd[:, None], t)
    s = equivalent_s_poles(z, t)
    return PDGains(
        kp=kp, kd=kd, period=t, inertia_min=lo, inertia_max=hi, zeta_min=float(zeta_min),
        gain_margin=float(gain_margin), bandwidth=float(w_max), saturation_error=float(saturation_error),
        inertia_margin=float(inertia_margin), kp_cap=kp_cap, worst_radius=stab.worst_radius,
        min_damping=damping_ratio(z).min(axis=(1, 2)), max_frequency=np.abs(s).max(axis=(1, 2)), stability=stab,
        law=law,
    )


# ----------------------------------------------------------------------------------------
# The laws at one state


def law_torque(params: ArmParams, law: str, q, qdot, q_des, qdot_des, qddot_des, kp, kd, torque_limit):
    """(torque, saturated) of control law ``law`` (see ``control_law.LAWS``) at one state (6,),
    with the controller's model ``params`` for G(q) (and A, C, friction for computed torque);
    the reference laws of ``control_law``."""
    if law == "computed_torque":
        inertia, gravity = inertia_and_gravity(params, q)
        bias = coriolis_torque(params, q, qdot) + gravity + params.viscous_friction * qdot
        return computed_torque(q, qdot, q_des, qdot_des, qddot_des, inertia, bias, kp, kd, torque_limit)
    return pd_gravity_torque(q, qdot, q_des, qdot_des, gravity_torque(params, q), kp, kd, torque_limit)
