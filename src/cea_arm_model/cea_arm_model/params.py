"""The arm's parameters: one frozen ``ArmParams`` loaded from the packaged TOML file.

Convention notes (see doc/robot.md):

* Kinematics are Modified Denavit-Hartenberg (Khalil-Kleinfinger). ``q`` is always the
  report's joint coordinate; joint 3's ``+pi/2`` offset lives in ``theta_offset``.
* The inertia tensors in the file are expressed in R_i **about the frame origin O_i**
  (Khalil's SYMORO standard parameters, the reading that reproduces the report's
  mu2 = 10.1986). The tensor about the centre of mass G_i follows by Huygens:
  ``I_Gi = I_Oi - m_i (|c|^2 I3 - c c^T)``, c = O_i G_i.
* Under that reading body 1's XX and YY about G_1 come out negative, which is not
  physical. Body 1 only turns about z_1, so only ZZ_1 (= 0.10) reaches the
  joint-space dynamics; ``inertia_com_physical`` gives a physical tensor with the same
  ZZ for tools (Pinocchio) that insist on one.
"""

from __future__ import annotations

import math
import re
import tomllib
import types
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from .joints import N_JOINTS

DEFAULT_PARAMS_PATH = Path(__file__).with_name("data") / "cea_arm.toml"
#: The named configuration the simulator starts from by default (the report's q_di).
READY = "ready"

_ANGLE_RE = re.compile(r"^\s*(-)?\s*(\d+(?:\.\d*)?)?\s*\*?\s*(pi)?\s*(?:/\s*(\d+(?:\.\d*)?))?\s*$")


class ParamsError(ValueError):
    """The parameter file is missing a value or holds one of the wrong shape or sign."""


def _angle(value, where: str) -> float:
    """A number, or a string such as ``"pi/2"``, ``"-pi"``, ``"2*pi/3"``, ``"0"`` [rad]."""
    if isinstance(value, (int, float)) and not isinstance(value, bool):
        return float(value)
    if isinstance(value, str):
        m = _ANGLE_RE.match(value)
        if m and (m.group(2) or m.group(3)):
            sign = -1.0 if m.group(1) else 1.0
            coef = float(m.group(2)) if m.group(2) else 1.0
            base = math.pi if m.group(3) else 1.0
            div = float(m.group(4)) if m.group(4) else 1.0
            if div != 0.0:
                return sign * coef * base / div
    raise ParamsError(f"{where}: cannot read {value!r} as an angle (a number or e.g. 'pi/2')")


def _array(table: dict, key: str, shape: tuple, section: str, *, angles=False) -> np.ndarray:
    if key not in table:
        raise ParamsError(f"[{section}] {key} is missing")
    raw = table[key]
    try:
        if angles:
            if not isinstance(raw, list):
                raise ParamsError(f"[{section}] {key}: expected a list, got {type(raw).__name__}")
            arr = np.array([_angle(v, f"[{section}] {key}[{i}]") for i, v in enumerate(raw)])
        else:
            arr = np.asarray(raw, dtype=float)
    except (TypeError, ValueError) as err:
        if isinstance(err, ParamsError):
            raise
        raise ParamsError(f"[{section}] {key}: not numeric ({err})") from err
    if arr.shape != shape:
        raise ParamsError(f"[{section}] {key}: expected shape {shape}, got {arr.shape}")
    if not np.all(np.isfinite(arr)):
        raise ParamsError(f"[{section}] {key}: holds NaN or infinite values")
    arr.setflags(write=False)
    return arr


def _frozen(arr: np.ndarray) -> np.ndarray:
    arr = np.ascontiguousarray(arr, dtype=float)
    arr.setflags(write=False)
    return arr


@dataclass(frozen=True, eq=False)
class ArmParams:
    """Constant description of the arm. Arrays are read-only.

    Kinematics (rows 0..5 the joints, row 6 the tool frame E):
      alpha, d, theta_offset, r : (7,) [rad, m, rad, m]
    Joints: joint_names (6 str), q_min, q_max : (6,) [rad]
    gravity : (3,) [m/s^2] in frame 0
    Bodies: mass (6,) [kg]; com (6, 3) [m] in R_i; inertia_origin, inertia_com (6, 3, 3)
      [kg m^2] in R_i about O_i and about G_i.
    Actuators: rotor_inertia, gear_ratio, viscous_friction [N m s/rad],
      motor_torque_max [N m], torque_limit = motor_torque_max * gear_ratio [N m],
      reflected_inertia = rotor_inertia * gear_ratio^2 [kg m^2], all (6,).
    configurations: named joint configurations (6,) [rad] of ``[configurations]``, inside
      the limits (``configuration(name)``; ``READY`` is the simulator's default start).
    """

    name: str
    joint_names: tuple
    alpha: np.ndarray
    d: np.ndarray
    theta_offset: np.ndarray
    r: np.ndarray
    q_min: np.ndarray
    q_max: np.ndarray
    gravity: np.ndarray
    mass: np.ndarray
    com: np.ndarray
    inertia_origin: np.ndarray
    rotor_inertia: np.ndarray
    gear_ratio: np.ndarray
    viscous_friction: np.ndarray
    motor_torque_max: np.ndarray
    source: str = ""
    configurations: types.MappingProxyType = field(default_factory=lambda: types.MappingProxyType({}))
    inertia_com: np.ndarray = field(init=False)
    torque_limit: np.ndarray = field(init=False)
    reflected_inertia: np.ndarray = field(init=False)

    def __post_init__(self):
        c = self.com
        cc = np.einsum("bi,bj->bij", c, c)
        shift = self.mass[:, None, None] * (np.einsum("bi,bi->b", c, c)[:, None, None] * np.eye(3) - cc)
        object.__setattr__(self, "inertia_com", _frozen(self.inertia_origin - shift))
        object.__setattr__(self, "torque_limit", _frozen(self.motor_torque_max * self.gear_ratio))
        object.__setattr__(self, "reflected_inertia", _frozen(self.rotor_inertia * self.gear_ratio**2))

    @property
    def n_joints(self) -> int:
        return N_JOINTS

    @property
    def q_mid(self) -> np.ndarray:
        """Middle of each joint's range, qbar [rad], (6,)."""
        return (self.q_min + self.q_max) / 2.0

    def configuration(self, name: str) -> np.ndarray:
        """The named configuration ``name`` (6,) [rad] (read-only); ``ParamsError`` naming the
        names the file has when it has none of that name."""
        try:
            return self.configurations[name]
        except KeyError:
            raise ParamsError(f"{self.source}: no configuration named {name!r} in [configurations] "
                              f"(it has {sorted(self.configurations)})") from None

    def inertia_com_physical(self) -> np.ndarray:
        """Tensors about G_i (6, 3, 3) made physically valid where the data is not.

        Body 1 turns about z_1 only, so its XX, YY and products involving x or y never
        reach the joint-space dynamics; they are replaced by the smallest values that
        make the tensor positive definite and satisfy the triangle inequalities,
        keeping ZZ_1. Other bodies are returned unchanged.
        """
        out = np.array(self.inertia_com)
        zz = out[0, 2, 2]
        out[0] = np.diag([zz, zz, zz])
        return out


def read_toml(path: str | Path, what: str) -> dict:
    """The parsed TOML document at ``path``; ``ParamsError`` when it is missing ("``what`` not
    found: path", e.g. what = "gains file") or not valid TOML."""
    try:
        with open(path, "rb") as fh:
            return tomllib.load(fh)
    except FileNotFoundError as err:
        raise ParamsError(f"{what} not found: {path}") from err
    except tomllib.TOMLDecodeError as err:
        raise ParamsError(f"{path}: not valid TOML ({err})") from err


def read_params_file(path: str | Path | None = None) -> tuple[Path, dict]:
    """(path, parsed TOML document) of the parameter file (the packaged one when None).

    Raises ``ParamsError`` when the file is missing or not valid TOML.
    """
    path = Path(path) if path is not None else DEFAULT_PARAMS_PATH
    return path, read_toml(path, "parameter file")


def params_digest(path: str | Path | None = None) -> str:
    """SHA-256 (hex) of the parameter file's bytes (the packaged one when None): which model a
    recorded run was simulated with."""
    import hashlib

    path = Path(path) if path is not None else DEFAULT_PARAMS_PATH
    return hashlib.sha256(path.read_bytes()).hexdigest()


def load_params(path: str | Path | None = None) -> ArmParams:
    """Load and validate the parameter file (the packaged one when ``path`` is None).

    Raises ``ParamsError`` (a ``ValueError``) naming the section, key and problem.
    """
    path, doc = read_params_file(path)

    def section(name):
        if name not in doc or not isinstance(doc[name], dict):
            raise ParamsError(f"{path}: section [{name}] is missing")
        return doc[name]

    kin, lim, grav, ine, act = (section(s) for s in ("kinematics", "limits", "gravity", "inertia", "actuators"))
    names = doc.get("joint_names")
    if not (isinstance(names, list) and len(names) == N_JOINTS and all(isinstance(n, str) and n for n in names)):
        raise ParamsError(f"joint_names: expected {N_JOINTS} non-empty strings, got {names!r}")
    if len(set(names)) != N_JOINTS:
        raise ParamsError(f"joint_names: names repeat: {names!r}")

    n1 = (N_JOINTS + 1,)
    n = (N_JOINTS,)
    p = dict(
        name=str(doc.get("name", "arm")),
        joint_names=tuple(names),
        alpha=_array(kin, "alpha", n1, "kinematics", angles=True),
        d=_array(kin, "d", n1, "kinematics"),
        theta_offset=_array(kin, "theta_offset", n1, "kinematics", angles=True),
        r=_array(kin, "r", n1, "kinematics"),
        q_min=_array(lim, "q_min", n, "limits", angles=True),
        q_max=_array(lim, "q_max", n, "limits", angles=True),
        gravity=_array(grav, "g0", (3,), "gravity"),
        mass=_array(ine, "mass", n, "inertia"),
        com=_array(ine, "com", (N_JOINTS, 3), "inertia"),
        inertia_origin=_array(ine, "inertia_origin", (N_JOINTS, 3, 3), "inertia"),
        rotor_inertia=_array(act, "rotor_inertia", n, "actuators"),
        gear_ratio=_array(act, "gear_ratio", n, "actuators"),
        viscous_friction=_array(act, "viscous_friction", n, "actuators"),
        motor_torque_max=_array(act, "motor_torque_max", n, "actuators"),
    )
    bad = np.nonzero(p["q_min"] >= p["q_max"])[0]
    if bad.size:
        raise ParamsError(f"[limits] q_min must be below q_max; not so for joints {[int(j) + 1 for j in bad]}")
    for key, section_name in (("mass", "inertia"), ("gear_ratio", "actuators"), ("motor_torque_max", "actuators")):
        bad = np.nonzero(p[key] <= 0)[0]
        if bad.size:
            what = "bodies" if key == "mass" else "joints"
            raise ParamsError(f"[{section_name}] {key}: every value must be > 0, got {p[key].tolist()} "
                              f"(not so for {what} {[int(j) + 1 for j in bad]})")
    for key in ("rotor_inertia", "viscous_friction"):
        if np.any(p[key] < 0):
            raise ParamsError(f"[actuators] {key}: values must be >= 0, got {p[key].tolist()}")
    sym = p["inertia_origin"] - np.swapaxes(p["inertia_origin"], 1, 2)
    if np.any(np.abs(sym) > 1e-12):
        raise ParamsError("[inertia] inertia_origin: every tensor must be symmetric")
    return ArmParams(source=str(path), configurations=_configurations(doc, p["q_min"], p["q_max"]), **p)


def _configurations(doc: dict, q_min: np.ndarray, q_max: np.ndarray) -> types.MappingProxyType:
    """``[configurations]`` (optional): name -> read-only (6,) [rad], each inside the limits."""
    table = doc.get("configurations", {})
    if not isinstance(table, dict):
        raise ParamsError("[configurations]: expected a table of name = [6 angles]")
    out = {}
    for name in table:
        q = _array(table, name, (N_JOINTS,), "configurations", angles=True)
        outside = np.nonzero((q < q_min) | (q > q_max))[0]
        if outside.size:
            raise ParamsError(f"[configurations] {name}: joints {[int(j) + 1 for j in outside]} are outside "
                              f"the joint limits")
        out[name] = q
    return types.MappingProxyType(out)

