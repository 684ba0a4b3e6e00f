"""The engine's embedded cluster: low-priority workers, and an abandon from another thread
while the cluster starts (the analysis node's advice stopped by a signal)."""
from __future__ import annotations

import os
import threading
import time

import pytest

from drillstring_analysis.studies.engine import Engine, EngineAbandoned

#: Every test here starts a Dask LocalCluster (worker processes): the full tier.
pytestmark = pytest.mark.slow


def _priority(_=None):
    return os.nice(0), os.sched_getscheduler(0)


def test_embedded_workers_run_at_the_requested_niceness():
    """19: nice 19 and SCHED_IDLE (Linux), in every worker and in the tasks themselves."""
    idle = getattr(os, "SCHED_IDLE", os.SCHED_OTHER)
    with Engine(workers=2, niceness=19) as engine:
        engine.start()
        assert sorted(engine.client.run(_priority).values()) == [(19, idle)] * 2
        assert engine.map(_priority, [0, 0, 0]) == [(19, idle)] * 3
    with Engine(workers=1, niceness=5) as engine:
        assert engine.map(_priority, [0]) == [(min(19, os.nice(0) + 5), os.SCHED_OTHER)]
    with Engine(workers=1) as engine:
        engine.start()
        assert list(engine.client.run(os.nice, 0).values()) == [os.nice(0)]   # default: inherited


def test_niceness_out_of_range_is_refused_naming_the_field():
    with pytest.raises(ValueError, match="niceness"):
        Engine(workers=1, niceness=20)


@pytest.mark.parametrize("delay_s", [0.0, 0.3, 1.5])
def test_abandon_from_another_thread_while_the_cluster_starts(delay_s):
    """abandon() returns at once (< 1 s), start() raises EngineAbandoned, and no worker
    process outlives it: at 0 s the cluster object does not exist yet, at 0.3 s its scheduler
    starts, at 1.5 s its worker processes are being spawned."""
    engine = Engine(workers=2)
    raised: list[BaseException] = []

    def run():
        try:
            engine.start()
        except BaseException as err:   # noqa: BLE001 - the test looks at what it was
            raised.append(err)

    thread = threading.Thread(target=run, daemon=True)
    thread.start()
    time.sleep(delay_s)
    t0 = time.perf_counter()
    engine.abandon()
    took = time.perf_counter() - t0
    thread.join(10.0)
    assert took < 1.0
    assert not thread.is_alive(), "start() did not end"
    assert [type(err) for err in raised] in ([EngineAbandoned], []), raised   # [] if start() had finished
    if delay_s < 1.0:        # two worker processes take over a second to spawn: start() was cut short
        assert raised
    assert engine.client is None and engine.cluster is None
    deadline = time.monotonic() + 2.0
    while _spawned_children() and time.monotonic() < deadline:
        time.sleep(0.05)
    assert not _spawned_children()
    with pytest.raises(EngineAbandoned):
        engine.start()                      # an abandoned engine stays stopped


def _spawned_children() -> set[int]:
    """Live child processes of this one started by multiprocessing's spawn (dask workers)."""
    found = set()
    for task in os.listdir(f"/proc/{os.getpid()}/task"):
        try:
            with open(f"/proc/{os.getpid()}/task/{task}/children") as handle:
                kids = [int(p) for p in handle.read().split()]
        except OSError:
            continue
        for pid in kids:
            try:
                with open(f"/proc/{pid}/cmdline", "rb") as handle:
                    spawned = b"spawn_main" in handle.read()
                with open(f"/proc/{pid}/stat") as handle:
                    zombie = handle.read().rsplit(")", 1)[1].split()[0] == "Z"
            except OSError:
                continue
            if spawned and not zombie:
                found.add(pid)
    return found
