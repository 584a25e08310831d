"""``modelfree run`` / ``serve-plant`` and the shared factories in ``modelfree.config``."""

from __future__ import annotations

import math
import os
import signal
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from modelfree import signals
from modelfree.cli import main
from modelfree.config import build_controller, build_plant, parse_params, parse_reference
from modelfree.realtime import read_log


@pytest.mark.parametrize(
    ("argv", "needle"),
    [
        (["--controller", "lqg"], "unknown controller 'lqg'"),
        (["--reference", "tri:3"], "unknown reference 'tri:3'"),
        (["--reference", "sine:fast"], "'fast' is not a number"),
        (["--plant", "tcp://x:1"], "use sim:NAME, udp://HOST:PORT or daq://DEVICE"),
        (["--plant", "udp://localhost"], "must look like udp://HOST:PORT"),
        (["--plant", "sim:rocket"], "unknown plant 'rocket'"),
        (["--duration", "-1"], "must both be > 0"),
        (["--param", "lam"], "must look like key=value"),
        (["--param", "lam=-1"], "lam=-1"),
        (["--param", "bogus=1"], "has no parameter 'bogus'; allowed: lam"),
        (["--output-limits", "0;120"], "must be LO,HI"),
        (["--max-misses", "0"], "--max-misses=0 must be an integer >= 1"),
        (["--plant", "sim:helicopter", "--rate", "500"], "Helicopter3DOF has 6 outputs"),
        (["--plant", "sim:piezo", "--rate", "5000"], "does not match the plant sim:piezo"),
        (
            ["--param", "output_limits=(0, 130)", "--output-limits", "0,120"],
            "output_limits=(0.0, 130.0) are looser than RunnerSettings.output_limits",
        ),
    ],
)
def test_bad_arguments_give_one_line_and_exit_2(argv: list[str], needle: str, capsys) -> None:
    assert main(["run", "--duration", "0.01", *argv]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and err.startswith("modelfree run: error: ")
    assert needle in err


def test_output_limits_are_given_to_the_controller(tmp_path: Path, capsys) -> None:
    log = tmp_path / "limits.h5"
    argv = ["run", "--duration", "0.02", "--output-limits", "0,100", "--log", str(log)]
    assert main(argv) == 0
    assert "limited by the runner" not in capsys.readouterr().out
    meta = read_log(log).attrs
    assert meta["controller_params"]["output_limits"] == [0.0, 100.0]
    assert meta["limiter"] == {"clamped": 0, "slewed": 0}


def test_toml_unknown_key_and_missing_file(tmp_path: Path, capsys) -> None:
    config = tmp_path / "bad.toml"
    config.write_text('controller = "mfac"\nspeed = 3\n')
    assert main(["run", str(config)]) == 2
    assert "unknown key 'speed'" in capsys.readouterr().err
    assert main(["run", str(tmp_path / "none.toml")]) == 2
    assert capsys.readouterr().err.count("\n") == 1


def test_run_from_toml_with_override(tmp_path: Path, capsys) -> None:
    log = tmp_path / "run.h5"
    config = tmp_path / "run.toml"
    config.write_text(
        'controller = "mfac"\nplant = "sim:piezo"\nreference = "square:20"\n'
        f'rate = 2000\nduration = 0.05\nlog = "{log.as_posix()}"\n'
        "[controller_params]\nlam = 0.5\n[plant_params]\ndt = 0.0005\n"
    )
    assert main(["run", str(config), "--reference", "sine:10"]) == 0
    out = capsys.readouterr().out
    assert "RMSE" in out and "RRMSE" in out and "lateness us" in out
    frame = read_log(log)
    meta = frame.attrs
    assert 0 < len(frame) <= 100
    assert meta["controller_params"]["lam"] == 0.5
    assert meta["extra"]["options"]["reference"] == "sine:10"
    assert meta["rate_hz"] == 2000.0


def test_serve_plant_bad_plant_exits_2() -> None:
    proc = subprocess.run(
        [sys.executable, "-m", "modelfree.cli", "serve-plant", "rocket", "--port", "0"],
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert proc.returncode == 2
    assert proc.stderr.strip().splitlines() == [
        "modelfree serve-plant: error: unknown plant 'rocket'; allowed: piezo, helicopter, "
        "hou-cubic, hou-time-varying, hou-switched, or an import path module:Class or file.py:Class"
    ]


def test_cao2025_defaults() -> None:
    mfac = build_controller("mfac")
    p = mfac.params
    assert (p.lam, p.rho, p.eta, p.mu, p.eps, p.phi0) == (0.3, 1.0, 0.8, 2.0, 1e-5, 0.2)
    assert p.output_limits == (0.0, 120.0)
    q = build_controller("MFAPC", lam=0.4).params
    assert (q.lam, q.N, q.Nu, q.n_p, q.delta) == (0.4, 5, 2, 3, 1.0)
    assert type(build_controller("cfdl")).__name__ == "CFDL"
    assert type(build_plant("piezo", seed=1)).__name__ == "PiezoStage"
    assert type(build_plant("hou_cubic")).__name__ == "HouCubic"


def test_references() -> None:
    t = np.linspace(0.0, 0.1, 101)
    expected = 10.0 * np.sin(2 * math.pi * 80.0 * t - math.pi / 4) + 10.0
    np.testing.assert_allclose(parse_reference("sine:80")(t), expected, rtol=0, atol=1e-12)
    assert parse_reference("square:20") == signals.square(period=0.05, low=5.0, high=15.0)
    assert parse_reference("square:period=0.05,low=5,high=15") == parse_reference("square")
    assert parse_reference("step:10") == signals.step(amplitude=10.0)
    with pytest.raises(ValueError, match="unknown parameter 'width'; allowed: period"):
        parse_reference("square:width=3")
    with pytest.raises(ValueError, match="must be > 0 Hz"):
        parse_reference("square:0")


def test_parse_params() -> None:
    assert parse_params(["lam=0.5", "output_limits=(0, 120)", "params=quanser2005"]) == {
        "lam": 0.5,
        "output_limits": (0, 120),
        "params": "quanser2005",
    }


@pytest.mark.parametrize(("flag", "prefix"), [([], "fast(MFAPC("), (["--no-compiled"], "MFAPC(")])
def test_controller_runs_as_its_compiled_twin_unless_told_not_to(
    tmp_path: Path, flag: list[str], prefix: str, capsys
) -> None:
    log = tmp_path / "run.h5"
    argv = ["run", "--controller", "mfapc", "--duration", "0.01", "--log", str(log), *flag]
    assert main(argv) == 0
    assert read_log(log).attrs["controller"].startswith(prefix)


def test_the_stopped_line_says_what_reached_the_plant(tmp_path: Path) -> None:
    from modelfree.cli import run
    from modelfree.realtime import FakeClock, RunnerSettings, StopRequest, run_loop

    from ._plants import Constant, Recorder

    stop = StopRequest()
    stop.request(signal.SIGTERM)
    result = run_loop(Constant(), Recorder(), np.zeros_like, cycles=5, stop=stop)
    assert run.stopped_line(result) == (
        "modelfree run: stopped: interrupted: SIGTERM received before the plant was opened; "
        "nothing was sent to the plant"
    )
    clock, path = FakeClock(), tmp_path / "fault.h5"
    backend = Recorder(clock=clock, bad={30: math.nan})
    settings = RunnerSettings(rate=1000.0, safe_output=-1.0)
    result = run_loop(
        Constant(), backend, np.zeros_like, cycles=50, settings=settings, clock=clock, log=path
    )
    assert run.stopped_line(result) == (
        "modelfree run: stopped: bad measurement: non-finite measurement y=nan "
        f"(after 30 cycles, t = 0.03 s); safe output -1 applied (the plant counted 30 cycles); "
        f"log {path}: 30 rows"
    )


@pytest.mark.parametrize(
    ("argv", "line"),
    [
        ([], "engine: compiled (auto: the whole cycle runs in one numba loop)"),
        (["--engine", "python"], "engine: python (engine 'python' asked for)"),
        (["--no-compiled"], "engine: python (the controller MFAPC is a Python object, not a"),
    ],
)
def test_run_says_which_engine_ran_and_why(argv: list[str], line: str, tmp_path, capsys) -> None:
    log = tmp_path / "run.h5"
    assert main(["run", "--duration", "0.05", "--log", str(log), *argv]) == 0
    assert line in capsys.readouterr().out.splitlines()[1]
    attrs = read_log(log).attrs
    assert line == f"engine: {attrs['engine']} ({attrs['engine_reason']})"[: len(line)]


@pytest.mark.parametrize(
    ("argv", "needle"),
    [
        (["--no-compiled"], "--engine=compiled needs the controller's compiled twin, which --no-"),
        (
            ["--plant", "sim:helicopter", "--rate", "500"],
            "--engine=compiled cannot run this loop: plant Helicopter3DOF runs in the vector loop",
        ),
    ],
)
def test_the_compiled_engine_refuses_what_it_cannot_run(argv, needle: str, capsys) -> None:
    assert main(["run", "--duration", "0.05", "--engine", "compiled", *argv]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and needle in err


def test_run_warns_when_most_cycles_were_skipped(capsys) -> None:
    from modelfree.cli import run
    from modelfree.realtime import TimingSummary

    def summary(cycles: int, skipped: int, unanswered: int) -> TimingSummary:
        return TimingSummary(cycles, skipped, unanswered, 0, 0, *[0.0] * 7)

    assert run.skipped_warning(summary(900, 100, 0), 10000.0) is None
    assert run.skipped_warning(summary(0, 0, 0), 10000.0) is None
    assert run.skipped_warning(summary(34, 19966, 19900), 10000.0) == (
        "modelfree run: warning: 19966 of 20000 cycles (100%) were skipped, the input held "
        "(19900 got no measurement in time): the loop did not keep 10000 Hz; a lower --rate, "
        "or a faster link to the plant"
    )
    assert "their deadlines passed during overruns" in run.skipped_warning(
        summary(800, 201, 0), 1000.0
    )


def test_serve_plant_stopped_between_bind_and_serving_closes_its_socket(
    monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture
) -> None:
    """A SIGTERM right after the bind (here from inside ``configure_process``) is the
    server's stop request: it closes the socket and ends with its summary, exit 0."""
    from modelfree.realtime import server as server_module
    from modelfree.realtime import timing

    closed = []
    close = server_module.PlantServer.close

    def recorded_close(self) -> None:
        closed.append(self.address)
        close(self)

    monkeypatch.setattr(server_module.PlantServer, "close", recorded_close)
    monkeypatch.setattr(
        timing, "configure_process", lambda *_: os.kill(os.getpid(), signal.SIGTERM)
    )
    assert main(["serve-plant", "piezo", "--port", "0"]) == 0
    assert len(closed) == 1
    assert "stopped by SIGTERM: served 0 requests" in capsys.readouterr().out
