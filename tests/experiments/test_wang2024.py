"""Wang et al. (2024) reproduction: the experiment definitions and a quick run of each."""

from __future__ import annotations

import json
import math

import matplotlib
import numpy as np
import pytest

from modelfree.controllers.attitude import (
    HelicopterExpertPID,
    HelicopterMFAC,
    motor_voltages,
)
from modelfree.experiments import ExperimentResult, load, wang2024, write_results

from ._paper_text import WANG_2024, number, table

matplotlib.use("Agg")

PARAMS = wang2024.PARAMS
TABLE2_KEYS = {
    "elevation_overshoot_pct",
    "elevation_settling_s",
    "travel_overshoot_pct",
    "travel_settling_s",
}
TABLE3_KEYS = {"elevation_rmse", "travel_rmse", "pitch_rmse"}


@pytest.fixture(scope="module")
def quick() -> tuple[ExperimentResult, list[str]]:
    labels: list[str] = []
    return wang2024.run(quick=True, progress=labels.append), labels


def test_registered_under_its_paper_key() -> None:
    assert load("wang2024") is wang2024


def test_table1_values_are_the_papers() -> None:
    assert wang2024.TABLE1 == {
        "alpha1": 1.0,
        "sigma1": 1.0,
        "eta1": 1.5,
        "mu1": 1.0,
        "alpha2": 1.0,
        "sigma2": 0.6,
        "eta2": 1.0,
        "mu2": 2.0,
        "K_elevation": 1.0,
        "K_travel": 1.5,
        "K_pitch": 2.0,
        "delta": 0.0005,
    }


def test_the_mfac_is_built_with_table1() -> None:
    mfac = wang2024.build("MFAC", PARAMS)
    elevation, travel_pitch = mfac._elevation, mfac._travel_pitch
    cfdl = elevation.controller.controller.params
    assert (cfdl.lam, cfdl.rho, cfdl.eta, cfdl.mu, cfdl.eps) == (1.0, 1.0, 1.5, 1.0, 0.0005)
    mimo = travel_pitch.controller.controller.params
    assert (mimo.n_outputs, mimo.n_inputs) == (2, 1)
    assert (mimo.lam, mimo.rho, mimo.eta, mimo.mu, mimo.eps) == (1.0, 0.6, 1.0, 2.0, 0.0005)
    assert elevation.controller.params.K == 1.0
    assert travel_pitch.controller.params.K == (1.5, 2.0)


def test_ppd_initial_values_are_the_one_step_sensitivities() -> None:
    s = wang2024.mfac_settings(PARAMS)
    dt = wang2024.SCENARIO["dt_s"]
    b = PARAMS.Kf * PARAMS.La / PARAMS.Je
    c = PARAMS.Kf * PARAMS.Lh / PARAMS.Jp
    assert s.phi1 == pytest.approx(b * 1.0 * (s.Ka + s.Kpa * dt))
    assert s.phi3 == pytest.approx(c * 2.0 * (s.Kc + s.Kpc * dt))
    assert s.phi2 < 0.0 < s.phi1
    assert wang2024.mfac_settings(PARAMS, phi1=0.5).phi1 == 0.5


def test_paper_values_are_the_papers_tables() -> None:
    """PAPER against Tables 2 and 3 as printed in the paper's text (rows in its order)."""
    schemes = ("ExpertPID", "LQR+PID", "MFAC")
    table2_rows = (
        "elevation_overshoot_pct",
        "elevation_settling_s",
        "travel_overshoot_pct",
        "travel_settling_s",
    )
    table3_rows = ("elevation_rmse", "travel_rmse", "pitch_rmse")
    for key, caption, fields in (
        ("table2", "Table 2 Overshoot and settling time", table2_rows),
        ("table3", "Table 3 The RMSE of three schemes", table3_rows),
    ):
        rows = table(WANG_2024, caption)
        assert len(rows) == len(fields)
        printed = {
            scheme: {field: number(row[1 + i]) for field, row in zip(fields, rows, strict=True)}
            for i, scheme in enumerate(schemes)
        }
        assert wang2024.PAPER[key] == printed


def test_lqr_baseline_has_the_gains_of_eq30() -> None:
    gains = wang2024.build("LQR+PID", PARAMS).K
    np.testing.assert_allclose(gains, wang2024.EQ30_GAINS, rtol=wang2024.EQ30_TOLERANCE)


def test_eq30_is_the_papers_matrix_rearranged() -> None:
    # Eq. (30) as printed: rows K_{1,1..4}, K_{2,1..4}, K_{1,5..8}, K_{2,5..8}.
    printed = [
        [37.6, 13.2, -11.5, 20.9],
        [37.6, -13.2, 11.5, 20.9],
        [4.7, -16.1, 10.0, -1.0],
        [-4.7, 16.1, 10.0, 1.0],
    ]
    front, back = wang2024.EQ30_GAINS
    assert list(front) == printed[0] + printed[2]
    assert list(back) == printed[1] + printed[3]


def test_scenario_is_a_step_from_hover() -> None:
    r = wang2024.reference(0.2, 0.5)
    np.testing.assert_allclose(
        r(np.array([0.0, 0.999, 1.0, 5.0])), [[0, 0], [0, 0], [0.2, 0.5], [0.2, 0.5]]
    )
    assert wang2024.SCENARIO["settling_band"] == 0.05
    assert wang2024.SCENARIO["dt_s"] == 0.002


@pytest.mark.parametrize("name", wang2024.CONTROLLERS)
def test_every_controller_holds_hover(name: str) -> None:
    controller = wang2024.build(name, PARAMS)
    u = controller.step(np.zeros(6), [0.0, 0.0])
    np.testing.assert_allclose(u, [PARAMS.Vop, PARAMS.Vop], atol=1e-12)


def test_motor_voltages_split_collective_and_differential() -> None:
    vf, vb = motor_voltages(15.0, 1.0)
    assert (vf + vb, vf - vb) == (15.0, 1.0)


def test_travel_error_tilts_pitch_the_right_way() -> None:
    # Positive travel needs negative pitch (eq. (5b)), i.e. V2 = Vf - Vb < 0 at first.
    expert = HelicopterExpertPID(wang2024.EXPERT_GAINS, PARAMS.Vop, 0.002)
    vf, vb = expert.step(np.zeros(6), [0.0, 0.5])
    assert vf < vb
    mfac = HelicopterMFAC(wang2024.mfac_settings(PARAMS), PARAMS.Vop, 0.002)
    vf, vb = mfac.step(np.zeros(6), [0.0, 0.5])
    assert vf < vb


def test_linear_analysis_explains_the_ablations() -> None:
    ours = wang2024.mfac_settings(PARAMS)
    no_id = wang2024.mfac_settings(PARAMS, Ka=0.0, Kpa=1.0, phi1=ours.phi1)
    assert wang2024.elevation_poles(ours, PARAMS).real.max() < 0.0
    assert wang2024.elevation_poles(no_id, PARAMS).real.max() > 0.0
    assert wang2024.travel_pitch_poles(ours, PARAMS).real.max() > 0.0
    tuned = wang2024.mfac_settings(PARAMS, **wang2024.TUNED)
    assert wang2024.travel_pitch_poles(tuned, PARAMS).real.max() < 0.0


def test_design_survey_finds_stable_designs_only_with_k_lambda_above_k_rho() -> None:
    assert wang2024.design_survey(wang2024.TABLE1["K_travel"], samples=200)[0] == 0
    assert wang2024.design_survey(wang2024.TUNED["K_travel"], samples=200)[0] > 50


def test_progress_is_called_once_per_run(quick) -> None:
    _, labels = quick
    assert len(labels) == wang2024.run_count(quick=True) == wang2024.run_count(quick=False)


def _shape(value: object) -> object:
    if isinstance(value, dict):
        return {k: _shape(v) for k, v in value.items()}
    return "leaf"


def test_tables_have_the_specified_keys_and_one_shape(quick) -> None:
    tables = quick[0].tables
    for block in ("paper", "ours", "ours_tuned"):
        assert set(tables[block]) == {"table2", "table3"}
        assert set(tables[block]["table2"]) == {"ExpertPID", "LQR+PID", "MFAC"}
        assert set(tables[block]["table3"]) == {"ExpertPID", "LQR+PID", "MFAC"}
        for name in wang2024.CONTROLLERS:
            assert set(tables[block]["table2"][name]) == TABLE2_KEYS
            assert set(tables[block]["table3"][name]) == TABLE3_KEYS
    assert _shape(tables["paper"]) == _shape(tables["ours"]) == _shape(tables["ours_tuned"])
    for key in ("ablation_input_differentiation", "ablation_K", "settings", "claims"):
        assert key in tables


def test_mfac_elevation_overshoot_is_no_larger_than_the_baselines(quick) -> None:
    t2 = quick[0].tables["ours"]["table2"]
    key = "elevation_overshoot_pct"
    assert t2["MFAC"][key] <= t2["LQR+PID"][key]
    assert t2["MFAC"][key] <= t2["ExpertPID"][key]
    assert t2["MFAC"][key] < 1.0
    assert t2["LQR+PID"][key] > 10.0


def test_mfac_travel_overshoot_is_no_larger_with_k_lambda_above_k_rho(quick) -> None:
    # With Table 1's K_lambda < K_rho the travel loop is unstable (see the linear
    # analysis); the full run shows it, the quick run is too short to.
    t2 = quick[0].tables["ours_tuned"]["table2"]
    key = "travel_overshoot_pct"
    assert t2["MFAC"][key] <= t2["LQR+PID"][key]
    assert t2["MFAC"][key] <= t2["ExpertPID"][key]


def test_input_differentiation_lowers_the_overshoot(quick) -> None:
    tables = quick[0].tables
    ablation = tables["ablation_input_differentiation"]
    key = "elevation_overshoot_pct"
    assert ablation["with"][key] < ablation["without"][key]
    for row in tables["ablation_K"].values():
        assert row["with_input_differentiation"][key] < row["without_input_differentiation"][key]


def test_k_trades_overshoot_against_convergence(quick) -> None:
    rows = quick[0].tables["ablation_K"]
    with_id = [rows[str(K)]["with_input_differentiation"] for K in wang2024.ABLATION_K]
    overshoot = [row["elevation_overshoot_pct"] for row in with_id]
    assert overshoot[0] > overshoot[1] >= overshoot[2]
    assert with_id[2]["elevation_settling_s"] > with_id[1]["elevation_settling_s"]


def test_small_expert_thresholds_wreck_the_expert_pid(quick) -> None:
    tables = quick[0].tables
    small = tables["ablation_expert_thresholds"]["elevation_overshoot_pct"]
    assert small > 2 * tables["ours"]["table2"]["ExpertPID"]["elevation_overshoot_pct"]


def test_write_results_writes_report_tables_figures_and_traces(quick, tmp_path) -> None:
    result = quick[0]
    folder = write_results(result, tmp_path)
    assert folder == tmp_path / "wang2024"
    report = (folder / "report.md").read_text(encoding="utf-8")
    for stem in result.figures:
        assert (folder / f"{stem}.png").stat().st_size > 0
        assert f"]({stem}.png)" in report
    assert {p.stem for p in folder.glob("*.png")} >= {"fig5_elevation", "fig6_travel", "fig7_pitch"}
    assert len(list(folder.glob("*.csv"))) == len(result.traces) == 2
    assert "| paper | ours |" in report
    assert "differ from the paper" in report
    tables = json.loads((folder / "tables.json").read_text(encoding="utf-8"))
    assert tables["paper"] == wang2024.PAPER
    assert set(tables) >= {"paper", "ours", "settings"}


def test_traces_are_sampled_and_finite(quick) -> None:
    frame = quick[0].traces["figs5_7_traces"]
    assert {"t_s", "elevation_ref_rad", "MFAC_elevation_rad", "LQR+PID_travel_rad"} <= set(frame)
    assert np.all(np.isfinite(frame.to_numpy()))
    assert frame["t_s"].iloc[1] == pytest.approx(wang2024.SCENARIO["dt_s"])


def test_summary_puts_ours_beside_the_papers(quick) -> None:
    text = wang2024.summary(quick[0])
    for name in wang2024.CONTROLLERS:
        assert name in text
    paper = wang2024.PAPER["table2"]["LQR+PID"]["elevation_overshoot_pct"]
    assert f"elevation_overshoot_pct {paper:g} ->" in text


def test_the_run_is_deterministic(quick) -> None:
    again = wang2024.run(quick=True, progress=lambda label: None)
    first, second = quick[0].tables["ours"], again.tables["ours"]
    assert json.dumps(first, sort_keys=True) == json.dumps(second, sort_keys=True)
    assert math.isfinite(first["table2"]["MFAC"]["elevation_settling_s"])
