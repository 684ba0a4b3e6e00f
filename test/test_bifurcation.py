"""Bifurcation sweeps (``drillstring_analysis.bifurcation``) and the ``bifurcation`` and
``lyapunov`` executables: ranges, onset detection, parallel determinism, continuation, CLI."""
from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pytest

from drillstring_analysis import bifurcation_cli, lyapunov
from drillstring_analysis.bifurcation import SweepResult, SweepSpec, find_onset, parse_range, run_sweep
from drillstring_analysis.operating_point import AnalysisSettings, analyse_point
from drillstring_sim import integrator
from drillstring_sim.config import ModelConfig
from drillstring_sim.dynamics import ModalSystem

ROOT = Path(__file__).resolve().parents[1]

#: Reduced settings for real sweeps in tests (thesis: 2000 revolutions, 500 intervals).
SMALL = AnalysisSettings(settle_revolutions=600, intervals=100, poincare_revolutions=300)
SWEEP_RPM = (45.0, 50.0, 55.0)


# --- parse_range -------------------------------------------------------------------------------

def test_parse_range_inclusive_start_stop_step():
    values = parse_range("40:60:0.4")
    assert len(values) == 51
    assert values[0] == 40.0 and values[-1] == 60.0
    np.testing.assert_allclose(np.diff(values), 0.4, atol=1e-12)
    assert values[13] == 45.2                  # rounded, not 45.199999999999996
    assert parse_range("45:55:5") == [45.0, 50.0, 55.0]
    assert parse_range("50:50:1") == [50.0]
    assert parse_range("40:41:0.3") == pytest.approx([40.0, 40.3, 40.6, 40.9])   # stop not hit


def test_parse_range_comma_lists():
    assert parse_range("45,50,55") == [45.0, 50.0, 55.0]
    assert parse_range("55, 45") == [55.0, 45.0]          # order kept
    assert parse_range("52.4") == [52.4]


@pytest.mark.parametrize("text", ["50:40:1", "40:60:0", "40:60:-1", "40:60", "40:60:1:2",
                                  "a:b:c", "45,x,55", "fast"])
def test_parse_range_bad_strings_raise_naming_the_option(text):
    with pytest.raises(ValueError, match="--rpm") as err:
        parse_range(text)
    assert text in str(err.value)
    with pytest.raises(ValueError, match="--values"):
        parse_range(text, "--values")


# --- onset -------------------------------------------------------------------------------------

def synthetic(values, lambdas, spreads=None):
    spreads = [0.5] * len(values) if spreads is None else spreads
    spec = SweepSpec(ModelConfig(), "rpm", tuple(values))
    points = [SimpleNamespace(max_lyapunov=lam, poincare_spread=s) for lam, s in zip(lambdas, spreads)]
    return SweepResult(spec, points, 0.0)


def test_onset_is_the_first_upward_zero_crossing():
    assert synthetic([40, 45, 50, 55], [-0.5, -0.2, 0.1, 0.3]).onset() == (50.0, True)
    # Several crossings: the first upward one in increasing parameter order.
    assert synthetic([40, 45, 50, 55, 60], [-1.0, 0.2, -0.1, 0.4, 0.5]).onset()[0] == 45.0
    # lambda = 0 counts as "not chaotic" (<= 0) before the crossing.
    assert synthetic([40, 45, 50], [-1.0, 0.0, 0.5]).onset()[0] == 50.0
    # Values given out of order are sorted first.
    assert synthetic([55, 40, 50, 45], [0.3, -0.5, 0.1, -0.2]).onset()[0] == 50.0
    # The Poincare spread at the onset confirms it or not.
    assert synthetic([40, 45], [-0.5, 0.2], spreads=[1e-6, 1e-5]).onset() == (45.0, False)


@pytest.mark.parametrize("lambdas", [[-0.5, -0.2, -0.1], [0.1, 0.2, 0.3], [0.2, -0.1, -0.3], [-0.1]])
def test_onset_is_none_without_an_upward_crossing(lambdas):
    values = [40.0 + 5 * i for i in range(len(lambdas))]
    assert synthetic(values, lambdas).onset() == (None, False)


def test_find_onset_is_the_library_form_of_the_sweep_onset():
    # Sweep engines for grids call it per line with plain arrays.
    assert find_onset([55.0, 40.0, 50.0], [0.3, -0.5, 0.1], [0.5, 0.0, 1e-4]) == (50.0, False)
    assert find_onset([40.0], [0.2], [0.5]).value is None


def test_sweep_jobs_are_picklable_point_calls():
    import pickle
    spec = SweepSpec(ModelConfig(), "clearance", (0.0127, 0.0254), rpm=52.0, settings=SMALL)
    jobs = pickle.loads(pickle.dumps(spec.jobs()))
    assert [(job.cfg.clearance, job.rpm) for job in jobs] == [(0.0127, 52.0), (0.0254, 52.0)]
    assert jobs[0].settings == SMALL
    assert pickle.loads(pickle.dumps(analyse_point)) is analyse_point   # a top-level function


def test_result_arrays_follow_the_given_order():
    result = synthetic([50, 40, 45], [0.1, -0.5, -0.2])
    np.testing.assert_array_equal(result.max_lyapunov, [0.1, -0.5, -0.2])
    np.testing.assert_array_equal(result.values, [50.0, 40.0, 45.0])


def test_sweep_spec_validation():
    with pytest.raises(ValueError, match="--param"):
        SweepSpec(ModelConfig(), "nosuchfield", (1.0,))
    with pytest.raises(ValueError, match="--start"):
        SweepSpec(ModelConfig(), "rpm", (45.0,), start="sideways")
    with pytest.raises(ValueError, match="empty"):
        SweepSpec(ModelConfig(), "rpm", ())
    spec = SweepSpec(ModelConfig(), "clearance", (0.0127,), rpm=52.0)
    cfg, rpm = spec.point(0.0127)
    assert cfg.clearance == 0.0127 and rpm == 52.0
    with pytest.raises(ValueError, match="--workers"):
        run_sweep(SweepSpec(ModelConfig(), "rpm", (45.0,), settings=SMALL), workers=0)


# --- real sweeps -------------------------------------------------------------------------------

@pytest.fixture(scope="module")
def serial_sweep():
    return run_sweep(SweepSpec(ModelConfig(), "rpm", SWEEP_RPM, settings=SMALL), workers=1)


def test_small_sweep_signs_and_onset(serial_sweep):
    # Reduced settings (600 settling revolutions, 100 intervals) keep the thesis picture:
    # measured lambda = -0.407, +0.600, +0.512 1/s; period-1, chaotic, chaotic.
    lam = serial_sweep.max_lyapunov
    assert lam[0] < 0 < lam[1] and lam[2] > 0
    assert [p.regime for p in serial_sweep.points] == ["period-1", "chaotic", "chaotic"]
    assert serial_sweep.onset() == (50.0, True)
    assert [p.rpm for p in serial_sweep.points] == list(SWEEP_RPM)


def test_process_pool_gives_identical_results(serial_sweep):
    parallel = run_sweep(SweepSpec(ModelConfig(), "rpm", SWEEP_RPM, settings=SMALL), workers=2)
    for a, b in zip(serial_sweep.points, parallel.points):
        assert a.rpm == b.rpm
        np.testing.assert_array_equal(a.exponents, b.exponents)
        np.testing.assert_array_equal(a.history, b.history)
        np.testing.assert_array_equal(a.poincare, b.poincare)
        np.testing.assert_array_equal(a.final_state, b.final_state)
        assert a.regime == b.regime
    assert parallel.onset() == serial_sweep.onset()


def test_any_executor_runs_the_independent_points(serial_sweep):
    # A thread pool stands in for an external engine (e.g. a Dask client's executor).
    from concurrent.futures import ThreadPoolExecutor
    seen = []
    with ThreadPoolExecutor(max_workers=2) as pool:
        threaded = run_sweep(SweepSpec(ModelConfig(), "rpm", SWEEP_RPM, settings=SMALL), executor=pool,
                             progress=lambda done, total, value, point: seen.append((done, total)))
    assert sorted(seen) == [(1, 3), (2, 3), (3, 3)]
    for a, b in zip(serial_sweep.points, threaded.points):
        np.testing.assert_array_equal(a.exponents, b.exponents)


def test_continuation_up_starts_each_point_from_the_previous_final_state(serial_sweep):
    up = run_sweep(SweepSpec(ModelConfig(), "rpm", SWEEP_RPM, settings=SMALL, start="up"))
    # The first point starts from rest as in the independent sweep: identical.
    np.testing.assert_array_equal(up.points[0].exponents, serial_sweep.points[0].exponents)
    # The second starts from the first's final state (flags re-derived, time reset to 0) ...
    system = ModalSystem.from_config(ModelConfig())
    start = integrator.new_state(system, up.points[0].final_state[:system.state_size], 0.0)
    again = analyse_point(ModelConfig(), 50.0, SMALL, state=start, system=system)
    np.testing.assert_array_equal(up.points[1].exponents, again.exponents)
    np.testing.assert_array_equal(up.points[1].poincare, again.poincare)
    # ... which differs from the independent start; measured: it stays on the period-1
    # branch at 50 rpm (lambda = -0.23 1/s) where the start from rest is chaotic (+0.60):
    # coexisting attractors.
    assert up.points[1].max_lyapunov != serial_sweep.points[1].max_lyapunov
    assert up.points[1].regime == "period-1"
    assert up.points[2].max_lyapunov > 0


def test_continuation_down_runs_in_decreasing_order():
    seen = []
    down = run_sweep(SweepSpec(ModelConfig(), "rpm", (45.0, 55.0),
                               settings=AnalysisSettings(settle_revolutions=100, intervals=20,
                                                         poincare_revolutions=50), start="down"),
                     progress=lambda done, total, value, point: seen.append(value))
    assert seen == [55.0, 45.0]
    assert [p.rpm for p in down.points] == [45.0, 55.0]      # results in the given order


# --- bifurcation executable --------------------------------------------------------------------

SMALL_CLI = ["--settle-revolutions", "200", "--intervals", "30", "--poincare-revolutions", "100"]


def test_bifurcation_cli_json_output_and_plot(tmp_path, capsys):
    npz, csv, png = tmp_path / "sweep.npz", tmp_path / "sweep.csv", tmp_path / "sweep.png"
    argv = ["--rpm", "45,50,55", *SMALL_CLI, "--workers", "2", "--json", "--quiet",
            "--output", str(npz), "--plot", str(png)]
    assert bifurcation_cli.main(argv) == 0
    out = capsys.readouterr()
    summary = json.loads(out.out)
    assert out.err == ""
    assert "onset_rpm" in summary
    assert summary["param"] == "rpm" and summary["start"] == "independent"
    assert len(summary["points"]) == 3
    for point, rpm in zip(summary["points"], (45.0, 50.0, 55.0)):
        assert {"rpm", "max_lyapunov", "regime"} <= set(point)
        assert point["rpm"] == rpm
        assert np.isfinite(point["max_lyapunov"])
    lam = [p["max_lyapunov"] for p in summary["points"]]
    # Measured with these settings: -0.128, +0.744, +0.767 1/s.
    assert lam[0] < 0 < lam[1] and lam[2] > 0
    assert summary["onset_rpm"] == 50.0 and summary["onset_confirmed"] is True
    assert [p["regime"] for p in summary["points"]] == ["period-1", "chaotic", "chaotic"]
    data = np.load(npz)
    np.testing.assert_array_equal(data["values"], [45.0, 50.0, 55.0])
    np.testing.assert_allclose(data["max_lyapunov"], lam)
    assert len(data["diagram_vx"]) == 3 * 100
    assert json.loads(str(data["summary"]))["onset_rpm"] == summary["onset_rpm"]
    assert ModelConfig.from_json(str(data["config"])) == ModelConfig()
    assert png.stat().st_size > 1000 and png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    # CSV: one row per section point.
    # Without --quiet the progress bar stays silent when stderr is not a terminal.
    assert bifurcation_cli.main(["--rpm", "45", *SMALL_CLI, "--output", str(csv)]) == 0
    out = capsys.readouterr()
    assert out.err == "" and "chaos onset" in out.out
    rows = csv.read_text().splitlines()
    assert rows[0] == "rpm,max_lyapunov_per_s,regime,section_vx_m_s"
    assert len(rows) == 1 + 100
    assert rows[1].split(",")[0] == "45.0"


def test_progress_bar_draws_on_a_terminal_and_counts_points(monkeypatch):
    import io
    from drillstring_sim import cli

    class Terminal(io.StringIO):
        def isatty(self):
            return True

    term = Terminal()
    monkeypatch.setattr(sys, "stderr", term)
    with cli.progress_bar(3) as advance:
        for value in (45, 50, 55):
            advance(f"{value}: chaotic")
    assert "3/3" in term.getvalue() and "55: chaotic" in term.getvalue()
    quiet = Terminal()
    monkeypatch.setattr(sys, "stderr", quiet)
    with cli.progress_bar(3, quiet=True) as advance:
        advance()
    assert quiet.getvalue() == ""


@pytest.mark.parametrize("argv, needle", [
    (["--rpm", "50:40:1"], "--rpm"),
    (["--param", "nosuchfield", "--values", "1,2"], "nosuchfield"),
    (["--param", "clearance"], "--values"),
    (["--rpm", "0,50"], "rpm"),
    (["--rpm", "45", "--set", "clearance=-1"], "clearance"),
    (["--rpm", "45", "--output", "sweep.txt", "--intervals", "5", "--settle-revolutions", "5"], "--output"),
])
def test_bifurcation_cli_bad_input_exits_2_with_one_line(argv, needle, capsys, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    assert bifurcation_cli.main([*argv, "--quiet"]) == 2
    err = capsys.readouterr().err
    assert err.startswith("error: ") and err.count("\n") == 1
    assert needle in err


def test_bifurcation_executable_exit_status_in_a_subprocess():
    proc = subprocess.run([sys.executable, "-m", "drillstring_analysis.bifurcation_cli", "--rpm", "50:40:1"],
                          cwd=ROOT, capture_output=True, text=True, timeout=120)
    assert proc.returncode == 2
    assert proc.stdout == ""
    assert proc.stderr.count("\n") == 1 and "--rpm" in proc.stderr and "Traceback" not in proc.stderr


# --- lyapunov executable -----------------------------------------------------------------------

LYAP_SMALL = ["--settle-revolutions", "200", "--intervals", "40", "--poincare-revolutions", "100",
              "--spectrum-revolutions", "40"]


def test_lyapunov_cli_json(capsys):
    assert lyapunov.main(["--rpm", "55", *LYAP_SMALL, "--exponents", "2", "--json"]) == 0
    summary = json.loads(capsys.readouterr().out)
    assert {"max_lyapunov", "exponents", "regime", "converged", "wall_time_s"} <= set(summary)
    assert summary["rpm"] == 55.0
    assert len(summary["exponents"]) == 2 and summary["max_lyapunov"] == summary["exponents"][0]
    assert isinstance(summary["converged"], bool)
    assert summary["wall_time_s"] > 0
    assert "history" not in summary
    assert summary["spectrum"]["peaks"]                # the spectrum runs after the exponents
    assert summary["max_orthonormality_error"] < 1e-12


def test_lyapunov_cli_history(capsys):
    assert lyapunov.main(["--rpm", "45", *LYAP_SMALL, "--spectrum-revolutions", "0",
                          "--json", "--history"]) == 0
    summary = json.loads(capsys.readouterr().out)
    assert len(summary["history"]) == 40 and len(summary["history_t_s"]) == 40
    assert summary["history"][-1] == pytest.approx(summary["max_lyapunov"])
    assert np.all(np.diff(summary["history_t_s"]) > 0)
    assert "spectrum" not in summary


def test_lyapunov_cli_text_and_bad_input(capsys):
    assert lyapunov.main(["--rpm", "45", *LYAP_SMALL]) == 0
    text = capsys.readouterr().out
    assert "lambda_max" in text and "spectrum peaks" in text
    assert lyapunov.main(["--rpm", "-5", *LYAP_SMALL]) == 2
    err = capsys.readouterr().err
    assert err.startswith("error: ") and "rpm" in err and err.count("\n") == 1
    assert lyapunov.main(["--rpm", "45", "--exponents", "21", *LYAP_SMALL]) == 2
    assert "exponents" in capsys.readouterr().err
