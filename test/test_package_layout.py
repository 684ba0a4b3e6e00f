"""Packaging / infrastructure checks for the drillstring_vibration ament_python package.

The install-tree tests need `make build` (make test does it first); run outside
`make test` without an install/ tree they are skipped with a reason.
"""
import ipaddress
import os
import re
import shutil
import stat
import subprocess
import sys
import textwrap
import time
import xml.etree.ElementTree as ET
from pathlib import Path

import pytest

REPO_ROOT = Path(__file__).resolve().parent.parent
PACKAGE = 'drillstring_vibration'
INSTALL = REPO_ROOT / 'install'
PKG_PREFIX = INSTALL / PACKAGE
EXECUTABLES = ('modes', 'simulate', 'lyapunov', 'bifurcation', 'sweep', 'reproduce')
EXEC_DEPENDS = ('rclpy', 'std_msgs', 'sensor_msgs', 'geometry_msgs', 'diagnostic_msgs',
                'rosgraph_msgs', 'python3-numpy', 'python3-scipy')
PROFILE = REPO_ROOT / 'config' / 'fastdds_loopback.xml'

needs_install = pytest.mark.skipif(
    not (INSTALL / 'setup.bash').is_file(),
    reason='install/ is absent: run via `make test` (it runs colcon build first)')


def _in_overlay(command, timeout=60):
    """Run a bash command after `source install/setup.bash`, with this interpreter as $PY."""
    env = dict(os.environ, PY=sys.executable)
    return subprocess.run(
        ['bash', '-c', f'source install/setup.bash && {command}'],
        cwd=REPO_ROOT, env=env, capture_output=True, text=True, timeout=timeout)


# --------------------------------------------------------------------------- package.xml

def test_package_xml_parses_with_catkin_pkg():
    from catkin_pkg.package import parse_package

    pkg = parse_package(str(REPO_ROOT / 'package.xml'))
    pkg.validate()  # raises InvalidPackage, e.g. on an invalid maintainer e-mail
    assert pkg.name == PACKAGE
    assert pkg.version == '0.1.0'
    assert pkg.package_format == 3
    assert pkg.get_build_type() == 'ament_python'
    assert pkg.licenses == ['Apache-2.0']
    assert pkg.maintainers
    for maintainer in pkg.maintainers:
        assert re.fullmatch(r'[^@\s]+@[^@\s]+\.[A-Za-z]{2,}', maintainer.email), maintainer.email
    exec_depends = {dep.name for dep in pkg.exec_depends}
    missing = set(EXEC_DEPENDS) - exec_depends
    assert not missing, f'exec_depend missing from package.xml: {sorted(missing)}'
    assert 'python3-pytest' in {dep.name for dep in pkg.test_depends}


def test_source_packages_importable():
    # conftest.py puts the repo root on sys.path, so this works without an install.
    import drillstring_analysis  # noqa: F401
    import drillstring_sim  # noqa: F401
    assert Path(drillstring_sim.__file__).resolve().parent == REPO_ROOT / 'drillstring_sim'


# --------------------------------------------------------------------------- install tree

@needs_install
@pytest.mark.parametrize('exe', EXECUTABLES)
def test_installed_executable(exe):
    path = PKG_PREFIX / 'lib' / PACKAGE / exe
    assert path.is_file(), f'{path} missing: is the console_script in setup.py?'
    assert path.stat().st_mode & stat.S_IXUSR, f'{path} is not executable'


@needs_install
def test_ament_resource_marker_installed():
    marker = PKG_PREFIX / 'share' / 'ament_index' / 'resource_index' / 'packages' / PACKAGE
    assert marker.is_file()
    share = PKG_PREFIX / 'share' / PACKAGE
    assert (share / 'package.xml').is_file()
    assert (share / 'config' / 'fastdds_loopback.xml').is_file()


@needs_install
def test_get_package_share_directory_after_sourcing_overlay():
    import ament_index_python  # noqa: F401  (a ROS 2 package: without ROS 2 the test skips)
    code = ('from ament_index_python.packages import get_package_share_directory as g; '
            f'print(g("{PACKAGE}"))')
    result = _in_overlay(f'"$PY" -c \'{code}\'')
    assert result.returncode == 0, result.stderr
    share = Path(result.stdout.strip().splitlines()[-1])
    assert share == PKG_PREFIX / 'share' / PACKAGE
    assert (share / 'package.xml').is_file()


@needs_install
def test_modes_executable_help():
    exe = PKG_PREFIX / 'lib' / PACKAGE / 'modes'
    result = _in_overlay(f'"{exe}" --help', timeout=120)
    assert result.returncode == 0, (
        f'`modes --help` exited {result.returncode}\nstdout:\n{result.stdout}\n'
        f'stderr:\n{result.stderr}')


# --------------------------------------------------------------------------- ROS runtime

def test_rclpy_init_shutdown():
    import rclpy
    from rclpy.context import Context

    context = Context()  # private context: does not disturb other tests' default one
    rclpy.init(context=context)
    try:
        node = rclpy.create_node('drillstring_layout_probe', context=context)
        assert node.get_name() == 'drillstring_layout_probe'
        node.destroy_node()
    finally:
        rclpy.shutdown(context=context)


# --------------------------------------------------------------------------- DDS profile

def _local(tag):
    return tag.rsplit('}', 1)[-1]


def test_fastdds_profile_is_loopback_only():
    root = ET.parse(PROFILE).getroot()
    elements = list(root.iter())
    text = PROFILE.read_text()
    assert '127.0.0.1' in text

    participants = [e for e in elements if _local(e.tag) == 'participant']
    assert participants, 'no <participant> profile'
    assert any(p.get('is_default_profile') == 'true' for p in participants)

    builtin = [e.text.strip() for e in elements if _local(e.tag) == 'useBuiltinTransports']
    assert builtin == ['false'], 'builtin transports (all interfaces + SHM) must be off'

    transports = [e for e in elements if _local(e.tag) == 'transport_descriptor']
    assert transports
    for descriptor in transports:
        kind = [c.text.strip() for c in descriptor if _local(c.tag) == 'type']
        if kind and kind[0] in ('UDPv4', 'UDPv6', 'TCPv4', 'TCPv6'):
            allowed = [a.text.strip() for a in descriptor.iter()
                       if _local(a.tag) in ('address', 'interface') and a.text]
            allowed += [a.get('name') for a in descriptor.iter()
                        if _local(a.tag) == 'interface' and a.get('name')]
            assert allowed and set(allowed) <= {'127.0.0.1', 'lo'}, allowed

    for element in elements:
        name = _local(element.tag)
        if 'ulticast' in name and name.endswith('LocatorList'):
            assert len(list(element)) == 0, f'multicast locator present in <{name}>'
        if name == 'address' and element.text:
            try:
                address = ipaddress.ip_address(element.text.strip())
            except ValueError:
                continue
            assert not address.is_multicast, element.text
            assert address.is_loopback, f'non-loopback address {element.text}'

    peers = [e for e in elements if _local(e.tag) == 'initialPeersList']
    assert peers and '127.0.0.1' in ET.tostring(peers[0], encoding='unicode')


# --------------------------------------------------------------------------- two processes

PUBLISHER = textwrap.dedent('''
    import sys, time
    import rclpy
    from std_msgs.msg import String
    rclpy.init()
    node = rclpy.create_node('drillstring_layout_pub')
    pub = node.create_publisher(String, 'drillstring_layout_chatter', 10)
    print('ready', flush=True)
    deadline = time.monotonic() + 60.0
    i = 0
    while time.monotonic() < deadline:
        msg = String()
        msg.data = f'hello {i}'
        pub.publish(msg)
        i += 1
        rclpy.spin_once(node, timeout_sec=0.1)
    node.destroy_node()
    rclpy.shutdown()
''')


def _udp_sockets_by_pid():
    out = subprocess.run(['ss', '-uanp'], capture_output=True, text=True, check=True).stdout
    sockets = {}
    for line in out.splitlines()[1:]:
        fields = line.split()
        if len(fields) < 6:
            continue
        local = fields[3]
        host = local.rsplit(':', 1)[0]
        for pid in re.findall(r'pid=(\d+),', line):
            sockets.setdefault(int(pid), []).append((host, line.strip()))
    return sockets


def test_pubsub_two_processes_over_loopback_profile():
    import rclpy
    from rclpy.context import Context
    from rclpy.executors import SingleThreadedExecutor
    from std_msgs.msg import String

    child = subprocess.Popen([sys.executable, '-c', PUBLISHER], env=dict(os.environ),
                             stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    context = Context()
    rclpy.init(context=context)
    node = rclpy.create_node('drillstring_layout_sub', context=context)
    executor = SingleThreadedExecutor(context=context)
    executor.add_node(node)
    received = []
    node.create_subscription(String, 'drillstring_layout_chatter',
                             lambda msg: received.append(msg.data), 10)
    try:
        ready = child.stdout.readline()  # blocks until the child's rclpy is up
        assert ready.strip() == 'ready', f'publisher failed to start: {child.stderr.read()}'
        deadline = time.monotonic() + 10.0
        while not received and time.monotonic() < deadline:
            executor.spin_once(timeout_sec=0.1)
        assert received, 'no std_msgs/String received within 10 s over the loopback profile'
        assert received[0].startswith('hello ')

        if shutil.which('ss') is None:
            pytest.skip('ss (iproute2) not installed: socket binding not checked '
                        '(message exchange passed)')
        sockets = _udp_sockets_by_pid()
        for pid, who in ((child.pid, 'publisher child'), (os.getpid(), 'pytest subscriber')):
            mine = sockets.get(pid, [])
            assert mine, f'ss shows no UDP socket for the {who} (pid {pid})'
            bad = [line for host, line in mine if host != '127.0.0.1']
            assert not bad, f'{who} has UDP sockets not bound to 127.0.0.1:\n' + '\n'.join(bad)
    finally:
        executor.shutdown()
        node.destroy_node()
        rclpy.shutdown(context=context)
        child.terminate()
        try:
            child.wait(timeout=10)
        except subprocess.TimeoutExpired:
            child.kill()
            child.wait()


# --------------------------------------------------------------------------- public API

@pytest.mark.parametrize('package', ['drillstring_sim', 'drillstring_analysis'])
def test_declared_public_api_resolves(package):
    import importlib

    module = importlib.import_module(package)
    assert module.__all__, f'{package} declares no public API'
    for name in module.__all__:
        assert getattr(module, name).__name__ == name
    with pytest.raises(AttributeError, match='no_such_name'):
        getattr(module, 'no_such_name')
    # an exported name must not shadow a submodule (`from drillstring_sim import simulate`)
    folder = Path(module.__file__).parent
    submodules = {p.stem for p in folder.glob('*.py')} | {p.name for p in folder.glob('*/__init__.py') for p in [p.parent]}
    assert not set(module.__all__) & submodules
