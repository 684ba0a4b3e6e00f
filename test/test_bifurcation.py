"""Bifurcation sweeps (``drillstring_analysis.studies.bifurcation``) and the ``bifurcation`` and
``lyapunov`` executables: ranges, onset detection, parallel determinism, continuation, CLI."""
from __future__ import annotations

import json
import signal
import subprocess
import sys
import time
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pytest

from drillstring_sim.dynamics.modal_system import ModalSystem
from drillstring_sim.integration import stepper
from drillstring_sim.model.config import ModelConfig

from drillstring_analysis.cli import bifurcation as bifurcation_cli, lyapunov
from drillstring_analysis.drillstring.operating_point import AnalysisSettings, analyse_point
from drillstring_analysis.studies.bifurcation import (SweepResult, SweepSpec, find_onset, parse_range,
                                                      run_sweep)

import orbits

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


def assert_thesis_picture(values, lam, regimes, onset):
    """45 rpm period-1 (lambda < 0), 55 rpm chaotic (Fig. 4.4).  50 rpm lies 0.4 rpm above the
    onset from rest (49.6 rpm, Fig. 4.9d) where a period-1 orbit coexists with the chaotic
    attractor (see the continuation test): which one a run from rest reaches after a chaotic
    transient depends on its last bits, so it need only be one of them, its sign matching its
    regime, and the onset follows from it."""
    assert list(values) == [45.0, 50.0, 55.0]
    assert lam[0] < 0 and regimes[0] == "period-1"
    assert lam[2] > 0 and regimes[2] == "chaotic"
    assert (lam[1] > 0 and regimes[1] == "chaotic") or (lam[1] < 0 and regimes[1] == "period-1")
    assert onset == ((50.0 if lam[1] > 0 else 55.0), True)


@pytest.fixture(scope="module")
def points_from_other_starts():
    """The small sweep's points from the other starts at rest 1e-9 apart (orbits.rest_starts)."""
    system = orbits.default_system()
    return [[analyse_point(ModelConfig(), rpm, SMALL, state=stepper.new_state(system, z), system=system)
             for rpm in SWEEP_RPM] for z in orbits.rest_starts(system)[1:]]


@pytest.mark.slow   # real sweep points (600 settling revolutions each) / a subprocess
@pytest.mark.chaotic
@pytest.mark.parametrize("start", range(orbits.N_STARTS))
def test_small_sweep_signs_and_onset(serial_sweep, points_from_other_starts, start):
    # Reduced settings (600 settling revolutions, 100 intervals) keep the thesis picture:
    # measured lambda = -0.407, +0.600, +0.512 1/s here; period-1, chaotic, chaotic.
    # Start 0 is the sweep from rest itself, the others its points from rest + i 1e-9.
    if start == 0:
        points, onset = serial_sweep.points, serial_sweep.onset()
    else:
        points = points_from_other_starts[start - 1]
        onset = find_onset(SWEEP_RPM, [p.max_lyapunov for p in points], [p.poincare_spread for p in points])
    assert_thesis_picture([p.rpm for p in points], [p.max_lyapunov for p in points],
                          [p.regime for p in points], onset)


@pytest.mark.slow
def test_process_pool_gives_identical_results(serial_sweep):
    parallel = run_sweep(SweepSpec(ModelConfig(), "rpm", SWEEP_RPM, settings=SMALL), workers=2)
    # The same kernels on the same inputs on one host, in another process: exact by construction.
    for a, b in zip(serial_sweep.points, parallel.points):
        assert a.rpm == b.rpm
        np.testing.assert_array_equal(a.exponents, b.exponents)
        np.testing.assert_array_equal(a.history, b.history)
        np.testing.assert_array_equal(a.poincare, b.poincare)
        np.testing.assert_array_equal(a.final_state, b.final_state)
        assert a.regime == b.regime
    assert parallel.onset() == serial_sweep.onset()


@pytest.mark.slow   # real sweep points (600 settling revolutions each) / a subprocess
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


@pytest.mark.slow
@pytest.mark.chaotic
def test_continuation_up_starts_each_point_from_the_previous_final_state(serial_sweep):
    up = run_sweep(SweepSpec(ModelConfig(), "rpm", SWEEP_RPM, settings=SMALL, start="up"))
    # The first point starts from rest as in the independent sweep: identical.
    np.testing.assert_array_equal(up.points[0].exponents, serial_sweep.points[0].exponents)
    # The second starts from the first's final state (flags re-derived, time reset to 0) ...
    system = ModalSystem.from_config(ModelConfig())
    start = stepper.new_state(system, up.points[0].final_state[:system.state_size], 0.0)
    again = analyse_point(ModelConfig(), 50.0, SMALL, state=start, system=system)
    np.testing.assert_array_equal(up.points[1].exponents, again.exponents)
    np.testing.assert_array_equal(up.points[1].poincare, again.poincare)
    # ... on the period-1 orbit of 45 rpm, from which it stays on the period-1 branch at 50 rpm
    # (measured lambda = -0.23 1/s; from rest +0.60 here: coexisting attractors).
    assert up.points[1].max_lyapunov < 0.0
    assert up.points[1].regime == "period-1"
    # 55 rpm continued from that orbit is chaotic (Fig. 4.9): from the sweep's start and two more
    # 1e-9 apart, since which value one orbit's finite-time lambda takes is not portable.
    from_50 = stepper.new_state(system, up.points[1].final_state[:system.state_size], 0.0)
    for state in orbits.perturbed_starts(from_50)[1:]:
        assert analyse_point(ModelConfig(), 55.0, SMALL, state=state, system=system).max_lyapunov > 0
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

# 500 settling revolutions reach the attractor; 200 x 0.1 rev give lambda an interval that
# excludes zero at 45 and 55 rpm (30 intervals are too few: its sign at 55 rpm then varies with
# the orbit, e.g. under a 5e-7 change of rtol).
SMALL_CLI = ["--settle-revolutions", "500", "--intervals", "200", "--poincare-revolutions", "100"]


@pytest.mark.slow   # real sweep points (600 settling revolutions each) / a subprocess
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
    # Measured with these settings: -0.446, +0.541, +0.427 1/s.
    assert_thesis_picture([p["rpm"] for p in summary["points"]], lam, [p["regime"] for p in summary["points"]],
                          (summary["onset_rpm"], summary["onset_confirmed"]))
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
    from drillstring_sim.cli import common

    class Terminal(io.StringIO):
        def isatty(self):
            return True

    term = Terminal()
    monkeypatch.setattr(sys, "stderr", term)
    with common.progress_bar(3) as advance:
        for value in (45, 50, 55):
            advance(f"{value}: chaotic")
    assert "3/3" in term.getvalue() and "55: chaotic" in term.getvalue()
    quiet = Terminal()
    monkeypatch.setattr(sys, "stderr", quiet)
    with common.progress_bar(3, quiet=True) as advance:
        advance()
    assert quiet.getvalue() == ""


@pytest.mark.slow   # real sweep points (600 settling revolutions each) / a subprocess
def test_param_sweep_end_to_end_reaches_the_model(capsys, tmp_path):
    # Sweeping the clearance at 55 rpm: at 12.7 mm the stabilizers are in contact nearly all the
    # time, at 50.8 mm (twice the 25.4 mm default) almost never -- the field reached the model.
    npz = tmp_path / "clearance.npz"
    assert bifurcation_cli.main(["--param", "clearance", "--values", "0.0127,0.0508", "--at-rpm", "55",
                                 *SMALL_CLI, "--workers", "2", "--json", "--output", str(npz)]) == 0
    summary = json.loads(capsys.readouterr().out)
    assert summary["param"] == "clearance" and summary["rpm"] == 55.0
    assert "onset_value" in summary and summary["onset_rpm"] is None
    tight, loose = summary["points"]
    assert (tight["clearance"], loose["clearance"]) == (0.0127, 0.0508)
    assert tight["rpm"] == loose["rpm"] == 55.0
    assert tight["contact_fraction"] > 0.9 and loose["contact_fraction"] < 0.05
    np.testing.assert_array_equal(np.load(npz)["values"], [0.0127, 0.0508])
    # an integer field takes integral values from the range text
    spec = bifurcation_cli.sweep_spec_from_args(
        bifurcation_cli.build_parser().parse_args(["--param", "elements", "--values", "8:10:2"]), ModelConfig())
    assert [job.cfg.elements for job in spec.jobs()] == [8, 10]


@pytest.mark.parametrize("argv, needle", [
    (["--rpm", "50:40:1"], "--rpm"),
    (["--param", "nosuchfield", "--values", "1,2"], "nosuchfield"),
    (["--param", "clearance"], "--values"),
    (["--rpm", "0,50"], "rpm"),
    (["--rpm", "45", "--set", "clearance=-1"], "clearance"),
    (["--rpm", "45", "--output", "sweep.txt", "--intervals", "5", "--settle-revolutions", "5"], "--output"),
    (["--rpm", "45,46", "--start", "up", "--scheduler", "tcp://127.0.0.1:9"], "--scheduler"),
])
def test_bifurcation_cli_bad_input_exits_2_with_one_line(argv, needle, capsys, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    assert bifurcation_cli.main([*argv, "--quiet"]) == 2
    err = capsys.readouterr().err
    assert err.startswith("error: ") and err.count("\n") == 1
    assert needle in err


@pytest.mark.slow   # real sweep points (600 settling revolutions each) / a subprocess
def test_bifurcation_executable_exit_status_in_a_subprocess():
    proc = subprocess.run([sys.executable, "-m", "drillstring_analysis.cli.bifurcation", "--rpm", "50:40:1"],
                          cwd=ROOT, capture_output=True, text=True, timeout=120)
    assert proc.returncode == 2
    assert proc.stdout == ""
    assert proc.stderr.count("\n") == 1 and "--rpm" in proc.stderr and "Traceback" not in proc.stderr


# --- exit statuses 1 (failed computation) and 130 (interrupted) ------------------------------------

#: A wall stiffness so large that the contact step size underflows at once: a real failed run.
DIVERGING = ["--set", "wellbore_stiffness=1e30"]


@pytest.mark.parametrize("module", ["lyapunov", "bifurcation_cli"])
def test_failed_integration_exits_1_with_one_line(module, capsys):
    main = {"lyapunov": lyapunov.main, "bifurcation_cli": bifurcation_cli.main}[module]
    argv = ["--rpm", "55", *DIVERGING, "--settle-revolutions", "20", "--intervals", "5"]
    assert main(argv + (["--workers", "1", "--quiet"] if module == "bifurcation_cli" else [])) == 1
    err = capsys.readouterr().err
    assert err.startswith("error: ") and err.count("\n") == 1 and "step size" in err


@pytest.mark.parametrize("module", ["lyapunov", "bifurcation_cli"])
def test_keyboard_interrupt_exits_130(module, monkeypatch, capsys):
    def interrupted(*args, **kwargs):
        raise KeyboardInterrupt
    # lyapunov calls analyse_point itself; bifurcation's points run as the engine's analyse_task
    from drillstring_analysis.studies import engine
    monkeypatch.setattr(lyapunov, "analyse_point", interrupted)
    monkeypatch.setattr(engine, "analyse_point", interrupted)
    main = {"lyapunov": lyapunov.main, "bifurcation_cli": bifurcation_cli.main}[module]
    assert main(["--rpm", "55", "--workers", "1"] if module == "bifurcation_cli" else ["--rpm", "55"]) == 130
    assert "Traceback" not in capsys.readouterr().err


def _import_seconds(module: str) -> float:
    """Wall time of a fresh interpreter importing ``module`` on this machine, at its current load."""
    start = time.monotonic()
    subprocess.run([sys.executable, "-c", f"import {module}"], cwd=ROOT, check=True, timeout=120)
    return time.monotonic() - start


@pytest.mark.slow
@pytest.mark.parametrize("module, extra", [
    ("lyapunov", ["--rpm", "55", "--spectrum-revolutions", "0"]),
    ("bifurcation", ["--rpm", "50,55,60", "--workers", "2"])])
def test_sigint_ends_a_running_executable_with_130(module, extra):
    # A long tangent stage (Python loop over intervals) so SIGINT arrives mid-computation.
    argv = [sys.executable, "-m", f"drillstring_analysis.cli.{module}", "--settle-revolutions", "50",
            "--intervals", "200000", "--poincare-revolutions", "10", *extra]
    # The signal must reach the computation, not the imports (a KeyboardInterrupt there is
    # Python's own traceback): wait for this machine's import time, measured now, plus 3 s.
    startup_s = _import_seconds(f"drillstring_analysis.cli.{module}")
    proc = subprocess.Popen(argv, cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        time.sleep(startup_s + 3.0)
        assert proc.poll() is None, proc.communicate()
        sent = time.monotonic()
        proc.send_signal(signal.SIGINT)
        out, err = proc.communicate(timeout=10)
        assert time.monotonic() - sent < 2.0
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.communicate()
    assert proc.returncode == 130
    assert out == "" and "Traceback" not in err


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
    # the interval on lambda_max and how the run ended
    low, high = summary["max_lyapunov_ci"]
    assert low < summary["max_lyapunov"] < high
    # Student t with about 10 degrees of freedom: wider than the normal 1.96, far from t_3
    assert 2 * 2.0 * summary["stderr"] < high - low < 2 * 2.5 * summary["stderr"]
    assert (summary["intervals"], summary["stopped_by"], summary["ci_level"]) == (40, "intervals", 0.95)
    assert summary["lyapunov_verdict"] == ("chaotic" if low > 0 else "periodic" if high < 0 else "undetermined")
    assert summary["verdict_reason"]


def test_lyapunov_cli_stopping_rule(capsys):
    # 45 rpm (period-1): a target of 0.05 1/s is reached within the 400-interval limit
    argv = ["--rpm", "45", *LYAP_SMALL, "--spectrum-revolutions", "0", "--json", "--target-ci", "0.05",
            "--max-intervals", "400", "--ci-level", "0.9"]
    assert lyapunov.main(argv) == 0
    summary = json.loads(capsys.readouterr().out)
    low, high = summary["max_lyapunov_ci"]
    assert summary["ci_level"] == 0.9
    assert summary["stopped_by"] == "target_ci" and 40 <= summary["intervals"] <= 400
    assert 0.5 * (high - low) <= 0.05
    assert summary["lyapunov_verdict"] == "periodic" and high < 0
    # an unreachable target stops at the limit and says so
    assert lyapunov.main([*argv[:-4], "--target-ci", "1e-9", "--max-intervals", "60"]) == 0
    summary = json.loads(capsys.readouterr().out)
    assert (summary["stopped_by"], summary["intervals"]) == ("max_intervals", 60)
    for bad, name in ((["--target-ci", "-1"], "target_ci"), (["--ci-level", "1.5"], "ci_level")):
        assert lyapunov.main(["--rpm", "45", *LYAP_SMALL, *bad]) == 2
        assert name in capsys.readouterr().err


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
