"""*On a real plant* (wmrgen.sim._real_plants, wmrgen.paper._real_plants): the study's
rows measured from runs, and the report's statements derived from the rows."""

from __future__ import annotations

import copy

import pytest

from wmrgen.paper import _real_plants as report
from wmrgen.sim import _real_plants as real_plants
from wmrgen.sim._real_plants import compensation_gain, run_row, study_scenario


def test_a_row_measures_the_windup_of_the_paper_law_on_wheel_servos():
    row = run_row("circle_proposed", "actuated")
    assert row["status"] == "diverged" and row["divergence"]["t"] < 0.1
    scenario = study_scenario("circle_proposed", "actuated")
    assert row["compensation_gain"] == compensation_gain(scenario) == 1.3
    for alpha, gain in zip(row["alpha"], row["loop_gain"]):
        assert gain == pytest.approx(1.3 * (1 - alpha))
    first = row["first"]
    assert first["w"][0] == pytest.approx(25.8) and abs(first["w_achieved"][0]) < 0.1 * 25.8


def test_the_kinematic_plant_achieves_everything_and_bc_has_no_compensation():
    assert compensation_gain(study_scenario("circle_conventional", "kinematic")) == 0.0
    assert compensation_gain(study_scenario("circle_point", "kinematic")) == 1.0  # its own d_hat
    assert study_scenario("circle_point", "mujoco")["disturbance.model"] == "none"


def _row(law, plant, status, alpha, gain, t=None):
    return {"law": law, "plant": plant, "status": status, "scenario": "x",
            "divergence": None if t is None else {"t": t, "signal": "v", "reason": ""},
            "rms_pos_err_last10s": None if t else 0.25, "peak_v_commanded": 1.0,
            "peak_w_commanded": 1.0, "peak_v_achieved": None, "peak_w_achieved": None,
            "peak_wheel_speed": None, "peak_torque": None, "alpha": alpha, "loop_gain": gain}


STUDY = {"windup_samples": 2, "mujoco_missing": None, "rows": [
    _row("A", "kinematic", "ok", [1.0, 1.0], [0.0, 0.0]),
    _row("A", "actuated", "diverged", [0.01, 0.02], [1.29, 1.27], t=0.07),
    _row("B", "actuated", "ok", [0.0, 0.0], [0.0, 0.0])]}


def test_the_findings_follow_the_rows():
    found = report.findings(STUDY)
    assert found[0].startswith("A diverges on 1 of 1 plants: wheel servos (actuated) at 0.07 s")
    assert "loop gain C (1 - alpha) is 1.27 to 1.29 (above 1" in found[0]
    assert found[1].startswith("B does not diverge on any plant")
    calm = copy.deepcopy(STUDY)
    calm["rows"][1]["loop_gain"] = [0.5, 0.4]
    assert "above 1" not in report.findings(calm)[0]


def test_the_table_has_a_row_per_run_and_says_when_mujoco_is_missing():
    table = report.table_markdown({**STUDY, "mujoco_missing": "needs MuJoCo"})
    assert sum(line.startswith("| A |") for line in table.splitlines()) == 2
    assert "diverged at 0.07 s (v)" in table and "MuJoCo's rows are missing: needs MuJoCo" in table
    assert report.markdown(None)[2].startswith("Not computed: run `wmrgen real-plants")


def _target_study(point_rms: float, variant_status: str) -> dict:
    """The remedies on the kinematic plant and MuJoCo, with the point law's RMS and one
    variant's status as given."""
    rows = []
    for name in real_plants.REMEDIES:
        for plant in ("kinematic", "mujoco"):
            row = _row(real_plants.LAWS[name], plant, "ok", [1.0], [0.0])
            row.update(scenario=name, peak_wheel_speed=20.0,
                       rms_pos_err_last10s=point_rms if "point" in name else 0.4)
            rows.append(row)
    variants = [{"scenario": name, "variant": v, "status": "ok", "rms_pos_err_last10s": 0.1,
                 "peak_wheel_speed": 20.0} for name in real_plants.REMEDIES
                for v in real_plants.VARIANTS]
    variants[0]["status"] = variant_status
    return {"rows": rows, "variants": variants, "mujoco_missing": None, "windup_samples": 1}


def test_the_targets_are_read_from_the_rows_and_a_miss_says_no():
    met = real_plants.targets(_target_study(0.01, "ok"))
    assert met and all(t["met"] for t in met)
    missed = _target_study(0.2, "not converged")
    missed["targets"] = real_plants.targets(missed)
    table = report.targets_markdown(missed)
    assert "| point law, command shaped: status, RMS | ok, <= 0.05 m | ok, 0.2 m | **no** |" in table
    assert "stiff grippy servos (kv = 200, mu = 10): not converged" in table
    assert real_plants.targets({**missed, "mujoco_missing": "needs MuJoCo"}) == []


def test_a_variant_runs_the_remedy_on_mujoco_from_the_path():
    pytest.importorskip("mujoco")
    row = real_plants.variant_row("circle_point_shaped", "start on the path at rest")
    assert row["status"] == "ok" and row["wheel_speed_limit"] == 40.0
    assert row["peak_wheel_speed"] is not None and row["rms_pos_err_last10s"] is not None
    start = real_plants.on_the_path(study_scenario("circle_point_shaped", "mujoco"))
    # the circle of centre (15, 15), radius 2 and phase pi/2 starts at (15, 13) heading +x
    assert start.initial_pose == pytest.approx((15.0, 13.0, 0.0), abs=1e-12)


def test_the_acceleration_scan_is_a_table_row_per_limit():
    scan = [{"wheel_accel_max": a, "status": s, "rms_pos_err_last10s": r,
             "peak_wheel_speed": 20.0} for a, s, r in ((60.0, "not converged", 18.5),
                                                      (200.0, "ok", 0.418))]
    table = report.scan_markdown({"accel_scan": scan})
    assert table.splitlines()[2:] == ["| 60 | not converged | 18.5 | 20 |", "| 200 | ok | 0.418 | 20 |"]
    assert report.scan_markdown({"accel_scan": []}) == ""
