"""The installed executables (where `ros2 run` finds them) start, serve their parameters, and
end within 2 s with status 0 on SIGINT and SIGTERM (bringup's recording then complete); bringup
records by default and not with `record:=false`; the launch file and parameters file."""
import importlib.util
import os
import signal
import stat
import tempfile
import time
from pathlib import Path

import pytest
import yaml
from diagnostic_msgs.msg import DiagnosticArray

from drillstring_sim import interface

from drillstring_analysis.recording.mcap import ReadReport, read_messages
from ros_helpers import REPO_ROOT, Probe, start, stop

PACKAGE = "drillstring_vibration"
PREFIX = REPO_ROOT / "install" / PACKAGE
LIB = PREFIX / "lib" / PACKAGE
#: executable -> the nodes it runs
EXECUTABLES = {
    "sim_node": ("drillstring_sim",),
    "analysis_node": ("drillstring_analysis",),
    "bringup": ("drillstring_sim", "drillstring_analysis", "drillstring_recorder"),
}
needs_install = pytest.mark.skipif(
    not (REPO_ROOT / "install" / "setup.bash").is_file() or "install" not in os.environ.get("PYTHONPATH", ""),
    reason="needs `make build` and `source install/setup.bash` (make test does both)")


@needs_install
@pytest.mark.parametrize("exe", EXECUTABLES)
def test_installed(exe):
    path = LIB / exe
    assert path.is_file(), f"{path} missing: is the console_script in setup.py?"
    assert path.stat().st_mode & stat.S_IXUSR


@pytest.mark.slow   # node processes over DDS
@needs_install
@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM], ids=["SIGINT", "SIGTERM"])
@pytest.mark.parametrize("exe", EXECUTABLES)
def test_runs_and_exits_cleanly_on_signal(exe, sig, tmp_path):
    output = tmp_path / "run.mcap"
    with start([str(LIB / exe), "--ros-args", "-p", "real_time_factor:=2.0", "-p", f"output:={output}"]) as proc, \
            Probe() as probe:
        for node in EXECUTABLES[exe]:
            probe.responding(node, timeout=60)
        assert proc.running(), proc.output()
        rc, seconds = stop(proc, sig)
        assert rc == 0, proc.output()
        assert seconds < 2.0, f"{exe} took {seconds:.2f} s to exit on {sig.name}"
        assert "Traceback" not in proc.output()
        log = proc.output()
    if "drillstring_recorder" in EXECUTABLES[exe]:
        assert_complete_recording(output, log)


def assert_complete_recording(path: Path, log: str = "") -> set:
    """The file has its footer (summary and index written at the signal); returns its topics."""
    report = ReadReport()
    topics = {m.topic for m in read_messages(path, report)}
    assert report.complete and not report.problems, f"{report.problems}\n{log[-3000:]}"
    assert report.profile == "ros2"
    return topics


def wait_until_recorded(probe: Probe, proc, messages: int = 100, timeout: float = 60.0) -> None:
    """Until the recorder's /diagnostics report ``messages`` written."""
    statuses = probe.collect(interface.DIAGNOSTICS, DiagnosticArray, 100)

    def written():
        return any(int({kv.key: kv.value for kv in s.values}.get("messages", 0)) >= messages
                   for a in list(statuses) for s in a.status if s.name == "drillstring_recorder: recording")
    assert probe.wait_for(written, timeout, proc), "the recorder wrote nothing"


@pytest.mark.slow   # node processes over DDS
@needs_install
def test_bringup_records_by_default_and_not_with_record_false(tmp_path):
    """As `ros2 run drillstring_vibration bringup` in a fresh directory: runs/<start>.mcap,
    complete after SIGINT; with `-p record:=false` no recorder node and no file."""
    for name, args in (("default", []), ("off", ["-p", "record:=false"])):
        cwd = tmp_path / name
        cwd.mkdir()
        with start([str(LIB / "bringup"), "--ros-args", "-p", "real_time_factor:=2.0", *args], cwd=cwd) as proc, Probe() as probe:
            probe.parameters("drillstring_sim", timeout=60)
            probe.parameters("drillstring_analysis", timeout=60)
            if name == "default":
                wait_until_recorded(probe, proc)
            else:
                time.sleep(1.0)
                assert "drillstring_recorder" not in probe.node.get_node_names()
            rc, seconds = stop(proc, signal.SIGINT)
            assert rc == 0 and seconds < 2.0, proc.output()
        files = list(cwd.rglob("*.mcap"))
        if name == "default":
            assert [f.parent.name for f in files] == ["runs"], files
            topics = assert_complete_recording(files[0])
            assert {interface.MODEL, interface.MODAL_STATE, interface.CLOCK, interface.DIAGNOSTICS} <= topics
        else:
            assert files == [] and not (cwd / "runs").exists()


@needs_install
def test_launch_file_and_config_installed():
    share = PREFIX / "share" / PACKAGE
    assert (share / "launch" / "drillstring.launch.py").is_file()
    assert (share / "config" / "drillstring.yaml").read_text() == (REPO_ROOT / "config" / "drillstring.yaml").read_text()


@pytest.mark.skipif(importlib.util.find_spec("launch_ros") is None,
                    reason="launch_ros is not importable (no system ROS 2; not on PyPI)")
def test_launch_description():
    from launch_ros.actions import Node
    spec = importlib.util.spec_from_file_location("drillstring_launch", REPO_ROOT / "launch" / "drillstring.launch.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    nodes = [e for e in module.generate_launch_description().entities if isinstance(e, Node)]
    assert sorted(n.node_executable for n in nodes) == ["analysis_node", "mcap_recorder", "sim_node"]


def _yaml_parameters():
    declared = yaml.safe_load((REPO_ROOT / "config" / "drillstring.yaml").read_text())
    return {node: entry["ros__parameters"] for node, entry in declared.items()}


def test_every_parameter_in_yaml_at_its_default():
    from drillstring_analysis.ros import recorder_node
    from drillstring_analysis.ros.analysis_parameters import analysis_specs
    from drillstring_sim.ros.sim_parameters import sim_specs
    values = _yaml_parameters()
    recorder_specs = {spec.name: spec for spec in recorder_node.PARAMETERS}
    for node, specs in (("drillstring_sim", sim_specs()), ("drillstring_analysis", analysis_specs()),
                        (recorder_node.NODE_NAME, recorder_specs)):
        extra = {"topics"} if node == recorder_node.NODE_NAME else set()   # a string array, unset
        assert set(values[node]) == set(specs) | extra, node
        for name, spec in specs.items():
            got = values[node][name]
            assert got == spec.default and type(got) is type(spec.default), f"{node}.{name}"
    assert values[recorder_node.NODE_NAME]["topics"] == []


#: Parameters rclpy itself declares on every node.
RCLPY_OWN = {"use_sim_time", "start_type_description_service"}


@pytest.mark.slow   # node processes over DDS
def test_bringup_takes_the_params_file_and_declares_exactly_its_parameters():
    """The running nodes' parameter lists (as `ros2 param list` gets them) equal the file's,
    and a value from the file reaches the node."""
    path = REPO_ROOT / "config" / "drillstring.yaml"
    text = path.read_text().replace("    rpm: 45.0", "    rpm: 50")    # an integer, as YAML parses 50
    output = Path(tempfile.mkdtemp()) / "run.mcap"
    text = text.replace("    output: ''", f"    output: '{output}'")
    with tempfile.NamedTemporaryFile("w", suffix=".yaml", delete=False) as handle:
        handle.write(text)
    try:
        with start(["-m", "drillstring_analysis.ros.bringup", "--ros-args", "--params-file", handle.name]) as proc, \
                Probe() as probe:
            for node, values in _yaml_parameters().items():
                client = probe.parameters(node, timeout=60)
                future = client.list_parameters()
                assert probe.wait_for(future.done, 30, proc), f"list_parameters of {node} unanswered"
                assert set(future.result().result.names) - RCLPY_OWN == set(values), node
            assert probe.get("drillstring_sim", ["rpm"]) == [50.0]
            assert probe.get("drillstring_recorder", ["output"]) == [str(output)]
    finally:
        os.unlink(handle.name)
    assert output.is_file()
    output.unlink()
    output.parent.rmdir()
