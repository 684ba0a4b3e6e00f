"""Test utilities for real nodes over DDS: executables in subprocesses, a probe node in the test.

* :func:`start` runs an executable (``python -m module`` or an installed path) in a subprocess
  with the session's environment (conftest.py: domain id, loopback profile); its output goes
  to a temporary file that :meth:`Proc.output` reads, so a full pipe never blocks a node.
* :func:`stop` sends a signal and measures the exit status and the time to exit.
* :class:`Probe` is an rclpy node in its own context, spun on a background thread: subscribe
  and collect messages, wait for a condition, call a remote node's parameter services exactly
  as ``ros2 param`` does (``AsyncParameterClient``).

Usage::

    with start(["-m", "drillstring_sim.ros.sim_node", "--ros-args", "-p", "rpm:=50.0"]) as proc, \\
            Probe() as probe:
        states = probe.collect("/drillstring/modal_state", JointState)
        probe.wait_for(lambda: len(states) > 10, 20, proc)
        result = probe.set_parameters("drillstring_sim", [Parameter("rpm", value=55.0)])[0]
"""
from __future__ import annotations

import os
import signal
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path
from typing import Callable, Sequence

import rclpy
from rclpy.context import Context
from rclpy.executors import SingleThreadedExecutor
from rclpy.parameter import Parameter
from rclpy.parameter_client import AsyncParameterClient
from rclpy.qos import QoSProfile

REPO_ROOT = Path(__file__).resolve().parent.parent


class Proc:
    """A started executable; a context manager that ends it if still running: SIGINT, then
    SIGKILL after 5 s (a graceful stop lets a node end its worker processes)."""

    def __init__(self, argv: Sequence[str], env: dict | None = None, cwd: Path = REPO_ROOT):
        self.log = tempfile.NamedTemporaryFile(prefix="node-", suffix=".log", delete=False)
        self.argv = list(argv)
        self.popen = subprocess.Popen(self.argv, cwd=cwd, env=env or dict(os.environ),
                                      stdout=self.log, stderr=subprocess.STDOUT)

    @property
    def pid(self) -> int:
        return self.popen.pid

    def running(self) -> bool:
        return self.popen.poll() is None

    def output(self) -> str:
        self.log.flush()
        return Path(self.log.name).read_text(errors="replace")

    def __enter__(self) -> "Proc":
        return self

    def __exit__(self, *exc) -> None:
        if self.running():
            self.popen.send_signal(signal.SIGINT)
            try:
                self.popen.wait(5)
            except subprocess.TimeoutExpired:
                self.popen.kill()
                self.popen.wait(10)
        self.log.close()
        os.unlink(self.log.name)


def start(args: Sequence[str], env: dict | None = None, cwd: Path = REPO_ROOT) -> Proc:
    """Start ``args`` in ``cwd``: a list beginning with ``-m`` runs this interpreter, else an
    executable."""
    argv = [sys.executable, *args] if args and args[0] == "-m" else list(args)
    return Proc(argv, env, cwd)


def stop(proc: Proc, sig: int = signal.SIGINT, timeout: float = 10.0) -> tuple[int | None, float]:
    """Send ``sig``; return (exit status or None if still running after ``timeout``, seconds)."""
    t0 = time.monotonic()
    proc.popen.send_signal(sig)
    try:
        rc = proc.popen.wait(timeout)
    except subprocess.TimeoutExpired:
        rc = None
    return rc, time.monotonic() - t0


class Probe:
    """An rclpy node in a private context, spun on a thread, for observing and poking nodes."""

    def __init__(self, name: str = "test_probe"):
        self.context = Context()
        rclpy.init(context=self.context, args=[])
        self.node = rclpy.create_node(name, context=self.context)
        self.executor = SingleThreadedExecutor(context=self.context)
        self.executor.add_node(self.node)
        self._thread = threading.Thread(target=self._spin, daemon=True)
        self._thread.start()
        self._clients: dict[str, AsyncParameterClient] = {}

    def _spin(self) -> None:
        try:
            self.executor.spin()
        except Exception:  # noqa: BLE001  shutdown while spinning
            pass

    def __enter__(self) -> "Probe":
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    def close(self) -> None:
        self.executor.shutdown(timeout_sec=1.0)
        self.node.destroy_node()
        rclpy.try_shutdown(context=self.context)
        self._thread.join(2.0)

    # ---------------------------------------------------------------- topics
    def collect(self, topic: str, msg_type, qos: QoSProfile | int = 100,
                stamped: bool = False) -> list:
        """Subscribe; returns the list the messages are appended to (as (receive time, msg)
        pairs when ``stamped``)."""
        received: list = []
        if stamped:
            self.node.create_subscription(
                msg_type, topic, lambda m: received.append((time.monotonic(), m)), qos)
        else:
            self.node.create_subscription(msg_type, topic, received.append, qos)
        return received

    def wait_for(self, condition: Callable[[], bool], timeout: float, proc: Proc | None = None) -> bool:
        """Poll ``condition`` until true or ``timeout`` [s]; fails early if ``proc`` died."""
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            if condition():
                return True
            if proc is not None and not proc.running():
                raise AssertionError(f"process exited ({proc.popen.returncode}):\n{proc.output()}")
            time.sleep(0.05)
        return condition()

    # ---------------------------------------------------------------- parameters (as ros2 param)
    def parameters(self, node_name: str, timeout: float = 20.0) -> AsyncParameterClient:
        """A parameter client of ``node_name`` whose services are up."""
        client = self._clients.get(node_name)
        if client is None:
            client = self._clients[node_name] = AsyncParameterClient(self.node, node_name)
        if not client.wait_for_services(timeout_sec=timeout):
            raise AssertionError(f"parameter services of {node_name} not up after {timeout} s")
        return client

    def responding(self, node_name: str, timeout: float = 60.0) -> None:
        """Until ``node_name`` answers a parameter call: its services are discovered as soon as
        the node exists, but answered only once its constructor has finished and it spins."""
        client = self.parameters(node_name, timeout)
        self._result(client.list_parameters([], 1), timeout)

    def _result(self, future, timeout: float):
        deadline = time.monotonic() + timeout
        while not future.done():
            if time.monotonic() > deadline:
                raise AssertionError("parameter service call timed out")
            time.sleep(0.01)
        return future.result()

    def set_parameters(self, node_name: str, params: Sequence[Parameter], timeout: float = 10.0):
        """One SetParametersResult per parameter (``ros2 param set``)."""
        return self._result(self.parameters(node_name).set_parameters(list(params)), timeout).results

    def set_atomically(self, node_name: str, params: Sequence[Parameter], timeout: float = 10.0):
        """One SetParametersResult for all of them."""
        future = self.parameters(node_name).set_parameters_atomically(list(params))
        return self._result(future, timeout).result

    def get(self, node_name: str, names: Sequence[str], timeout: float = 10.0) -> list:
        """The values of ``names`` (Python values)."""
        values = self._result(self.parameters(node_name).get_parameters(list(names)), timeout).values
        return [Parameter.from_parameter_msg(_msg(n, v)).value for n, v in zip(names, values)]

    def describe(self, node_name: str, names: Sequence[str], timeout: float = 10.0) -> dict:
        """{name: ParameterDescriptor} (``ros2 param describe``)."""
        result = self._result(self.parameters(node_name).describe_parameters(list(names)), timeout)
        return {d.name: d for d in result.descriptors}


def _msg(name, value):
    from rcl_interfaces.msg import Parameter as ParameterMsg
    return ParameterMsg(name=name, value=value)
