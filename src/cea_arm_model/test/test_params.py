"""The parameter loader: a bad file raises ParamsError naming the problem; arrays are read-only."""

import copy
import dataclasses
import math
import tomllib

import numpy as np
import pytest

from cea_arm_model import READY, ArmParams, ParamsError, load_params
from cea_arm_model.params import DEFAULT_PARAMS_PATH, _angle
from cea_arm_model.payload import with_payload


def _toml_value(v):
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, str):
        return '"' + v.replace("\\", "\\\\").replace('"', '\\"') + '"'
    if isinstance(v, float):
        if math.isnan(v):
            return "nan"
        if math.isinf(v):
            return "inf" if v > 0 else "-inf"
        return repr(v)
    if isinstance(v, int):
        return str(v)
    if isinstance(v, list):
        return "[" + ", ".join(_toml_value(x) for x in v) + "]"
    raise TypeError(type(v))


def _toml_text(doc, prefix=""):
    """A minimal TOML writer for the parameter file's structure (scalars, lists, tables)."""
    lines = [f"{k} = {_toml_value(v)}" for k, v in doc.items() if not isinstance(v, dict)]
    for k, v in doc.items():
        if isinstance(v, dict):
            name = f"{prefix}{k}"
            lines += ["", f"[{name}]", _toml_text(v, name + ".")]
    return "\n".join(lines)


@pytest.fixture
def packaged():
    with open(DEFAULT_PARAMS_PATH, "rb") as fh:
        return tomllib.load(fh)


def _write(tmp_path, doc):
    path = tmp_path / "arm.toml"
    path.write_text(_toml_text(doc))
    return path


def test_writer_round_trip(tmp_path, packaged):
    """The rewritten packaged file loads to the same parameters (so the failures below are the edits')."""
    loaded = load_params(_write(tmp_path, packaged))
    ref = load_params()
    for f in dataclasses.fields(ArmParams):
        a, b = getattr(loaded, f.name), getattr(ref, f.name)
        if isinstance(a, np.ndarray):
            np.testing.assert_array_equal(a, b)


def _edit(doc, section, key, value):
    doc = copy.deepcopy(doc)
    if value is None:
        del doc[section][key]
    else:
        doc[section][key] = value
    return doc


@pytest.mark.parametrize(
    "section, key, value, match",
    [
        ("inertia", "mass", None, r"\[inertia\] mass is missing"),
        ("actuators", "gear_ratio", [100.0, 100.0, 100.0, 70.0, 70.0], r"gear_ratio: expected shape \(6,\), got \(5,\)"),
        ("inertia", "com", [[0.0, 0.0]] * 6, r"\[inertia\] com: expected shape \(6, 3\), got \(6, 2\)"),
        ("actuators", "viscous_friction", [float("nan")] + [10.0] * 5, r"viscous_friction: holds NaN"),
        ("limits", "q_max", ["-pi", "pi/2", "0", "pi/2", "pi/2", "pi/2"], r"q_min must be below q_max.*joints \[1\]"),
        ("inertia", "mass", [-15.0, 10.0, 1.0, 7.0, 1.0, 0.5], r"\[inertia\] mass: every value must be > 0"),
        ("actuators", "rotor_inertia", [-1e-5] * 6, r"rotor_inertia: values must be >= 0"),
        ("kinematics", "alpha", ["0", "pi/2", "zero", "pi/2", "-pi/2", "pi/2", "0"], r"alpha\[2\]: cannot read 'zero'"),
        ("inertia", "mass", ["a"] * 6, r"\[inertia\] mass: not numeric"),
    ],
    ids=["missing", "short", "com-shape", "nan", "limits-order", "negative-mass", "negative-rotor", "bad-angle", "text"],
)
def test_bad_value_named(tmp_path, packaged, section, key, value, match):
    with pytest.raises(ParamsError, match=match):
        load_params(_write(tmp_path, _edit(packaged, section, key, value)))


def test_missing_section_and_file(tmp_path, packaged):
    doc = copy.deepcopy(packaged)
    del doc["gravity"]
    with pytest.raises(ParamsError, match=r"section \[gravity\] is missing"):
        load_params(_write(tmp_path, doc))
    with pytest.raises(ParamsError, match="parameter file not found"):
        load_params(tmp_path / "nope.toml")
    bad = tmp_path / "bad.toml"
    bad.write_text("mass = [1, 2")
    with pytest.raises(ParamsError, match="not valid TOML"):
        load_params(bad)


def test_asymmetric_tensor_and_joint_names(tmp_path, packaged):
    doc = copy.deepcopy(packaged)
    doc["inertia"]["inertia_origin"][2][0][1] = 0.3
    with pytest.raises(ParamsError, match="must be symmetric"):
        load_params(_write(tmp_path, doc))
    doc = copy.deepcopy(packaged)
    doc["joint_names"] = ["j1", "j1", "j3", "j4", "j5", "j6"]
    with pytest.raises(ParamsError, match="names repeat"):
        load_params(_write(tmp_path, doc))


def test_params_error_is_value_error():
    assert issubclass(ParamsError, ValueError)


@pytest.mark.parametrize(
    "text, value",
    [("0", 0.0), ("pi", math.pi), ("-pi", -math.pi), ("pi/2", math.pi / 2), ("-pi/2", -math.pi / 2),
     ("2*pi/3", 2 * math.pi / 3), (" 2 pi / 3 ", 2 * math.pi / 3), ("1.5", 1.5), (0.25, 0.25), (-1, -1.0)],
)
def test_angle_strings_parse(text, value):
    assert abs(_angle(text, "x") - value) < 1e-15


@pytest.mark.parametrize("text", ["pi/0", "abc", "", "pi pi", True])
def test_angle_strings_refused(text):
    with pytest.raises(ParamsError, match="cannot read"):
        _angle(text, "x")


def test_packaged_angles_are_exact(params):
    assert params.theta_offset[2] == math.pi / 2
    assert params.q_min[4] == -math.pi / 2


def test_arrays_read_only(params):
    arrays = {f.name: getattr(params, f.name) for f in dataclasses.fields(ArmParams)}
    arrays = {k: v for k, v in arrays.items() if isinstance(v, np.ndarray)}
    assert {"q_min", "mass", "inertia_com", "torque_limit", "reflected_inertia"} <= set(arrays)
    for name, arr in arrays.items():
        assert not arr.flags.writeable, name
        with pytest.raises(ValueError, match="read-only"):
            arr[...] = 0.0
    with pytest.raises(dataclasses.FrozenInstanceError):
        params.mass = np.ones(6)


def test_derived_quantities(params):
    # doc/robot.md: joint limit = tau_max r_red, reflected inertia Jm r_red^2.
    np.testing.assert_allclose(params.torque_limit, [500, 500, 500, 350, 350, 350], rtol=1e-15)
    np.testing.assert_allclose(params.reflected_inertia, [0.1, 0.1, 0.1, 0.049, 0.049, 0.049], rtol=1e-12)
    phys = params.inertia_com_physical()
    assert np.all(np.linalg.eigvalsh(phys) > 0)  # every body physical for Pinocchio
    assert phys[0, 2, 2] == params.inertia_com[0, 2, 2]  # ZZ_1 kept
    np.testing.assert_array_equal(phys[1:], params.inertia_com[1:])


def test_named_configurations(tmp_path, packaged):
    """[configurations]: READY is the report's q_di (doc/robot.md), read-only; an unknown name,
    a configuration outside the joint limits or of the wrong length is refused naming it."""
    params = load_params()
    ready = params.configuration(READY)
    np.testing.assert_array_equal(ready, [-1.0, 0.0, -1.0, -1.0, -1.0, -1.0])
    assert np.all((params.q_min <= ready) & (ready <= params.q_max))
    with pytest.raises(ValueError):
        ready[0] = 0.0
    with pytest.raises(ParamsError, match=r"no configuration named 'home' in \[configurations\] \(it has \['ready'\]\)"):
        params.configuration("home")
    outside = _edit(packaged, "configurations", "stretched", ["0", "pi/2", "0", "0", "pi", "0"])
    with pytest.raises(ParamsError, match=r"\[configurations\] stretched: joints \[5\] are outside the joint limits"):
        load_params(_write(tmp_path, outside))
    with pytest.raises(ParamsError, match=r"\[configurations\] short: expected shape \(6,\)"):
        load_params(_write(tmp_path, _edit(packaged, "configurations", "short", [0.0] * 5)))
    # with_payload keeps them (the arm is the same arm)
    assert with_payload(params, 2.0).configuration(READY) is ready
