"""The generated URDF read back by an independent parser (Pinocchio's URDF reader).

50 seeded random states in the joint box; tolerance 1e-9 (absolute, m / N m). The URDF
cannot carry the reflected rotor inertia, so the comparison adds ``Jm r_red^2 qddot`` and
the viscous friction ``Fv qdot`` to Pinocchio's RNEA.
"""

import dataclasses
import xml.etree.ElementTree as ET

import numpy as np
import pytest

from cea_arm_model import forward_kinematics, friction_torque, inertia_matrix, inverse_dynamics, link_frames, load_params
from cea_arm_model.params import DEFAULT_PARAMS_PATH
from cea_arm_model.urdf import UrdfError, _rpy, main, urdf_string, velocity_limits

pin = pytest.importorskip("pinocchio")

TOL = 1e-9
LINKS = ["base_link"] + [f"link{i}" for i in range(1, 7)]


def _pin_model(params):
    model = pin.buildModelFromXML(urdf_string(params))
    model.gravity.linear = np.array(params.gravity)  # URDF has no gravity
    return model, model.createData()


def _write_edited(tmp_path, old, new):
    """A copy of the packaged parameter file with ``old`` (found once) replaced by ``new``: its path."""
    text = DEFAULT_PARAMS_PATH.read_text()
    assert text.count(old) == 1, old
    path = tmp_path / "arm.toml"
    path.write_text(text.replace(old, new))
    return path


def _edited(tmp_path, old, new):
    """``load_params`` of ``_write_edited``."""
    return load_params(_write_edited(tmp_path, old, new))


def _check_agreement(params, rng, n=50):
    model, data = _pin_model(params)
    tool = model.getFrameId("tool0")
    q = rng.uniform(params.q_min, params.q_max, size=(n, 6))
    qd = rng.normal(size=(n, 6))
    qdd = rng.normal(size=(n, 6))
    for qi, qdi, qddi in zip(q, qd, qdd):
        pin.framesForwardKinematics(model, data, qi)
        np.testing.assert_allclose(data.oMf[tool].homogeneous, forward_kinematics(params, qi), rtol=0, atol=TOL)
        frames = link_frames(params, qi)
        for i in range(1, 7):
            np.testing.assert_allclose(data.oMf[model.getFrameId(f"link{i}")].homogeneous, frames[i - 1], rtol=0, atol=TOL)
        tau = pin.rnea(model, data, qi, qdi, qddi) + params.reflected_inertia * qddi + params.viscous_friction * qdi
        ref = inverse_dynamics(params, qi, qdi, qddi) + friction_torque(params, qdi)
        np.testing.assert_allclose(tau, ref, rtol=0, atol=TOL)
        a = pin.crba(model, data, qi)
        a = np.triu(a) + np.triu(a, 1).T + np.diag(params.reflected_inertia)
        np.testing.assert_allclose(a, inertia_matrix(params, qi), rtol=0, atol=TOL)


def test_packaged_arm_agrees_with_pinocchio(params, rng):
    _check_agreement(params, rng)


@pytest.mark.parametrize(
    "old, new",
    [
        ("mass = [15.0, 10.0, 1.0, 7.0, 1.0, 0.5]", "mass = [15.0, 10.0, 1.0, 7.0, 1.0, 2.5]"),
        # body 1's centre of mass off its axis: ZZ about G_1 differs from ZZ about z_1
        ("  [0.0, 0.0, -0.25],", "  [0.05, -0.03, -0.25],"),
        ("r            = [0.5, 0.0, 0.0, 0.2, 0.0, 0.0, 0.1]", "r            = [0.6, 0.0, 0.1, 0.25, 0.05, 0.0, 0.15]"),
    ],
    ids=["heavier-link6", "body1-com-off-axis", "other-lengths"],
)
def test_changed_parameter_file_still_agrees(tmp_path, rng, params, old, new):
    changed = _edited(tmp_path, old, new)
    assert urdf_string(changed) != urdf_string(params)
    _check_agreement(changed, rng, n=20)


def test_limits_efforts_damping_equal_the_parameter_file(params):
    model, _ = _pin_model(params)
    assert [model.names[i] for i in range(1, 7)] == list(params.joint_names)
    # numbers are written exactly (shortest repr), so they read back equal
    np.testing.assert_array_equal(model.lowerPositionLimit, params.q_min)
    np.testing.assert_array_equal(model.upperPositionLimit, params.q_max)
    np.testing.assert_array_equal(model.effortLimit, params.motor_torque_max * params.gear_ratio)
    np.testing.assert_array_equal(model.damping, params.viscous_friction)
    np.testing.assert_array_equal(model.friction, np.zeros(6))
    np.testing.assert_array_equal(model.velocityLimit, params.torque_limit / params.viscous_friction)
    np.testing.assert_array_equal(velocity_limits(params), [50.0, 50.0, 50.0, 35.0, 35.0, 35.0])
    np.testing.assert_array_equal(model.armature, np.zeros(6))  # not in URDF: the tests add it


def test_frames_and_notes(params, rng):
    text = urdf_string(params)
    model, data = _pin_model(params)
    for name in ("base_link", "base", "tool0"):
        assert model.existFrame(name), name
    pin.framesForwardKinematics(model, data, rng.uniform(params.q_min, params.q_max))
    for name in ("base_link", "base"):
        np.testing.assert_allclose(data.oMf[model.getFrameId(name)].homogeneous, np.eye(4), rtol=0, atol=TOL)
    assert "reflected rotor inertia" in text and "Body 1" in text and "Velocity limits" in text
    root = ET.fromstring(text)
    inertial = root.find("link[@name='link1']/inertial/inertia")
    zz = params.inertia_com[0, 2, 2]
    assert {k: float(v) for k, v in inertial.attrib.items()} == {
        "ixx": zz, "iyy": zz, "izz": zz, "ixy": 0.0, "ixz": 0.0, "iyz": 0.0}
    for b in range(1, 6):  # bodies 2..6: the Huygens tensor about G_i, unchanged
        el = root.find(f"link[@name='link{b + 1}']/inertial/inertia").attrib
        rows = (("ixx", "ixy", "ixz"), ("ixy", "iyy", "iyz"), ("ixz", "iyz", "izz"))
        got = np.array([[el[k] for k in row] for row in rows], float)
        np.testing.assert_array_equal(got, params.inertia_com[b])


def _skeleton(params, q):
    """Expected cylinder axes in frame 0: the MDH path O_0 -> foot_1 -> O_1 -> ... -> O_E, non-zero pieces."""
    frames = np.concatenate([np.eye(4)[None], link_frames(params, q)])  # R_0, R_1..R_6, R_E
    pieces = []
    for k in range(7):
        o_prev, o = frames[k][:3, 3], frames[k + 1][:3, 3]
        foot = o_prev + params.d[k] * frames[k][:3, 0]
        pieces += [(o_prev, foot), (foot, o)]
    return [(a, b) for a, b in pieces if np.linalg.norm(b - a) > 1e-9]


def test_link_cylinders_follow_the_mdh_path(params, rng):
    """Every segment cylinder (placed by Pinocchio's link poses) is one piece of the MDH path."""
    model, data = _pin_model(params)
    root = ET.fromstring(urdf_string(params))
    q = rng.uniform(params.q_min, params.q_max)
    pin.framesForwardKinematics(model, data, q)
    found = []
    for link in LINKS:
        pose = data.oMf[model.getFrameId(link)]
        for vis in root.findall(f"link[@name='{link}']/visual"):
            if not vis.get("name").startswith("segment_"):
                continue
            origin = vis.find("origin")
            xyz = np.array(origin.get("xyz").split(), float)
            axis = pin.rpy.rpyToMatrix(np.array(origin.get("rpy").split(), float))[:, 2]
            half = float(vis.find("geometry/cylinder").get("length")) / 2.0
            found.append((pose.act(xyz - half * axis), pose.act(xyz + half * axis)))
    expected = _skeleton(params, q)
    assert len(found) == len(expected)
    for kind, tag in ((pin.GeometryType.VISUAL, "visual"), (pin.GeometryType.COLLISION, "collision")):
        assert pin.buildGeomFromUrdfString(model, urdf_string(params), kind).ngeoms == len(root.findall(f"link/{tag}"))
    for a, b in expected:
        assert any(np.allclose([a, b], f, atol=TOL) or np.allclose([b, a], f, atol=TOL) for f in found), (a, b)


def test_rpy_reads_back_through_pinocchio(rng):
    rots = [pin.rpy.rpyToMatrix(*rng.uniform(-np.pi, np.pi, 3)) for _ in range(50)]
    rots += [pin.rpy.rpyToMatrix(r, p, y) for r, p, y in ((0.3, np.pi / 2, 0.0), (-1.0, -np.pi / 2, 0.4), (0, 0, 0))]
    for rot in rots:
        np.testing.assert_allclose(pin.rpy.rpyToMatrix(*_rpy(rot)), rot, rtol=0, atol=1e-12)


# Body 3: com (0, -0.1, 0), m = 1, so Huygens removes diag(0.01, 0, 0.01) from the tensor about O_3.
BODY3 = "  [[0.05, 0.0, 0.0], [0.0, 0.01, 0.0], [0.0, 0.0, 0.05]],"
BODY4 = "  [[0.50, 0.0, 0.0], [0.0, 0.50, 0.0], [0.0, 0.0, 0.05]],"
BODY1 = "  [[0.80, 0.0, 0.05], [0.0, 0.80, 0.0], [0.05, 0.0, 0.10]],"


@pytest.mark.parametrize(
    "old, new, match",
    [
        (BODY4, "  [[0.01, 0.0, 0.0], [0.0, 0.01, 0.0], [0.0, 0.0, 0.05]],",
         r"body 4 \(link4\): inertia about G_4 breaks the triangle inequality"),
        (BODY3, "  [[0.05, 0.0, 0.0], [0.0, 0.01, 0.0], [0.0, 0.0, 0.005]],",
         r"body 3 \(link3\): inertia about G_3 is not positive definite"),
        (BODY1, "  [[0.80, 0.0, 0.05], [0.0, 0.80, 0.0], [0.05, 0.0, -0.10]],",
         r"body 1 \(link1\): inertia ZZ_1 I3 .* is not positive definite"),
    ],
    ids=["triangle", "not-positive-definite", "body1-zz"],
)
def test_non_physical_inertia_refused_naming_the_body(tmp_path, capsys, old, new, match):
    bad = _edited(tmp_path, old, new)
    with pytest.raises(UrdfError, match=match):
        urdf_string(bad)
    assert main(["--params", str(tmp_path / "arm.toml")]) == 1
    err = capsys.readouterr().err
    assert err.startswith("urdf: body ") and err.count("\n") == 1


def test_negative_mass_refused_naming_the_body(tmp_path, capsys, params):
    assert issubclass(UrdfError, ValueError)
    with pytest.raises(UrdfError, match=r"body 6 \(link6\): mass must be > 0 kg, got -0.5"):
        urdf_string(dataclasses.replace(params, mass=np.array([15.0, 10.0, 1.0, 7.0, 1.0, -0.5])))
    path = _write_edited(tmp_path, "mass = [15.0, 10.0, 1.0, 7.0, 1.0, 0.5]", "mass = [15.0, 10.0, 1.0, 7.0, 1.0, -0.5]")
    assert main(["--params", str(path)]) == 1  # the loader refuses it first, naming the body too
    err = capsys.readouterr().err
    assert "mass: every value must be > 0" in err and "(not so for bodies [6])" in err and err.count("\n") == 1


def test_joint_without_friction_has_no_velocity_limit(params):
    with pytest.raises(UrdfError, match="joint2: viscous friction is 0"):
        urdf_string(dataclasses.replace(params, viscous_friction=np.array([10.0, 0.0, 10.0, 10.0, 10.0, 10.0])))


def test_command_writes_the_generator_output(tmp_path, capsys, params):
    out = tmp_path / "arm.urdf"
    assert main(["-o", str(out)]) == 0
    assert out.read_text() == urdf_string(params)
    assert main([]) == 0
    assert capsys.readouterr().out == urdf_string(params)
