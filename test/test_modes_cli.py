"""The ``modes`` executable: JSON report, convergence study, configuration options, errors."""
from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from drillstring_sim.cli import modes as modes_cli
from drillstring_sim.model.config import ModelConfig, field_names, field_type

#: repository root (test/conftest.py puts it on sys.path); the subprocess runs from it
ROOT = Path(__file__).resolve().parents[1]

TABLE_4_1_TEN_ELEMENTS = [0.0, 0.2643, 2.1654, 5.8332, 11.3734, 18.7737, 28.0619, 34.9017, 39.2875, 52.5086]
#: Table 4.1 modes 2..4 (pendulum, first two flexible) for 4, 6, 8, 10, 12, 14 elements.
TABLE_4_1_ROWS_2_TO_4 = {
    "4": (0.2822, 2.1770, 5.8763), "6": (0.2723, 2.1700, 5.8453), "8": (0.2674, 2.1670, 5.8365),
    "10": (0.2643, 2.1654, 5.8332), "12": (0.2622, 2.1643, 5.8315), "14": (0.2608, 2.1635, 5.8306)}
TABLE_4_6_DAMPING = (0.0166, 0.1361, 0.3665, 0.7146)


def run_json(capsys, *args):
    assert modes_cli.main(["--json", *args]) == 0
    captured = capsys.readouterr()
    assert captured.err == ""
    return json.loads(captured.out)


def test_json_report(capsys):
    report = run_json(capsys)
    assert {"frequencies_hz", "modes"} <= set(report)
    assert "convergence" not in report
    freqs = report["frequencies_hz"]
    assert len(freqs) == 10
    assert abs(freqs[0]) <= 1e-6
    np.testing.assert_allclose(freqs[1:], TABLE_4_1_TEN_ELEMENTS[1:], rtol=5e-3)
    modes = report["modes"]
    assert len(modes) == 10
    for m in modes:
        assert {"frequency_hz", "damping_ratio", "kind"} <= set(m)
    assert [m["kind"] for m in modes] == ["translation"] * 2 + ["pendulum"] * 2 + ["flexible"] * 6
    assert [m["plane"] for m in modes] == ["x2", "x3"] * 5
    assert [m["damping_ratio"] for m in modes[:2]] == [None, None]      # rigid: no ratio
    np.testing.assert_allclose([m["damping_ratio"] for m in modes[2:10:2]], TABLE_4_6_DAMPING, rtol=2e-2)
    for m in modes[2:]:
        # zeta = beta omega / 2 with beta = 0.02 s, alpha = 0
        assert m["damping_ratio"] == pytest.approx(0.02 * 2 * np.pi * m["frequency_hz"] / 2, rel=1e-12)
    assert report["config"] == ModelConfig().to_dict()


def test_json_convergence(capsys):
    report = run_json(capsys, "--convergence", "4,6,8,10,12,14")
    conv = report["convergence"]
    assert list(conv) == ["4", "6", "8", "10", "12", "14"]
    for n, expected in TABLE_4_1_ROWS_2_TO_4.items():
        assert len(conv[n]) == 10
        assert abs(conv[n][0]) <= 1e-6
        np.testing.assert_allclose(conv[n][1:4], expected, rtol=5e-3)
    assert conv["10"] == report["frequencies_hz"]
    pendulum = [conv[n][1] for n in conv]
    assert all(a > b for a, b in zip(pendulum, pendulum[1:]))


def test_count_option(capsys):
    report = run_json(capsys, "--count", "4")
    assert len(report["frequencies_hz"]) == 4
    np.testing.assert_allclose(report["frequencies_hz"][1:], TABLE_4_1_TEN_ELEMENTS[1:4], rtol=5e-3)


def test_table_output(capsys):
    assert modes_cli.main([]) == 0
    out = capsys.readouterr().out
    lines = out.splitlines()
    assert lines[0] == "Retained lateral modes"
    rows = [line.split() for line in lines[2:12]]
    assert [r[1] for r in rows] == ["translation"] * 2 + ["pendulum"] * 2 + ["flexible"] * 6
    assert [float(r[3]) for r in rows[::2]] == [0.0, 0.2643, 2.1654, 5.8332, 11.3734]
    assert [r[4] for r in rows[2::2]] == ["0.0166", "0.1361", "0.3665", "0.7146"]   # Table 4.6


def test_print_config_round_trips_and_reflects_set(capsys):
    assert modes_cli.main(["--print-config", "--set", "clearance=0.03"]) == 0
    out = capsys.readouterr().out
    cfg = ModelConfig.from_json(out)
    assert cfg.clearance == 0.03
    assert cfg == ModelConfig(clearance=0.03)


def test_config_file_then_options_then_set(capsys, tmp_path):
    path = tmp_path / "cfg.json"
    path.write_text(ModelConfig(collar_length=20.0, clearance=0.02, elements=8).to_json(), encoding="utf-8")
    assert modes_cli.main(["--print-config", "--config", str(path), "--clearance", "0.03",
                           "--elements", "12", "--set", "elements=14"]) == 0
    cfg = ModelConfig.from_json(capsys.readouterr().out)
    assert (cfg.collar_length, cfg.clearance, cfg.elements) == (20.0, 0.03, 14)


def test_invalid_set_exits_2_naming_the_field(capsys):
    assert modes_cli.main(["--set", "elements=0"]) == 2
    captured = capsys.readouterr()
    assert captured.out == ""
    assert "elements" in captured.err
    assert "Traceback" not in captured.err
    assert len(captured.err.strip().splitlines()) == 1


@pytest.mark.parametrize("args, name", [
    (["--set", "drag=maybe"], "drag"),
    (["--collar-inner-diameter", "0.3"], "collar_inner_diameter"),
    (["--set", "bogus_field=1"], "bogus_field"),
    (["--modes", "45"], "modes"),
    (["--convergence", "4,x"], "--convergence"),
    (["--count", "0"], "--count"),
    (["--config", "/nonexistent/cfg.json"], "/nonexistent/cfg.json"),
])
def test_other_errors_exit_2_without_traceback(capsys, args, name):
    assert modes_cli.main(args) == 2
    err = capsys.readouterr().err
    assert name in err and "Traceback" not in err and err.startswith("error: ")


def test_elements_option_changes_the_mesh(capsys):
    report = run_json(capsys, "--elements", "12")
    assert report["config"]["elements"] == 12
    # Table 4.1, 12 elements: the pendulum frequency 0.2622 Hz (0.2643 for 10)
    assert report["frequencies_hz"][1] == pytest.approx(0.2622, rel=5e-3)
    assert report["frequencies_hz"][1] < 0.2635
    assert report["frequencies_hz"][2] == pytest.approx(2.1643, rel=5e-4)


def _cli_value(name, value):
    kind = field_type(name)
    if kind is bool:
        return str(not value).lower(), not value
    if kind is int:
        return str(value + 2), value + 2
    if kind is str:
        from drillstring_sim.model import config
        choices = {"gravity_tension": config.GRAVITY_TENSION_CHOICES, "drag_law": config.DRAG_LAW_CHOICES,
                   "friction_velocity": config.FRICTION_VELOCITY_CHOICES,
                   "shear_coefficient": config.SHEAR_COEFFICIENT_CHOICES, "top_drive": config.TOP_DRIVE_CHOICES}[name]
        new = next(c for c in choices if c != value)
        return new, new
    new = value * 0.9 if value else 0.25
    return repr(new), new


def test_every_field_has_a_dashed_option():
    parser = modes_cli.build_parser()
    options = {opt for action in parser._actions for opt in action.option_strings}
    for name in field_names():
        assert "--" + name.replace("_", "-") in options


@pytest.mark.parametrize("name", field_names())
def test_every_field_option_sets_the_field(capsys, name):
    default = getattr(ModelConfig(), name)
    text, expected = _cli_value(name, default)
    assert modes_cli.main(["--print-config", "--" + name.replace("_", "-"), text]) == 0
    cfg = ModelConfig.from_json(capsys.readouterr().out)
    assert getattr(cfg, name) == expected != default
    # nothing else changed
    assert cfg.replace(**{name: default}) == ModelConfig()


def test_subprocess_json():
    proc = subprocess.run([sys.executable, "-m", "drillstring_sim.cli.modes", "--json"], cwd=ROOT,
                          capture_output=True, text=True, timeout=60)
    assert proc.returncode == 0, proc.stderr
    report = json.loads(proc.stdout)
    np.testing.assert_allclose(report["frequencies_hz"][1:], TABLE_4_1_TEN_ELEMENTS[1:], rtol=5e-3)
    assert abs(report["frequencies_hz"][0]) <= 1e-6
    assert [m["kind"] for m in report["modes"]][:4] == ["translation", "translation", "pendulum", "pendulum"]


def test_subprocess_error_exit_status():
    proc = subprocess.run([sys.executable, "-m", "drillstring_sim.cli.modes", "--set", "elements=0"], cwd=ROOT,
                          capture_output=True, text=True, timeout=60)
    assert proc.returncode == 2
    assert "elements" in proc.stderr and "Traceback" not in proc.stderr
