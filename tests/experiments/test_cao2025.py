"""Cao & Tan (2025) reproduction: the experiment definitions and a quick run of each."""

from __future__ import annotations

import copy
import json
import math
import subprocess
import sys

import numpy as np
import pytest

from modelfree import config
from modelfree.experiments import cao2025, load, write_results
from modelfree.experiments.cao2025 import report
from modelfree.experiments.cao2025.verdicts import claims as check_claims
from modelfree.plants import PiezoStage
from modelfree.simulation import Response

from ._paper_text import CAO_TAN_2025, interval, number, table

FREQUENCIES = ("10", "20", "50", "80")


@pytest.fixture(scope="module")
def quick() -> tuple[object, list[str]]:
    labels: list[str] = []
    return cao2025.run(quick=True, progress=labels.append), labels


def test_registered_under_its_paper_key() -> None:
    assert load("cao2025") is cao2025


def test_controller_parameters_are_the_papers() -> None:
    # Section 3: MFAC lam=0.3, rho=1, mu=2, eta=0.8; MFAPC adds Nu=2, N_p=5, n_p=3,
    # delta=1; eps=1e-5 (section 2.3).
    assert cao2025.MFAC_PARAMS == {"lam": 0.3, "rho": 1.0, "mu": 2.0, "eta": 0.8, "eps": 1e-5}
    assert cao2025.MFAPC_PARAMS == {
        **cao2025.MFAC_PARAMS,
        "Nu": 2,
        "N": 5,
        "n_p": 3,
        "delta": 1.0,
    }
    controller = cao2025.build("MFAPC", cao2025.MFAPC_PARAMS)
    assert (controller.params.N, controller.params.Nu, controller.params.n_p) == (5, 2, 3)
    assert controller.params.output_limits == (0.0, 120.0)


def test_scenarios_are_the_papers() -> None:
    assert cao2025.FREQUENCIES == (10, 20, 50, 80)
    assert cao2025.CHOICES["square"]["period"] == 0.05
    sine = cao2025.sine_reference(20)
    t = np.linspace(0.0, 0.1, 7)
    assert np.allclose(sine(t), 10.0 * np.sin(2 * np.pi * 20 * t - np.pi / 4) + 10.0)


def test_paper_values_are_the_papers_tables() -> None:
    """PAPER against Tables 1-3 as printed in the paper's text."""
    fields = ("overshoot_pct", "settling_time_s", "steady_state_error_um")
    table1 = {row[0]: row[1:] for row in table(CAO_TAN_2025, "表 1 方波信号跟踪性能数值结果")}
    assert set(table1) == set(cao2025.PAPER["table1"]) == {"MFAC", "MFAPC"}
    for name, (overshoot, settling, steady) in table1.items():
        printed = {fields[0]: number(overshoot), fields[1]: number(settling)}
        assert cao2025.PAPER["table1"][name] == {**printed, fields[2]: interval(steady)}
    captions = {
        "MFAC": "表 2 MFAC 正弦波信号跟踪误差数值结果",
        "MFAPC": "表 3 MFAPC 正弦波信号跟踪误差数值结果",
    }
    assert set(cao2025.PAPER["sine"]) == set(captions)
    for name, caption in captions.items():
        printed = {
            f: {"ME_um": number(me), "RMSE_um": number(rmse), "RRMSE_pct": number(rrmse)}
            for f, me, rmse, rrmse in table(CAO_TAN_2025, caption)
        }
        assert cao2025.PAPER["sine"][name] == printed


def test_sine_figures_score_after_the_first_period() -> None:
    t = np.arange(300) * 1e-4
    r = np.full(300, 10.0)
    y = r.copy()
    y[:100] = 0.0  # start-up transient inside the first period of 100 Hz
    y[200] += 0.5
    response = Response(t=t, r=r, y=y, u=np.zeros(300), dt=1e-4)
    found = cao2025.sine_figures(response, 100.0)
    assert found["ME_um"] == pytest.approx(0.5)
    assert found["RMSE_um"] == pytest.approx(0.5 / math.sqrt(200))


def test_square_figures_ignore_the_preview_before_the_next_edge() -> None:
    t = np.arange(400) * 1e-4
    r = np.where((t >= 0.01) & (t < 0.03), 15.0, 5.0)
    y = np.where((t >= 0.01 - 2e-4) & (t < 0.03 - 2e-4), 15.0, 5.0)  # moves 2 samples early
    response = Response(t=t, r=r, y=y, u=np.zeros(400), dt=1e-4)
    found = cao2025.square_figures(response, horizon=3)
    assert found == {
        "overshoot_pct": 0.0,
        "settling_time_s": 0.0,
        "steady_state_error_um": [0.0, 0.0],
    }
    assert math.isinf(cao2025.square_figures(response, horizon=1)["settling_time_s"])


def test_runs_are_deterministic() -> None:
    short = cao2025.Settings(0.06, 0.02, (), ())
    first, second = (
        cao2025.evaluate("MFAPC", cao2025.MFAPC_PARAMS, short, 0, lambda _: None) for _ in range(2)
    )
    assert first.table1 == second.table1 and first.sine == second.sine


def test_progress_ticks_once_per_run(quick: tuple[object, list[str]]) -> None:
    _, labels = quick
    assert len(labels) == cao2025.run_count(quick=True)


def test_tables_have_the_documented_shape(quick: tuple[object, list[str]]) -> None:
    result, _ = quick
    tables = result.tables
    assert tables["paper"] == cao2025.PAPER
    for key in ("ours", "ours_tuned"):
        block = tables[key]
        assert set(block) == {"table1", "sine"}
        for name in ("MFAC", "MFAPC"):
            row = block["table1"][name]
            assert set(row) == {"overshoot_pct", "settling_time_s", "steady_state_error_um"}
            assert len(row["steady_state_error_um"]) == 2
            assert set(block["sine"][name]) == set(FREQUENCIES)
            for f in FREQUENCIES:
                assert set(block["sine"][name][f]) == {"ME_um", "RMSE_um", "RRMSE_pct"}
    assert tables["parameters"]["MFAPC"] == cao2025.MFAPC_PARAMS


def test_quick_run_shows_the_papers_orderings(quick: tuple[object, list[str]]) -> None:
    sine = quick[0].tables["ours"]["sine"]
    for f in FREQUENCIES:
        assert sine["MFAPC"][f]["RMSE_um"] < sine["MFAC"][f]["RMSE_um"]
    rrmse = [sine["MFAC"][f]["RRMSE_pct"] for f in FREQUENCIES]
    assert rrmse == sorted(rrmse) and len(set(rrmse)) == 4


def test_quick_run_meets_the_papers_mfapc_figures(quick: tuple[object, list[str]]) -> None:
    tables = quick[0].tables
    targets = cao2025.TARGETS
    ours = tables["ours"]
    assert ours["sine"]["MFAPC"]["10"]["RMSE_um"] <= targets["RMSE_10_um"]
    assert ours["sine"]["MFAPC"]["80"]["RMSE_um"] <= targets["RMSE_80_um"]
    assert ours["table1"]["MFAPC"]["settling_time_s"] <= targets["settling_time_s"]
    tuned = tables["ours_tuned"]
    assert tuned["table1"]["MFAPC"]["overshoot_pct"] <= targets["overshoot_pct"]
    assert tuned["table1"]["MFAPC"]["settling_time_s"] <= targets["settling_time_s"]
    assert all(tables["claims"]["ours_tuned"].values())
    picked = tables["parameters"]["MFAPC_tuned"]
    assert {k: v for k, v in picked.items() if k not in cao2025.TUNING_GRID} == {
        k: v for k, v in cao2025.MFAPC_PARAMS.items() if k not in cao2025.TUNING_GRID
    }


def test_write_results_writes_every_file(quick: tuple[object, list[str]], tmp_path) -> None:
    result, _ = quick
    folder = write_results(result, tmp_path)
    names = {p.name for p in folder.iterdir()}
    assert {"report.md", "tables.json", "square.csv", "sine_80hz.csv"} <= names
    assert {f"{stem}.png" for stem in result.figures} <= names
    tables = json.loads((folder / "tables.json").read_text(encoding="utf-8"))
    assert {"paper", "ours", "ours_tuned"} <= set(tables)
    report = (folder / "report.md").read_text(encoding="utf-8")
    assert "![Fig. 6: square-wave tracking](fig6_square_tracking.png)" in report
    assert "differ from the paper" in report
    header = (folder / "square.csv").read_text(encoding="utf-8").splitlines()[0]
    assert header.startswith("t_s,r_um,y_MFAC_um")


def test_summary_puts_ours_beside_the_paper(quick: tuple[object, list[str]]) -> None:
    text = cao2025.summary(quick[0])
    ours = quick[0].tables["ours"]["table1"]["MFAPC"]["overshoot_pct"]
    assert f"overshoot {ours:.2f} % (paper {cao2025.TARGETS['overshoot_pct']:g})" in text
    assert "claims" in text


def test_config_defaults_are_the_papers_parameters() -> None:
    # modelfree.config reads them from the data module; the clamp is the stage's 0-120 V.
    _, mfapc = config.CONTROLLERS["mfapc"]
    assert mfapc == {**cao2025.MFAPC_PARAMS, "phi0": config.PHI0, "output_limits": (0.0, 120.0)}
    _, mfac = config.CONTROLLERS["mfac"]
    assert mfac == {**cao2025.MFAC_PARAMS, "phi0": config.PHI0, "output_limits": (0.0, 120.0)}


def test_the_simulated_stage_runs_at_the_rigs_rate() -> None:
    assert PiezoStage().dt == pytest.approx(1.0 / cao2025.RIG["sample_rate_Hz"], rel=1e-12)


def test_reference_rms_is_that_of_the_sine_over_whole_periods() -> None:
    t = np.arange(1000) * 1e-4  # one period of 10 Hz
    r = cao2025.sine_reference(10)(t)
    assert cao2025.reference_rms() == pytest.approx(math.sqrt(np.mean(r**2)), rel=1e-12)


def test_the_report_writes_the_papers_sine_as_printed() -> None:
    # Section 3.2: y(t) = 10 sin(2 pi f t - pi/4) + 10.
    assert report.sine_formula() == "10 sin(2 pi f t - pi/4) + 10"


def test_targets_are_table2s_frequencies_of_table3() -> None:
    assert cao2025.TARGET_FREQUENCIES == (10, 80)
    assert set(cao2025.TARGETS) == {"overshoot_pct", "settling_time_s", "RMSE_10_um", "RMSE_80_um"}
    assert cao2025.TARGETS["RMSE_80_um"] == cao2025.PAPER["sine"]["MFAPC"]["80"]["RMSE_um"]


def test_config_reads_the_data_without_loading_the_runs_or_matplotlib() -> None:
    heavy = ("matplotlib", "pandas", "modelfree.experiments.cao2025.scenarios")
    code = f"import sys, modelfree.config; print([m for m in {heavy!r} if m in sys.modules])"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "[]"


def test_controller_units_default_is_the_reproductions_own_runs(
    quick: tuple[object, list[str]],
) -> None:
    tables = quick[0].tables
    units = tables["controller_units"]
    assert units["default"] == "micrometres"
    assert units["results"]["micrometres"] == tables["ours"]
    assert units["claims"]["micrometres"] == tables["claims"]["ours"]
    assert units["units"]["sensor_volts"]["scale_per_um"] == cao2025.SENSOR_VOLTS_PER_UM
    assert units["units"]["sensor_volts"]["phi0"] == cao2025.SENSOR_VOLTS.phi0


def test_sensor_volts_run_a_slower_loop_than_micrometres(quick: tuple[object, list[str]]) -> None:
    # lam acts as lam / s^2 = 6.25 lam: a lower loop gain, so larger errors and slower edges.
    results = quick[0].tables["controller_units"]["results"]
    volts, micrometres = results["sensor_volts"], results["micrometres"]
    for name in ("MFAC", "MFAPC"):
        for f in FREQUENCIES:
            assert volts["sine"][name][f]["RMSE_um"] > 2.0 * micrometres["sine"][name][f]["RMSE_um"]
        assert (
            volts["table1"][name]["settling_time_s"]
            > micrometres["table1"][name]["settling_time_s"]
        )
    claims = quick[0].tables["controller_units"]["claims"]["sensor_volts"]
    assert claims == check_claims(volts)


def test_the_report_reads_the_units_figures_from_the_tables(
    quick: tuple[object, list[str]],
) -> None:
    result = quick[0]
    text = "\n\n".join(result.sections)
    volts = result.tables["controller_units"]["results"]["sensor_volts"]
    assert "## Controller units: micrometres or sensor volts" in text
    ratio = volts["sine"]["MFAC"]["10"]["RMSE_um"] / cao2025.PAPER["sine"]["MFAC"]["10"]["RMSE_um"]
    assert f"MFAC's RMSE is {ratio:.2f} and " in text
    lam = cao2025.MFAC_PARAMS["lam"] / cao2025.SENSOR_VOLTS_PER_UM**2
    assert f"acts as {lam:.4g}" in text
    row = f"| MFAPC | 80 | {cao2025.PAPER['sine']['MFAPC']['80']['ME_um']:.4g} |"
    assert row in text
    assert f"{volts['sine']['MFAPC']['80']['RMSE_um']:.4g} |" in text
    line = next(ln for ln in cao2025.summary(result).splitlines() if ln.startswith("sensor V"))
    assert f"MFAC {volts['sine']['MFAC']['10']['RMSE_um']:.3f}/" in line


def test_the_units_verdict_follows_the_numbers(quick: tuple[object, list[str]]) -> None:
    from modelfree.experiments.cao2025.discussion import _units_verdict

    tables = copy.deepcopy(quick[0].tables)
    units = tables["controller_units"]
    units["results"]["sensor_volts"] = copy.deepcopy(units["results"]["micrometres"])
    units["claims"]["sensor_volts"] = units["claims"]["micrometres"]
    text = _units_verdict(tables)
    assert "for neither controller" in text
    assert "lie between" not in text and "suggests" not in text
    assert "We keep micrometres as the default" in text
