"""The ``simulate`` executable: JSON summary, output files, errors."""
from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from drillstring_sim.cli import simulate as simulate_cli
from drillstring_sim.model.config import ModelConfig

ROOT = Path(__file__).resolve().parents[1]
PERIOD_40_RPM = 1.5                     # s
CLEARANCE = ModelConfig().clearance     # m
SHORT_RUN = ["--rpm", "40", "--revolutions", "20"]
COLUMNS = ["t_s"] + [f"{p}_{q}" for p in ("midspan", "upper_stabilizer", "lower_stabilizer")
                     for q in ("x_m", "y_m", "vx_m_s", "vy_m_s")]

#: Regression value: the steady 40-rpm midspan amplitude of the default 10-mode model as the
#: integrator gave it when these tests were written (0.070341 m); the full physical model gives
#: 0.070807 m (test_integrator's Fig. 4.2 test), so 1 % holds both.
MIDSPAN_40_RPM_M = 0.0703

def run_json(capsys, *args):
    assert simulate_cli.main(["--json", *args]) == 0
    captured = capsys.readouterr()
    return json.loads(captured.out)


def test_json_summary_is_plausible(capsys):
    summary = run_json(capsys, *SHORT_RUN)
    for key in ("midspan_amplitude_m", "stabilizer_amplitude_m", "contact_fraction", "contact_fraction_upper",
                "contact_fraction_lower", "sim_time_s", "wall_time_s", "steps", "rpm", "config"):
        assert key in summary, key
    assert summary["rpm"] == 40.0
    assert summary["sim_time_s"] == pytest.approx(20 * PERIOD_40_RPM, rel=1e-12)
    # Steady forward whirl: midspan ~70 mm, stabilizers rolling just beyond the 25.4 mm clearance.
    assert summary["midspan_amplitude_m"] == pytest.approx(MIDSPAN_40_RPM_M, rel=0.01)
    assert CLEARANCE < summary["stabilizer_amplitude_m"] < CLEARANCE * 1.01
    assert summary["contact_fraction"] == max(summary["contact_fraction_upper"], summary["contact_fraction_lower"])
    assert 0.9 < summary["contact_fraction"] <= 1.0      # in contact from the first revolution on
    assert summary["rhs_evaluations"] >= 6 * summary["steps"] > 0    # six stages per accepted step
    assert 0.0 < summary["wall_time_s"] < 30.0
    assert summary["samples"] == 3001                     # 0 to 30 s at 100 Hz, both ends
    assert ModelConfig.from_dict(summary["config"]) == ModelConfig()


def test_human_summary(capsys):
    assert simulate_cli.main(SHORT_RUN) == 0
    out = capsys.readouterr().out
    assert "40 rpm" in out and f"midspan {MIDSPAN_40_RPM_M * 1e3:.1f}" in out and "contact fraction" in out


def test_options_reach_the_model(capsys):
    summary = run_json(capsys, "--duration", "3", "--set", "clearance=0.0508", "--drag", "false")
    assert summary["sim_time_s"] == pytest.approx(3.0)
    assert summary["config"]["clearance"] == 0.0508 and summary["config"]["drag"] is False


def test_print_config(capsys):
    assert simulate_cli.main(["--print-config", "--collar-length", "20"]) == 0
    assert ModelConfig.from_json(capsys.readouterr().out) == ModelConfig(collar_length=20.0)


def test_csv_output(tmp_path, capsys):
    path = tmp_path / "run.csv"
    assert simulate_cli.main([*SHORT_RUN, "--output", str(path)]) == 0
    with open(path, encoding="utf-8") as handle:
        assert handle.readline().strip().split(",") == COLUMNS
    table = np.loadtxt(path, delimiter=",", skiprows=1)
    assert table.shape == (3001, 13)
    np.testing.assert_allclose(table[:, 0], np.arange(3001) / 100.0, atol=1e-9)
    radius = np.hypot(table[-600:, 1], table[-600:, 2])
    assert radius.max() == pytest.approx(MIDSPAN_40_RPM_M, rel=0.01)


def test_npz_output_and_revolution_sampling(tmp_path, capsys):
    path = tmp_path / "run.npz"
    assert simulate_cli.main([*SHORT_RUN, "--sampling", "revolution", "--phase", "0.5",
                              "--output", str(path)]) == 0
    with np.load(path) as data:
        assert list(data["columns"]) == COLUMNS
        assert data["table"].shape == (20, 13)
        states = data["states"]
        assert states.shape == (20, 2 * 10 + 1)                    # modal [y, y', theta]
        np.testing.assert_allclose(np.mod(states[:, -1], 2 * np.pi), 0.5, atol=1e-9)
        np.testing.assert_allclose(np.diff(data["t_s"]), PERIOD_40_RPM, atol=1e-9)
        assert str(data["coordinates"]) == "modal"
        assert ModelConfig.from_json(str(data["config_json"])) == ModelConfig()


def test_png_plot(tmp_path, capsys):
    path = tmp_path / "run.png"
    assert simulate_cli.main([*SHORT_RUN, "--plot", str(path)]) == 0
    from matplotlib import image
    pixels = image.imread(path)
    assert pixels.ndim == 3 and pixels.shape[0] > 300 and pixels.shape[1] > 600
    assert pixels.std() > 0.01                                      # not a blank canvas


@pytest.mark.parametrize("args, name", [
    (["--rpm", "nan"], "rpm"), (["--rpm", "-5"], "rpm"), (["--rpm", "0"], "rpm"),
    (["--set", "clearance=0"], "clearance"), (["--clearance", "-1"], "clearance"),
    (["--duration", "nan"], "duration"), (["--revolutions", "-3"], "revolutions"),
    (["--sample-rate", "0"], "sample_rate"), (["--output", "run.txt"], "output"),
    (["--plot", "run.jpg"], "plot"), (["--output", "/no/such/folder/run.csv"], "output"),
    (["--full", "--sampling", "steps"], "sampling")])
def test_bad_input_exits_2_with_one_line_naming_the_field(capsys, args, name):
    assert simulate_cli.main([*args]) == 2
    err = capsys.readouterr().err
    assert err.startswith(f"error: {name}") and err.count("\n") == 1 and "Traceback" not in err


def test_subprocess_json_and_error():
    proc = subprocess.run([sys.executable, "-m", "drillstring_sim.cli.simulate", "--json", "--revolutions", "5"],
                          cwd=ROOT, capture_output=True, text=True, timeout=120)
    assert proc.returncode == 0, proc.stderr
    assert json.loads(proc.stdout)["sim_time_s"] == pytest.approx(5 * PERIOD_40_RPM)
    proc = subprocess.run([sys.executable, "-m", "drillstring_sim.cli.simulate", "--rpm", "nan"],
                          cwd=ROOT, capture_output=True, text=True, timeout=120)
    assert proc.returncode == 2 and proc.stderr.startswith("error: rpm") and "Traceback" not in proc.stderr


def test_full_model_summary(tmp_path, capsys):
    path = tmp_path / "full.npz"
    assert simulate_cli.main(["--json", "--full", "--revolutions", "2", "--output", str(path)]) == 0
    captured = capsys.readouterr()
    summary = json.loads(captured.out)
    assert "warning: --full" in captured.err and "slow" in captured.err
    assert summary["model"] == "physical" and summary["steps"] is None
    assert summary["contact_fraction_source"] == "samples"
    assert summary["samples"] == 300
    assert 0.03 < summary["midspan_amplitude_m"] < 0.08
    with np.load(path) as data:
        assert str(data["coordinates"]) == "physical"
        assert data["states"].shape[1] == 2 * 64 + 1          # every free DOF, velocities, theta
