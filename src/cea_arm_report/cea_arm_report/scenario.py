"""The tutorial report's scenarios: the inputs of its questions Q4-Q20, read from the
``[report.*]`` tables of ``data/report.toml`` (never re-typed in code). The values are
checked as the arm's parameter file is (``cea_arm_model.params``' readers).
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from cea_arm_model.joints import N_JOINTS
from cea_arm_model.params import ParamsError, _array, read_params_file

DEFAULT_SCENARIO_PATH = Path(__file__).with_name("data") / "report.toml"


@dataclass(frozen=True, eq=False)
class ReportScenario:
    """Inputs of the report's questions. Arrays are read-only; units SI, angles [rad].

    Q4-Q7: q_i, q_f (6,), qdot (6,) [rad/s].
    Q8: ik_x_des (2, 3) [m] and ik_q0 (2, 6) for cases 1 and 2; ik_tol [m], ik_max_iter,
      ik_gradient_step.
    Q9-Q11: line_start, line_end (3,) [m] in frame 0, line_speed [m/s],
      line_sample_period [s], line_alpha_report [rad^2/s] (the report's null-space gain).
    Q14/Q16: grid_report, grid_stated: samples per joint of the bound sweeps.
    Q18-Q19: q_di, q_df (6,), t_f [s].
    Q20: kp (6,) [N m/rad], kd (6,) [N m s/rad], control_loop_period [s] (the report's).
    """

    q_i: np.ndarray
    q_f: np.ndarray
    qdot: np.ndarray
    ik_x_des: np.ndarray
    ik_q0: np.ndarray
    ik_tol: float
    ik_max_iter: int
    ik_gradient_step: float
    line_start: np.ndarray
    line_end: np.ndarray
    line_speed: float
    line_sample_period: float
    line_alpha_report: float
    grid_report: int
    grid_stated: int
    q_di: np.ndarray
    q_df: np.ndarray
    t_f: float
    kp: np.ndarray
    kd: np.ndarray
    control_loop_period: float
    source: str = ""


def _table(doc: dict, name: str, path) -> dict:
    report = doc.get("report")
    if not isinstance(report, dict) or not isinstance(report.get(name), dict):
        raise ParamsError(f"{path}: section [report.{name}] is missing")
    return report[name]


def _values(table: dict, key: str, shape: tuple, section: str, *, angles: bool = False) -> np.ndarray:
    """A validated read-only array from ``[report.<section>] key`` (the parameter loader's checks)."""
    return _array(table, key, shape, f"report.{section}", angles=angles)


def _positive(table: dict, key: str, section: str, kind=float):
    value = _values(table, key, (), section)
    if not value > 0:
        raise ParamsError(f"[report.{section}] {key}: must be > 0, got {float(value)}")
    if kind is int:
        if float(value) != int(value):
            raise ParamsError(f"[report.{section}] {key}: must be a whole number, got {float(value)}")
        return int(value)
    return float(value)


def load_report_scenario(path: str | Path | None = None) -> ReportScenario:
    """Read the ``[report.*]`` tables of a scenario file (``DEFAULT_SCENARIO_PATH`` by default).

    Raises ``ParamsError`` (a ``ValueError``) naming the table, key and problem.
    """
    path, doc = read_params_file(DEFAULT_SCENARIO_PATH if path is None else path)

    n = (N_JOINTS,)
    conf, ik, line, bounds, quin, ctrl = (
        _table(doc, s, path) for s in ("configurations", "inverse_geometry", "line", "bounds", "quintic", "control")
    )
    scenario = ReportScenario(
        q_i=_values(conf, "q_i", n, "configurations", angles=True),
        q_f=_values(conf, "q_f", n, "configurations", angles=True),
        qdot=_values(conf, "qdot", n, "configurations"),
        ik_x_des=_values(ik, "x_des", (2, 3), "inverse_geometry"),
        ik_q0=_values(ik, "q0", (2, N_JOINTS), "inverse_geometry"),
        ik_tol=_positive(ik, "tol", "inverse_geometry"),
        ik_max_iter=_positive(ik, "max_iter", "inverse_geometry", int),
        ik_gradient_step=_positive(ik, "gradient_step", "inverse_geometry"),
        line_start=_values(line, "start", (3,), "line"),
        line_end=_values(line, "end", (3,), "line"),
        line_speed=_positive(line, "speed", "line"),
        line_sample_period=_positive(line, "sample_period", "line"),
        line_alpha_report=_positive(line, "alpha_report", "line"),
        grid_report=_positive(bounds, "grid_report", "bounds", int),
        grid_stated=_positive(bounds, "grid_stated", "bounds", int),
        q_di=_values(quin, "q_di", n, "quintic"),
        q_df=_values(quin, "q_df", n, "quintic"),
        t_f=_positive(quin, "t_f", "quintic"),
        kp=_values(ctrl, "kp", n, "control"),
        kd=_values(ctrl, "kd", n, "control"),
        control_loop_period=_positive(ctrl, "loop_period", "control"),
        source=str(path),
    )
    if np.any(scenario.kp <= 0) or np.any(scenario.kd < 0):
        raise ParamsError("[report.control] kp must be > 0 and kd >= 0 on every joint")
    return scenario
