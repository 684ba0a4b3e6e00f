"""The ``data_chaos`` executable: CSV, NPZ and MCAP inputs, JSON output, plot, one-line errors."""
from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from drillstring_analysis.cli import data_chaos as cli

ROOT = Path(__file__).resolve().parents[1]
HENON_LAMBDA = 0.419        # per iteration (the accuracy target is tested in test_data_chaos.py;
                            # here 10 %: the plumbing must deliver the series and its time base)
DT = 0.5                    # s per iteration in these files: lambda = 0.838 1/s

JOINT_STATE_DEF = """std_msgs/Header header
string[] name
float64[] position
float64[] velocity
float64[] effort
================================================================================
MSG: std_msgs/Header
builtin_interfaces/Time stamp
string frame_id
================================================================================
MSG: builtin_interfaces/Time
int32 sec
uint32 nanosec
"""


def henon_x(n=800):
    x, y, out = 0.1, 0.0, []
    for i in range(n + 1000):
        x, y = 1 - 1.4 * x * x + y, 0.3 * x
        if i >= 1000:
            out.append(x)
    return np.array(out)


@pytest.fixture(scope="module")
def series():
    return henon_x()


def run(capsys, *args):
    code = cli.main(list(args))
    out = capsys.readouterr()
    return code, out.out, out.err


def check_henon(summary):
    assert summary["verdict"] == "chaotic", summary["reasons"]
    assert summary["max_lyapunov"] == pytest.approx(HENON_LAMBDA / DT, rel=0.10)
    assert summary["delay_s"] == DT and summary["embedding_dimension"] == 2
    for key in ("max_lyapunov_range", "zero_one_K", "surrogate_rank", "reasons"):
        assert key in summary


def test_csv_with_time_column_and_plot(tmp_path, capsys, series):
    path = tmp_path / "henon.csv"
    np.savetxt(path, np.column_stack([np.arange(len(series)) * DT, series]), delimiter=",",
               header="time_s,x", comments="")
    png = tmp_path / "out" / "henon.png"
    code, out, _ = run(capsys, "--csv", str(path), "--column", "x", "--time-column", "time_s",
                       "--json", "--plot", str(png))
    assert code == 0
    check_henon(json.loads(out))
    assert png.stat().st_size > 10_000


def test_npz_with_dt(tmp_path, capsys, series):
    path = tmp_path / "henon.npz"
    np.savez(path, x=series, dt=DT)
    code, out, _ = run(capsys, "--npz", str(path), "--json")
    assert code == 0
    check_henon(json.loads(out))


def test_stick_slip_csv_limit_cycle_and_a_short_window(tmp_path, capsys):
    """The rig record (1 kHz bit speed): a limit cycle with its period in the JSON; a 4 s window
    of it: exit 0, "undetermined" and why (an error exit is for unreadable input only)."""
    from drillstring_analysis.chaos.data import reference_series
    rpm, dt = reference_series.stick_slip(seed=2)
    path = tmp_path / "rig.csv"
    np.savetxt(path, rpm[:, None], delimiter=",", header="bit_rpm", comments="")
    code, out, _ = run(capsys, "--csv", str(path), "--column", "bit_rpm", "--dt", str(dt), "--json")
    summary = json.loads(out)
    assert code == 0 and summary["verdict"] == "regular" and summary["regime"] == "limit cycle"
    assert 1 / summary["limit_cycle"]["period_s"] == pytest.approx(2.6, rel=0.02)
    short = tmp_path / "window.csv"
    np.savetxt(short, rpm[-4000:, None], delimiter=",", header="bit_rpm", comments="")
    code, out, err = run(capsys, "--csv", str(short), "--column", "bit_rpm", "--dt", str(dt))
    assert code == 0 and err == ""
    assert out.startswith("verdict: undetermined") and "too short: 10." in out


def _write_mcap(path, series, log_offset_ns=0):
    """/x (Float64: no header, times from the log time) and /joints (JointState stamped from
    0 s); the log times of /joints lag their stamps by ``log_offset_ns`` + 7 ns."""
    from mcap_ros2.writer import Writer
    with open(path, "wb") as handle:
        writer = Writer(handle)
        f64 = writer.register_msgdef("std_msgs/msg/Float64", "float64 data\n")
        joints = writer.register_msgdef("sensor_msgs/msg/JointState", JOINT_STATE_DEF)
        for i, v in enumerate(series):
            t_ns = int(round(i * DT * 1e9))
            writer.write_message("/x", f64, {"data": float(v)}, log_time=t_ns, publish_time=t_ns)
            stamp = {"sec": t_ns // 1_000_000_000, "nanosec": t_ns % 1_000_000_000}
            writer.write_message("/joints", joints, {"header": {"stamp": stamp, "frame_id": ""},
                                                     "name": ["spindle", "midspan_x"], "position": [0.0, float(v)],
                                                     "velocity": [], "effort": []},
                                 log_time=t_ns + log_offset_ns + 7, publish_time=t_ns + 7)
        writer.finish()


@pytest.mark.parametrize("topic, field", [("/x", "data"), ("/joints", "midspan_x"), ("/joints", "position[1]"),
                                          ("/joints", "position[midspan_x]")])
def test_mcap_fields(tmp_path, capsys, series, topic, field):
    path = tmp_path / "rig.mcap"
    _write_mcap(path, series)
    code, out, _ = run(capsys, "--mcap", str(path), "--topic", topic, "--field", field, "--json")
    assert code == 0
    check_henon(json.loads(out))


def test_mcap_of_a_type_this_machine_does_not_have(tmp_path, capsys, series):
    """A rig's own message type (not installed here: rig_msgs does not exist) is decoded from the
    definition recorded in the file, so any recording can be analysed offline."""
    from mcap_ros2.writer import Writer
    path = tmp_path / "custom.mcap"
    with open(path, "wb") as handle:
        writer = Writer(handle)
        speed = writer.register_msgdef("rig_msgs/msg/BitSpeed", "float64 rpm\nuint32 sequence\n")
        for i, v in enumerate(series):
            t_ns = int(round(i * DT * 1e9))
            writer.write_message("/rig/bit", speed, {"rpm": float(v), "sequence": i}, log_time=t_ns, publish_time=t_ns)
        writer.finish()
    code, out, _ = run(capsys, "--mcap", str(path), "--topic", "/rig/bit", "--field", "rpm", "--json")
    assert code == 0
    check_henon(json.loads(out))
    code, _, err = run(capsys, "--mcap", str(path), "--topic", "/rig/bit", "--field", "torque")
    assert code == 2 and "'torque'" in err and "rpm" in err and "sequence" in err


@pytest.mark.parametrize("args, names", [
    (["--column", "y", "--dt", "1"], "--column"),
    (["--column", "x"], "--dt"),
    (["--column", "x", "--dt", "-1"], "--dt"),
    (["--column", "x", "--time-column", "jitter"], "--time-column"),
    (["--column", "bad", "--dt", "1"], "--column"),
])
def test_bad_csv_input_is_one_line_naming_the_field(tmp_path, capsys, series, args, names):
    path = tmp_path / "bad.csv"
    jitter = np.arange(len(series)) * DT + np.where(np.arange(len(series)) % 2, 0.2, 0.0)
    rows = ["x,jitter,bad"] + [f"{v},{t},{'n/a' if i == 3 else v}" for i, (v, t) in enumerate(zip(series, jitter))]
    path.write_text("\n".join(rows) + "\n")
    code, out, err = run(capsys, "--csv", str(path), *args)
    assert code == 2 and out == ""
    lines = err.strip().splitlines()
    assert len(lines) == 1 and names in lines[0], err


def test_mcap_sample_times_are_the_stamps_from_a_zero_stamp_on(tmp_path, capsys, series):
    """interface.message_seconds: a zero header stamp is time 0, not a missing stamp.  With the
    log times 1000 s behind the stamps, taking the first (zero) stamp as missing would put that
    sample 1000 s off and the series would be refused as not uniformly spaced."""
    path = tmp_path / "late_log.mcap"
    _write_mcap(path, series, log_offset_ns=1000 * 10**9)
    code, out, err = run(capsys, "--mcap", str(path), "--topic", "/joints", "--field", "midspan_x", "--json")
    assert code == 0, err
    check_henon(json.loads(out))


def test_unreadable_mcap_is_one_line_naming_the_option(tmp_path, capsys):
    path = tmp_path / "garbage.mcap"
    path.write_bytes(b"not an mcap file at all" * 10)
    code, out, err = run(capsys, "--mcap", str(path), "--topic", "/x", "--field", "data")
    assert code == 2 and out == ""
    assert len(err.strip().splitlines()) == 1 and "--mcap" in err and "not a readable MCAP file" in err


def test_bad_mcap_field_and_topic(tmp_path, capsys, series):
    path = tmp_path / "rig.mcap"
    _write_mcap(path, series[:600])
    code, _, err = run(capsys, "--mcap", str(path), "--topic", "/joints", "--field", "linear_acceleration.x")
    assert code == 2 and len(err.strip().splitlines()) == 1
    assert "--field" in err and "linear_acceleration.x" in err and "position" in err
    code, _, err = run(capsys, "--mcap", str(path), "--topic", "/nothing", "--field", "data")
    assert code == 2 and "--topic" in err


def test_module_entry_point_runs(tmp_path, series):
    path = tmp_path / "henon.npz"
    np.savez(path, x=series, dt=DT)
    proc = subprocess.run([sys.executable, "-m", "drillstring_analysis.cli.data_chaos", "--npz", str(path)],
                          cwd=ROOT, capture_output=True, text=True, timeout=120)
    assert proc.returncode == 0, proc.stderr
    assert proc.stdout.startswith("verdict: chaotic")


@pytest.mark.skipif(not (ROOT / "install" / "setup.bash").is_file(), reason="install/ is absent: run via `make test`")
def test_installed_for_ros2_run():
    exe = ROOT / "install" / "drillstring_vibration" / "lib" / "drillstring_vibration" / "data_chaos"
    assert exe.is_file()
    proc = subprocess.run(["bash", "-c", f"source install/setup.bash && {exe} --help"], cwd=ROOT,
                          capture_output=True, text=True, timeout=60)
    assert proc.returncode == 0 and "--mcap" in proc.stdout
