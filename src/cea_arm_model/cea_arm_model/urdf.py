"""The arm's robot description (URDF) generated from ``ArmParams``. Pure: no ROS import.

Structure (ROS-Industrial frame names): ``base_link`` (root, = MDH frame R_0) carries
``base`` (the same frame, through the fixed joint ``base_link-base``) and the chain
``link1`` .. ``link6`` (link i's frame is R_i) through the revolute joints named as in
the parameter file (``joint1`` .. ``joint6``); ``tool0`` (frame R_E, origin the tool
point O_E) hangs on ``link6`` through the fixed joint ``link6-tool0``.

* Joint i's origin is the MDH placement ``Rot_x(alpha_i) Trans_x(d_i) Rot_z(theta_offset_i)
  Trans_z(r_i)`` and its axis z: the URDF joint angle is the report's ``q`` (joint 3's
  ``+pi/2`` offset sits in the origin's yaw).
* Limits: position ``q_min``/``q_max``, effort = ``torque_limit`` (tau_max r_red);
  velocity = ``velocity_limits``: the parameter file gives no speed, so the limit is
  the friction-limited speed ``torque_limit / Fv``, the speed at which viscous
  friction alone takes the whole torque limit (an upper bound, not a rated speed).
* ``<dynamics damping>`` = viscous friction Fv; ``friction`` (Coulomb) = 0.
* Inertials: mass m_i, centre of mass G_i in R_i, tensor about G_i in R_i
  (``urdf_inertias``: Huygens from the file's tensor about O_i). Body 1's tensor about
  G_1 is not physical (packaged data, Huygens); it is replaced by ``ZZ_1 * I3``
  (``ArmParams.inertia_com_physical``): body 1 turns about z_1 only, so of its tensor
  only ZZ_1 reaches the joint-space dynamics (XX, YY and the products only load the base).
* Not in the URDF (it has no element for them): the reflected rotor inertia
  ``Jm r_red^2`` (add it to A(q)'s diagonal), and gravity (consumers take -z of the
  world; the arm's is ``params.gravity`` in R_0).
* Geometry (visual = collision): cylinders of radius ``reach / 30`` along the MDH path:
  link i draws d_(i+1) along x_i then r_(i+1) along z_(i+1) up to O_(i+1) (link 6 up to
  O_E), link 1 also the column r_1 below O_1 (its centre of mass is on it), base_link a
  disc at O_0 and d_1; every link also a short housing along its joint axis.

Regenerate the installed file with ``python -m cea_arm_model.urdf -o PATH``
(``ros2 run cea_arm_model urdf -o PATH``).
"""

from __future__ import annotations

import argparse
import math
import sys
from pathlib import Path
from xml.sax.saxutils import quoteattr

import numpy as np

from .kinematics import axis_angle_to_rotation, mdh_transform
from .params import ArmParams, load_params

BASE_LINK = "base_link"
BASE_FRAME = "base"
TOOL_FRAME = "tool0"
#: Cylinder radius of the links as a fraction of the arm's reach (sum of |d| and |r|).
RADIUS_PER_REACH = 1.0 / 30.0
#: Tolerance [kg m^2] of the positive-definiteness and triangle-inequality checks.
INERTIA_TOL = 1e-12
REGENERATE = "python3 -m cea_arm_model.urdf -o src/cea_arm_bringup/urdf/cea_arm.urdf"


class UrdfError(ValueError):
    """The parameters describe no physical robot (the body or joint is named)."""


def link_name(i: int) -> str:
    """Name of the link whose frame is R_i, i = 1..6."""
    return f"link{i}"


def velocity_limits(params: ArmParams) -> np.ndarray:
    """Joint speed limits [rad/s], (6,): ``torque_limit / viscous_friction``.

    The parameter file gives no speed. This is the speed at which viscous friction alone
    takes the whole joint torque limit: a joint cannot hold a faster steady speed on its
    own motor (gravity and coupling aside). Raises ``UrdfError`` for a joint without
    friction (no limit follows).
    """
    fv = params.viscous_friction
    bad = [params.joint_names[j] for j in np.nonzero(fv <= 0)[0]]
    if bad:
        raise UrdfError(f"{', '.join(bad)}: viscous friction is 0, no velocity limit (torque_limit / Fv) follows")
    return params.torque_limit / fv


def urdf_inertias(params: ArmParams) -> np.ndarray:
    """Tensors about G_i in R_i [kg m^2], (6, 3, 3), as the URDF carries them.

    ``ArmParams.inertia_com_physical()`` (body 1 -> ZZ_1 I3). Raises ``UrdfError`` naming
    the body when a mass is not > 0 or a tensor is not positive definite or breaks the
    triangle inequality of its principal moments.
    """
    inertia = params.inertia_com_physical()
    for b in range(params.n_joints):
        where = f"body {b + 1} ({link_name(b + 1)})"
        if not params.mass[b] > 0:
            raise UrdfError(f"{where}: mass must be > 0 kg, got {params.mass[b]}")
        about = "ZZ_1 I3 (body 1 keeps only ZZ_1)" if b == 0 else f"about G_{b + 1}"
        moments = np.linalg.eigvalsh(inertia[b])
        if moments[0] <= INERTIA_TOL:
            raise UrdfError(f"{where}: inertia {about} is not positive definite (principal moments {moments.tolist()} kg m^2)")
        if moments[0] + moments[1] < moments[2] - INERTIA_TOL:
            raise UrdfError(
                f"{where}: inertia {about} breaks the triangle inequality: principal moments "
                f"{moments.tolist()} kg m^2, the two smallest sum to less than the largest"
            )
    return inertia


def _rpy(rot: np.ndarray) -> tuple[float, float, float]:
    """URDF roll, pitch, yaw [rad] of R = Rz(yaw) Ry(pitch) Rx(roll); roll = 0 at pitch = +-pi/2."""
    cp = math.hypot(rot[0, 0], rot[1, 0])
    pitch = math.atan2(-rot[2, 0], cp)
    if cp > 1e-12:
        return math.atan2(rot[2, 1], rot[2, 2]), pitch, math.atan2(rot[1, 0], rot[0, 0])
    return math.atan2(-rot[1, 2], rot[1, 1]), pitch, 0.0


def _num(x: float) -> str:
    """A number as written in the file: exact (shortest repr that reads back the same double),
    integers without a point, trigonometric dust (|x| < 1e-15, e.g. cos(pi/2)) as 0."""
    x = float(x)
    if abs(x) < 1e-15:
        return "0"
    return str(int(x)) if x.is_integer() and abs(x) < 1e15 else repr(x)


def _vec(v) -> str:
    return " ".join(_num(x) for x in v)


def _origin(xyz, rot: np.ndarray) -> str:
    return f'<origin xyz="{_vec(xyz)}" rpy="{_vec(_rpy(rot))}"/>'


def _comment(text: str) -> str:
    """An XML comment; '--' (not allowed inside one) is split.

    The whole document must also read as one YAML plain scalar (a string): ROS 2 launch
    reads a ``<param value=...>`` as YAML, and the launch files give robot_state_publisher
    the file's text as its ``robot_description`` parameter. So no ': ' and no ' #' here
    (a YAML mapping, a YAML comment).
    """
    if ": " in text or " #" in text:
        raise ValueError(f"URDF comment {text!r}: ': ' and ' #' would not read as YAML text")
    return "<!-- " + text.replace("--", "- -") + " -->"


def _cylinder(name: str, a: np.ndarray, b: np.ndarray, radius: float, material: str) -> list[str]:
    """Visual and collision cylinder from point a to b (link frame) [m]."""
    axis = b - a
    length = float(np.linalg.norm(axis))
    u = axis / length
    turn = np.cross([0.0, 0.0, 1.0], u)
    angle = math.atan2(float(np.linalg.norm(turn)), float(u[2]))
    if np.linalg.norm(turn) > 1e-12:
        rot = axis_angle_to_rotation(turn, angle)
    else:
        rot = np.eye(3) if u[2] > 0 else np.diag([1.0, -1.0, -1.0])
    origin = _origin((a + b) / 2.0, rot)
    geometry = f'<geometry><cylinder radius="{_num(radius)}" length="{_num(length)}"/></geometry>'
    return [
        f'    <visual name="{name}">{origin}{geometry}<material name="{material}"/></visual>',
        f'    <collision name="{name}">{origin}{geometry}</collision>',
    ]


def _segments(params: ArmParams) -> list[list[tuple[np.ndarray, np.ndarray]]]:
    """MDH path pieces (a, b) [m] per link, index 0 = base_link (R_0) .. 6 = link6 (R_6)."""
    out: list[list[tuple[np.ndarray, np.ndarray]]] = [[] for _ in range(params.n_joints + 1)]
    for k in range(params.n_joints + 1):  # row k: from O_k (frame R_k, k = 0 base) to O_(k+1) / O_E
        foot = np.array([params.d[k], 0.0, 0.0])
        end = mdh_transform(params.alpha[k], params.d[k], 0.0, params.r[k])[:3, 3]
        out[k].append((np.zeros(3), foot))
        if k == 0:  # the column r_1 turns with body 1: draw it on link1, in R_1
            out[1].append((np.array([0.0, 0.0, -params.r[0]]), np.zeros(3)))
        else:
            out[k].append((foot, end))
    return [[(a, b) for a, b in segs if np.linalg.norm(b - a) > 1e-9] for segs in out]


def urdf_string(params: ArmParams) -> str:
    """The URDF document (str, UTF-8 XML) of the arm described by ``params``.

    See the module docstring for what it holds. Raises ``UrdfError`` for a body that is
    not physical (``urdf_inertias``) or a joint without friction (``velocity_limits``).
    """
    inertia = urdf_inertias(params)
    speed = velocity_limits(params)
    reach = float(np.sum(np.abs(params.d)) + np.sum(np.abs(params.r)))
    radius = RADIUS_PER_REACH * reach
    segments = _segments(params)
    n = params.n_joints
    reflected = ", ".join(_num(x) for x in params.reflected_inertia)
    lines = [
        '<?xml version="1.0"?>',
        _comment(
            f"Generated by cea_arm_model.urdf from the parameter file {Path(params.source).name or '(in memory)'}; "
            f"do not edit; regenerate with {REGENERATE}"
        ),
        _comment(
            "Not representable in URDF, the reflected rotor inertia Jm r_red^2 = "
            f"({reflected}) kg m^2 of joints 1..6, to add to the diagonal of A(q); gravity "
            f"({_vec(params.gravity)}) m/s^2 in base."
        ),
        _comment(
            "Body 1's tensor about G_1 (Huygens from the file's tensor about O_1) is not physical "
            "for the packaged data; link1 carries ZZ_1 times the identity instead (body 1 turns about "
            "z_1 only, so only ZZ_1 reaches the joint-space dynamics)."
        ),
        _comment(
            "Velocity limits. The parameter file gives none; each is torque_limit / viscous_friction, "
            "the speed at which viscous friction alone takes the whole torque limit (an upper bound)."
        ),
        f"<robot name={quoteattr(params.name)}>",
        '  <material name="cea_arm/grey"><color rgba="0.6 0.6 0.6 1"/></material>',
        '  <material name="cea_arm/orange"><color rgba="1 0.55 0.1 1"/></material>',
    ]

    def link(index: int, name: str) -> None:
        lines.append(f'  <link name="{name}">')
        if index == 0:
            lines.extend(_cylinder("base_disc", np.array([0.0, 0.0, -radius]), np.zeros(3), 2.0 * radius, "cea_arm/grey"))
        else:
            b = index - 1
            lines.append(
                f'    <inertial><origin xyz="{_vec(params.com[b])}" rpy="0 0 0"/><mass value="{_num(params.mass[b])}"/>'
                f'<inertia ixx="{_num(inertia[b, 0, 0])}" ixy="{_num(inertia[b, 0, 1])}" ixz="{_num(inertia[b, 0, 2])}" '
                f'iyy="{_num(inertia[b, 1, 1])}" iyz="{_num(inertia[b, 1, 2])}" izz="{_num(inertia[b, 2, 2])}"/></inertial>'
            )
            half = np.array([0.0, 0.0, 1.25 * radius])
            lines.extend(_cylinder("joint_housing", -half, half, 1.2 * radius, "cea_arm/grey"))
        for s, (a, e) in enumerate(segments[index]):
            lines.extend(_cylinder(f"segment_{s}", a, e, radius, "cea_arm/orange"))
        lines.append("  </link>")

    link(0, BASE_LINK)
    lines += [f'  <link name="{BASE_FRAME}"/>', f'  <joint name="{BASE_LINK}-{BASE_FRAME}" type="fixed">',
              f'    <parent link="{BASE_LINK}"/><child link="{BASE_FRAME}"/><origin xyz="0 0 0" rpy="0 0 0"/>',
              "  </joint>"]
    parent = BASE_LINK
    for i in range(n):
        child = link_name(i + 1)
        link(i + 1, child)
        g = mdh_transform(params.alpha[i], params.d[i], params.theta_offset[i], params.r[i])
        lines += [
            f"  <joint name={quoteattr(params.joint_names[i])} type=\"revolute\">",
            f'    <parent link="{parent}"/><child link="{child}"/>{_origin(g[:3, 3], g[:3, :3])}<axis xyz="0 0 1"/>',
            f'    <limit lower="{_num(params.q_min[i])}" upper="{_num(params.q_max[i])}" '
            f'effort="{_num(params.torque_limit[i])}" velocity="{_num(speed[i])}"/>',
            f'    <dynamics damping="{_num(params.viscous_friction[i])}" friction="0"/>',
            "  </joint>",
        ]
        parent = child
    g = mdh_transform(params.alpha[n], params.d[n], params.theta_offset[n], params.r[n])
    lines += [
        f'  <link name="{TOOL_FRAME}"/>',
        f'  <joint name="{parent}-{TOOL_FRAME}" type="fixed">',
        f'    <parent link="{parent}"/><child link="{TOOL_FRAME}"/>{_origin(g[:3, 3], g[:3, :3])}',
        "  </joint>",
        "</robot>",
    ]
    return "\n".join(lines) + "\n"


def main(argv=None) -> int:
    """``urdf [--params TOML] [-o PATH]``: write the URDF (to stdout without ``-o``)."""
    parser = argparse.ArgumentParser(prog="urdf", description="Write the arm's URDF generated from the parameter file.")
    parser.add_argument("--params", type=Path, default=None, help="parameter file (default: the packaged one)")
    parser.add_argument("-o", "--out", type=Path, default=None, help="output file (default: stdout)")
    args = parser.parse_args(argv)
    try:
        text = urdf_string(load_params(args.params))
    except ValueError as err:  # ParamsError, UrdfError
        print(f"urdf: {err}", file=sys.stderr)
        return 1
    except OSError as err:  # the --params file missing or unreadable
        print(f"urdf: --params {args.params}: {err.strerror or err}", file=sys.stderr)
        return 1
    if args.out is None:
        sys.stdout.write(text)
        return 0
    try:
        args.out.write_text(text, encoding="utf-8")
    except OSError as err:  # a missing folder, a folder named as the file, no permission
        problem = "no such folder" if not args.out.parent.is_dir() else err.strerror or str(err)
        where = args.out.parent if problem == "no such folder" else args.out
        print(f"urdf: cannot write -o {args.out}: {where}: {problem}", file=sys.stderr)
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
