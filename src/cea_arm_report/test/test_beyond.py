"""The ``beyond`` sweep: the report's scenario with a payload the controller does not know.

Its numbers are checked by identities (payload 0 is the nominal closed-loop run; the hold's
rest is a rest of the closed loop) and the command's files and refusals.
"""

import functools
import json

import numpy as np
import pytest

from cea_arm_model import CONTROL_PERIOD, quintic
from cea_arm_model.payload import with_payload
from cea_arm_report.beyond import (
    designed_gains,
    format_table,
    hold_equilibrium,
    main,
    scenario_run,
    sweep,
)
from cea_arm_report.tracking import simulate_tracking


@pytest.fixture(scope="module")
def rows(params):
    return sweep(params, payloads=(0.0, 2.0))


@pytest.mark.parametrize("law", ["pd_gravity", "computed_torque"])
def test_payload_zero_is_the_nominal_closed_loop_run(params, scenario, rows, law):
    kp, kd = designed_gains(params, law)
    ref = functools.partial(quintic, scenario.q_di, scenario.q_df, scenario.t_f)
    nominal = simulate_tracking(params, ref, kp, kd, t_final=scenario.t_f, t_end=scenario.t_f + 0.5,
                                control_period=CONTROL_PERIOD, physics_step=1e-4, law=law, hard_stops=True)
    row = next(r for r in rows if r.law == law and r.payload_mass == 0.0)
    np.testing.assert_array_equal(row.max_error, nominal.max_abs_error)
    np.testing.assert_array_equal(row.peak_torque, nominal.peak_torque)
    np.testing.assert_array_equal(row.sag, np.zeros(6))


@pytest.mark.parametrize("law", ["pd_gravity", "computed_torque"])
def test_the_hold_rest_is_a_rest_of_the_closed_loop(params, scenario, law):
    """Started at hold_equilibrium with the payload, holding q_di, the simulated arm stays put."""
    kp, kd = designed_gains(params, law)
    plant = with_payload(params, 3.0, [0.0, 0.0, 0.05])
    q_rest = hold_equilibrium(params, plant, law, kp, kd, scenario.q_di)
    assert np.abs(q_rest - scenario.q_di).max() > 1e-4  # the payload makes it sag

    def hold(t):
        t = np.atleast_1d(t)
        z = np.zeros((t.size, 6))
        return np.broadcast_to(scenario.q_di, (t.size, 6)), z, z

    run = simulate_tracking(params, hold, kp, kd, t_final=0.2, control_period=CONTROL_PERIOD, q0=q_rest,
                            law=law, plant=plant)
    assert np.abs(run.q - q_rest).max() < 1e-9
    assert np.abs(run.qdot).max() < 1e-8


def test_the_payload_makes_both_laws_worse_and_computed_torque_is_better(rows):
    """Qualitative, from the model: more payload, larger errors; computed torque under PD + G."""
    by = {(r.law, r.payload_mass): r for r in rows}
    for law in ("pd_gravity", "computed_torque"):
        assert by[(law, 2.0)].max_error.max() > by[(law, 0.0)].max_error.max()
        assert np.abs(by[(law, 2.0)].sag).max() > 0
    for mass in (0.0, 2.0):
        assert by[("computed_torque", mass)].max_error.max() < by[("pd_gravity", mass)].max_error.max()


def test_scenario_run_starts_at_the_hold_rest(params, scenario):
    kp, kd = designed_gains(params, "pd_gravity")
    plant = with_payload(params, 2.0)
    run = scenario_run(params, "pd_gravity", 2.0, gains=(kp, kd), settle=0.05)
    np.testing.assert_allclose(run.q[0], hold_equilibrium(params, plant, "pd_gravity", kp, kd, scenario.q_di))
    assert run.t[-1] == pytest.approx(scenario.t_f + 0.05)


def test_table_lists_every_row(params, rows):
    text = format_table(rows, params, [0.0, 0.0, 0.0])
    for law in ("pd_gravity", "computed_torque"):
        assert f"law {law}" in text
    lines = [ln for ln in text.splitlines() if ln.strip().startswith(("0 |", "2 |"))]
    assert len(lines) == 4 and len({len(ln) for ln in lines}) == 1  # aligned


def test_command_writes_table_numbers_and_plot(tmp_path, capsys):
    out = tmp_path / "sweep"
    assert main(["--payloads", "0", "1", "--out", str(out)]) == 0
    data = json.loads((out / "beyond.json").read_text())
    assert [(r["law"], r["payload_mass"]) for r in data["rows"]] == [
        ("pd_gravity", 0.0), ("pd_gravity", 1.0), ("computed_torque", 0.0), ("computed_torque", 1.0)]
    assert (out / "beyond.png").stat().st_size > 10_000
    assert (out / "beyond.txt").read_text() in capsys.readouterr().out


def test_command_refuses_a_negative_payload_and_an_unwritable_folder(tmp_path, capsys):
    with pytest.raises(SystemExit) as exc:
        main(["--payloads", "-1", "--out", str(tmp_path)])
    assert exc.value.code == 2
    assert "payload mass: must be a finite mass >= 0 kg, got -1.0" in capsys.readouterr().err
    blocker = tmp_path / "file"
    blocker.write_text("")
    assert main(["--payloads", "0", "--out", str(blocker / "sub")]) == 1
    assert "cannot write to --out" in capsys.readouterr().err
