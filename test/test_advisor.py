"""The rpm advisor: bands from the sweep engine's points, operator text, cancellation.

Small settings (100 settling revolutions, 40 intervals; see test_sweep.py): 44 rpm is period-1
with lambda_max < 0 and 56 rpm chaotic there.
"""
import json
import os
import threading
import time
from pathlib import Path

import pytest

from drillstring_sim.model.config import ModelConfig

from drillstring_analysis.drillstring.operating_point import AnalysisSettings
from drillstring_analysis.studies import advisor
from drillstring_analysis.studies.engine import Engine, config_hash
from drillstring_analysis.studies.cache import PointCache

SMALL = AnalysisSettings(settle_revolutions=100, intervals=40, poincare_revolutions=40)


def test_bands_are_the_runs_of_periodic_points():
    rpms = (40.0, 40.5, 41.0, 41.5, 42.0, 42.5)
    assert advisor.periodic_bands(rpms, [True, True, False, True, False, True]) == [
        (40.0, 40.5), (41.5, 41.5), (42.5, 42.5)]
    assert advisor.periodic_bands(rpms, [False] * 6) == []
    assert advisor.periodic_bands(rpms, [True] * 6) == [(40.0, 42.5)]
    assert advisor.is_periodic(-0.1, "period-1") and not advisor.is_periodic(-0.1, "chaotic")
    assert not advisor.is_periodic(0.2, "period-1") and not advisor.is_periodic(float("nan"), "period-1")


def test_scan_grid_and_operator_text():
    assert advisor.advice_rpms(55.0) == tuple(40.0 + 0.5 * i for i in range(61))
    assert advisor.advice_rpms(10.2, 15.0, 0.5)[0] == 0.5            # never rpm <= 0
    advice = advisor.RpmAdvice(55.0, [(40.0, 49.5), (61.0, 63.0), (68.0, 70.0)],
                               [{"rpm": 40.0}, {"rpm": 70.0}])
    assert advice.text() == "<= 49.5, 61.0-63.0, >= 68.0"
    assert advisor.RpmAdvice(55.0, [], [{"rpm": 40.0}, {"rpm": 70.0}]).text() == "none"


@pytest.mark.slow   # a Dask cluster / worker process
def test_advice_from_the_engine(tmp_path):
    cfg = ModelConfig()
    with Engine(workers=0) as engine:
        advice = advisor.advise_rpm(cfg, 50.0, engine, SMALL, half_width=6.0, step=2.0,
                                    cache=PointCache(tmp_path))
    lam = {p["rpm"]: p["max_lyapunov"] for p in advice.points}
    assert list(lam) == [44.0, 46.0, 48.0, 50.0, 52.0, 54.0, 56.0]
    assert lam[44.0] < 0 < lam[56.0]
    periodic = [advisor.is_periodic(p["max_lyapunov"], p["regime"]) for p in advice.points]
    assert advice.bands == advisor.periodic_bands(list(lam), periodic) and advice.bands[0][0] == 44.0
    data = advice.to_dict()
    assert data["safe_rpm_bands"] == advice.text() and data["safe_rpm_bands"].startswith("<= ")
    assert len(data["config_hash"]) == 16 and data["computed_at"] > 0
    with Engine(workers=0) as engine:   # the same request again comes from the cache
        again = advisor.advise_rpm(cfg, 50.0, engine, SMALL, half_width=6.0, step=2.0, cache=PointCache(tmp_path))
    assert again.points == advice.points and again.wall_time_s < advice.wall_time_s


@pytest.mark.slow   # a Dask cluster / worker process
def test_a_set_cancel_event_stops_the_advice(tmp_path):
    cancel = threading.Event()
    timer = threading.Timer(0.3, cancel.set)
    timer.start()
    cache = PointCache(tmp_path)
    with Engine(workers=0) as engine, pytest.raises(advisor.AdviceCancelled):
        advisor.advise_rpm(ModelConfig(), 50.0, engine, SMALL, half_width=15.0, step=0.5, cache=cache,
                           cancel=cancel)
    timer.join()
    assert len(list(tmp_path.glob("*/*.npz"))) < 61       # stopped before the scan was done
    with pytest.raises(advisor.AdviceCancelled):           # already set: nothing runs
        advisor.advise_rpm(ModelConfig(), 50.0, Engine(workers=0), SMALL, cancel=cancel)


def _wait(condition, timeout_s):
    deadline = time.monotonic() + timeout_s
    while not condition() and time.monotonic() < deadline:
        time.sleep(0.02)
    return condition()


@pytest.mark.slow   # a Dask cluster / worker process
def test_the_worker_supersedes_a_running_advice_and_publishes_only_the_newest():
    old, new = ModelConfig(), ModelConfig(friction_coefficient=0.1)
    worker = advisor.AdviceWorker(lambda: Engine(workers=0), SMALL, half_width=3.0, step=1.0)
    try:
        assert worker.text() == "waiting for the model" and worker.poll() is None
        assert not worker.update(None, 50.0) and not worker.update(old, None)
        assert worker.update(old, 50.0)
        assert not worker.update(old, 52.5)             # inside the last scan (47..53): nothing new
        assert _wait(lambda: worker.running == old, 30)
        assert worker.update(new, 50.0)                 # a newer model cancels the running advice
        assert _wait(lambda: not worker.busy, 120)
        advice = worker.poll()
        assert advice is not None and advice.config_hash == config_hash(new) and worker.cancelled == 1
        assert [p["rpm"] for p in advice.points] == [47.0, 48.0, 49.0, 50.0, 51.0, 52.0, 53.0]
        assert worker.poll() is None and worker.latest is advice and worker.text() == advice.text()
        data = json.loads(advice.to_json())
        assert data["config_hash"] == config_hash(new) and data["safe_rpm_bands"] == advice.text()
        assert worker.update(new, 60.0)                 # the rpm left the scan: advise again
    finally:
        worker.close()
    assert not worker._thread.is_alive()


def _descendants(pid: int) -> set[int]:
    found, todo = set(), [pid]
    while todo:
        for task in Path(f"/proc/{todo.pop()}/task").glob("*"):
            try:
                new = {int(c) for c in (task / "children").read_text().split()} - found
            except OSError:
                continue
            found |= new
            todo.extend(new)
    return found


@pytest.mark.slow   # a Dask cluster / worker process
def test_the_advice_process_gives_the_in_process_numbers_and_dies_with_its_cluster_on_close():
    """The node's advisor: worker, client and a one-worker LocalCluster in a child process of its own
    session.  A newer model supersedes the first request; the advice equals a serial in-process
    run bit for bit; close() kills the child's whole process group at once."""
    old, new = ModelConfig(), ModelConfig(friction_coefficient=0.1)
    proc = advisor.AdviceProcess(advisor.AdviceProcessSettings(workers=1, settings=SMALL, half_width=1.0, step=1.0))
    try:
        assert proc.text() == "waiting for the model" and proc.poll() is None
        assert proc.update(old, 45.0) and proc.busy and proc.text() == "computing"
        assert proc.update(new, 45.0)
        advice = None

        def finished():
            nonlocal advice
            advice = advice or proc.poll()
            return advice is not None and not proc.busy
        assert _wait(finished, 120), proc.error
        assert os.getpgid(proc.pid) == proc.pid                       # its own process group
        group = {proc.pid} | _descendants(proc.pid)
        assert len(group) >= 2                                        # + the worker its nanny started
    finally:
        proc.close()
    with Engine(workers=0) as engine:
        serial = advisor.advise_rpm(new, 45.0, engine, SMALL, half_width=1.0, step=1.0)
    assert advice.config_hash == config_hash(new) and advice.points == serial.points
    assert advice.bands == serial.bands and proc.text() == serial.text()
    assert _wait(lambda: not any(Path(f"/proc/{p}").exists() and "Z" not in _state(p) for p in group), 1.0), \
        {p: _state(p) for p in group}


def _state(pid: int) -> str:
    """The process state letter from /proc (``""`` once it is gone)."""
    try:
        return Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0]
    except (OSError, IndexError):
        return ""
