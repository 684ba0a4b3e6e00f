"""Session-wide test environment for drillstring_vibration.

Runs at import time (before any test module is imported, so before rclpy is loaded):

* ROS_DOMAIN_ID: a fresh random domain for every test session, so concurrent or
  leftover nodes never talk to the tests.  To pin one explicitly, set
  DRILLSTRING_TEST_DOMAIN_ID (e.g. ``DRILLSTRING_TEST_DOMAIN_ID=42 make test``).  Under
  pytest-xdist every worker process is a session of its own: worker gwN takes the
  controller's domain + 1 + N (wrapped into 1..100), so no two workers share one.
* DDS stays on this machine: RMW_IMPLEMENTATION=rmw_fastrtps_cpp and the Fast DDS
  profile variables point at config/fastdds_loopback.xml (unless the caller chose
  another profile via DRILLSTRING_DDS_PROFILE, as tools/env.sh does).
* AMENT_PREFIX_PATH contains sys.prefix (where the ROS wheels put share/ament_index).
* The repository root is on sys.path, so ``import drillstring_sim`` works without
  an install.

Child processes started by tests inherit all of this through os.environ.
"""
import os
import random
import sys
from pathlib import Path


REPO_ROOT = Path(__file__).resolve().parent.parent
LOOPBACK_PROFILE = REPO_ROOT / 'config' / 'fastdds_loopback.xml'

#: Domain ids the test sessions draw from.
DOMAIN_IDS = range(1, 101)


def _fresh_domain_id(avoid):
    rng = random.SystemRandom()
    while True:
        candidate = rng.choice(DOMAIN_IDS)
        if str(candidate) != avoid:
            return candidate


def _worker_domain_id(controller: int, worker: str) -> int:
    """The domain of xdist worker ``gwN``: the next ones after the controller's, wrapped."""
    offset = 1 + int(worker.removeprefix('gw'))
    return DOMAIN_IDS.start + (controller - DOMAIN_IDS.start + offset) % len(DOMAIN_IDS)


def _session_domain_id(env) -> int:
    explicit = env.get('DRILLSTRING_TEST_DOMAIN_ID', '').strip()
    worker = env.get('PYTEST_XDIST_WORKER')
    controller = env.get('DRILLSTRING_TEST_CONTROLLER_DOMAIN_ID')
    if worker and controller:   # the controller's conftest already chose (or pinned) it
        return _worker_domain_id(int(controller), worker)
    domain = int(explicit) if explicit else _fresh_domain_id(avoid=env.get('ROS_DOMAIN_ID'))
    env['DRILLSTRING_TEST_CONTROLLER_DOMAIN_ID'] = str(domain)
    return domain


def _setup_environment():
    env = os.environ

    env['ROS_DOMAIN_ID'] = str(_session_domain_id(env))

    env['RMW_IMPLEMENTATION'] = 'rmw_fastrtps_cpp'

    profile = env.get('DRILLSTRING_DDS_PROFILE')
    if profile is None:  # not opted out / not overridden: loopback only
        profile = str(LOOPBACK_PROFILE)
    if profile:
        env['FASTRTPS_DEFAULT_PROFILES_FILE'] = profile
        env['FASTDDS_DEFAULT_PROFILES_FILE'] = profile
    if profile == str(LOOPBACK_PROFILE):
        # See tools/env.sh: the localhost-only switches make rmw_fastrtps_cpp replace
        # the profile's loopback transport and bind 0.0.0.0 / other interfaces.
        env.pop('ROS_LOCALHOST_ONLY', None)
        env['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'SYSTEM_DEFAULT'

    prefixes = [p for p in env.get('AMENT_PREFIX_PATH', '').split(os.pathsep) if p]
    if sys.prefix not in prefixes:
        env['AMENT_PREFIX_PATH'] = os.pathsep.join([sys.prefix] + prefixes)

    root = str(REPO_ROOT)
    if root not in sys.path:
        sys.path.insert(0, root)


_setup_environment()


def pytest_report_header(config):
    return (f"drillstring: ROS_DOMAIN_ID={os.environ['ROS_DOMAIN_ID']} "
            f"RMW={os.environ['RMW_IMPLEMENTATION']} "
            f"profile={os.environ.get('FASTDDS_DEFAULT_PROFILES_FILE', '<Fast DDS defaults>')}")



# --- without ROS 2 (e.g. a system Python beside a ROS install not sourced) -----------------
# Modules that need ROS 2 are skipped as a whole, with the module named; the library tests run.
ROS_PACKAGES = frozenset({
    'rclpy', 'rcl_interfaces', 'builtin_interfaces', 'std_msgs', 'sensor_msgs', 'geometry_msgs',
    'diagnostic_msgs', 'std_srvs', 'rosgraph_msgs', 'rosidl_runtime_py', 'rosidl_parser', 'rpyutils',
    'ament_index_python',
})


class _SkipWithoutRos:
    """A meta-path finder that turns an import of a ROS 2 package into a skip of the test."""

    def find_spec(self, name, path=None, target=None):
        if name.partition('.')[0] in ROS_PACKAGES:
            import pytest
            pytest.skip(f"needs ROS 2 ({name} is not importable here)", allow_module_level=True)
        return None


def _ros_importable() -> bool:
    import importlib.util
    return importlib.util.find_spec('rclpy') is not None


if not _ros_importable():
    sys.meta_path.insert(0, _SkipWithoutRos())


# --- the default model, built once per session ------------------------------------------------
import pytest  # noqa: E402  (after the environment is set up)


@pytest.fixture(scope="session")
def cfg():
    """The default configuration (thesis Table 3.1)."""
    from drillstring_sim.model.config import ModelConfig
    return ModelConfig()


@pytest.fixture(scope="session")
def system(cfg):
    """The default model's modal system."""
    from drillstring_sim.dynamics.modal_system import ModalSystem
    return ModalSystem.from_config(cfg)
