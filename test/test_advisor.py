"""The rpm advisor: bands from the sweep engine's points, operator text, cancellation.

Small settings (100 settling revolutions, 40 intervals; see test_sweep.py): 44 rpm is period-1
with lambda_max < 0 and 56 rpm chaotic there.
"""
import json
import math
from dataclasses import replace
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


# --- the (rpm, WOB) advice of the coupled model -------------------------------------------------------
def _scan(free, rpm=30.0, wob_n=150e3, settings=advisor.OperatingAdviceSettings()):
    """An advice over the default scan whose points are free where ``free(rpm, wob_n)``."""
    return advisor.OperatingAdvice(rpm, wob_n, [
        {"rpm": r, "wob_n": w, "regime": "backward whirl" if free(r, w) else "stick-slip", "ssi": 0.0,
         "free": free(r, w), "distance": advisor.move_distance(rpm, wob_n, r, w)}
        for w in settings.wobs(wob_n) for r in settings.rpms(rpm)])


def test_the_operating_point_scan_distance_and_text():
    s = advisor.OperatingAdviceSettings()
    assert s.rpms(30.0) == (10.0, 20.0, 30.0, 40.0, 50.0, 60.0)          # 0 rpm is not a point
    assert s.rpms(33.0) == (13.0, 23.0, 33.0, 43.0, 53.0, 63.0)          # anchored on the current rpm
    assert s.wobs(150e3) == (50e3, 75e3, 100e3, 125e3, 150e3, 175e3, 200e3)
    assert s.wobs(40e3)[0] == 15e3                                        # never below 0
    assert advisor.move_distance(30.0, 150e3, 40.0, 100e3) == pytest.approx(2 ** 0.5)
    # the nearest free point is 40 rpm (1 unit); by WOB alone 75 kN (1.5 units)
    advice = _scan(lambda r, w: r >= 40.0 or w <= 75e3)
    assert advice.text() == "raise rpm to 40 (backward whirl there) or lower WOB to 75 kN (backward whirl there)"
    stable = advisor.OperatingAdvice(30.0, 150e3, [dict(p, regime="stable rotation") if p["free"] else p
                                                   for p in advice.points])
    assert stable.text() == "raise rpm to 40 or lower WOB to 75 kN"      # a whirl is named, stable rotation not
    data = json.loads(advice.to_json())
    assert (data["advised_rpm"], data["advised_wob_n"], data["current_regime"]) == (40.0, 150e3, "stick-slip")
    assert data["kind"] == "operating_point" and data["advice"] == advice.text()
    # a tie (40 rpm and 100 kN are both 1 unit away) goes to the smaller WOB change
    assert _scan(lambda r, w: r >= 40.0 or w <= 100e3).nearest["rpm"] == 40.0
    # only a combined move is free
    assert _scan(lambda r, w: r >= 40.0 and w <= 125e3).text() == \
        "raise rpm to 40 and lower WOB to 125 kN (backward whirl there)"
    assert _scan(lambda r, w: True).text() == "keep 30 rpm, 150 kN: no stick-slip, no chaos (backward whirl here)"
    assert _scan(lambda r, w: False).text() == "no point without stick-slip and chaos near 30 rpm, 150 kN"
    assert advice.without_backward_whirl is None and data["without_backward_whirl"] is None
    # every move whirls backward, 60 rpm at 150 kN (3 units away) does not: named after them
    calm = lambda p: dict(p, regime="stable rotation") if (p["rpm"], p["wob_n"]) == (60.0, 150e3) else p
    mixed = advisor.OperatingAdvice(30.0, 150e3, [calm(p) for p in advice.points])
    assert mixed.nearest["rpm"] == 40.0 and mixed.without_backward_whirl["rpm"] == 60.0
    assert mixed.text() == ("raise rpm to 40 (backward whirl there) or lower WOB to 75 kN (backward whirl there); "
                            "without backward whirl: raise rpm to 60")
    assert json.loads(mixed.to_json())["without_backward_whirl"] == {"rpm": 60.0, "wob_n": 150e3,
                                                                     "regime": "stable rotation"}
    kept = advisor.OperatingAdvice(30.0, 150e3, [calm(p) for p in _scan(lambda r, w: True).points])
    assert kept.text() == ("keep 30 rpm, 150 kN: no stick-slip, no chaos (backward whirl here); "
                           "without backward whirl: raise rpm to 60")
    # one move without backward whirl among the options: nothing added
    forward = advisor.OperatingAdvice(30.0, 150e3, [dict(p, regime="forward whirl") if p["rpm"] == 40.0 else p
                                                    for p in mixed.points])
    assert forward.without_backward_whirl is None and forward.text().endswith("lower WOB to 75 kN (backward whirl there)")
    with pytest.raises(ValueError, match="^wob_step_n"):
        advisor.OperatingAdviceSettings(wob_step_n=0.0)
    with pytest.raises(ValueError, match="^rpm_half_width:"):
        advisor.OperatingAdviceSettings(rpm_half_width=-5.0)


@pytest.mark.slow
@pytest.mark.chaotic
def test_the_coupled_advice_leaves_stick_slip_for_a_point_the_map_calls_free():
    """Field preset at 30 rpm, 150 kN: stick-slip on the coupled map (its boundary at 30 rpm is
    100 kN).  For 3 start-ups (first lateral modal coordinate 0, +-1e-9; the stick-slip is chaotic,
    so only regime words are asserted) the advice -- through the background worker once, which
    picks the (rpm, WOB) advice from torsional_modes > 0 and the WOB from cfg, and asks again for
    any other rpm (the advice is a move from the current point) -- is a point its scan calls free
    of stick-slip and chaos, no free point of the scan is nearer, and the move leaves the
    stick-slip side (a higher rpm or a lower WOB: the region shrinks both ways).  The advised
    point is not classified again in this process: near the boundary the coupled motion is
    chaotic and intermittently sticks, so a run in an engine worker and one here (another BLAS
    thread count) may call it differently (seen under numpy 1.26).  Scan 20..40 rpm x 50..150 kN,
    the quick map's settle and window."""
    from drillstring_analysis.drillstring.stick_slip import STICK_SLIP
    from drillstring_analysis.studies import coupled_map as cm
    cfg = cm.field_config(wob_n=150e3)
    for kick in (0.0, 1e-9, -1e-9):
        scan = advisor.OperatingAdviceSettings(point=replace(cm.QUICK.point, start_kick=kick), rpm_half_width=10.0,
                                               wob_below_n=100e3, wob_above_n=0.0, wob_step_n=50e3)
        if kick == 0.0:
            worker = advisor.AdviceWorker(lambda: Engine(workers=2), coupled=scan)
            try:
                assert worker.update(cfg, 30.0) and not worker.update(cfg, 30.0)   # asked already
                assert _wait(lambda: not worker.busy, 300) and worker.error is None
                advice = worker.poll()
            finally:
                worker.close()
        else:
            with Engine(workers=2) as engine:
                advice = advisor.advise(cfg, 30.0, engine, coupled=scan)
        assert isinstance(advice, advisor.OperatingAdvice) and len(advice.points) == 9
        assert advice.current["regime"] == STICK_SLIP
        best = advice.nearest
        assert best is not None and best["free"]
        assert all(p["distance"] >= best["distance"] for p in advice.points if p["free"])
        assert best["rpm"] > 30.0 or best["wob_n"] < 150e3, (kick, best)
        data = json.loads(advice.to_json())
        assert data["config_hash"] == config_hash(cfg) and data["wob_n"] == 150e3
        moves = (f"raise rpm to {best['rpm']:g}", f"lower WOB to {1e-3 * best['wob_n']:g} kN",
                 f"raise rpm to {best['rpm']:g} and lower WOB to {1e-3 * best['wob_n']:g} kN")
        note = f" ({best['regime']} there)" if best["regime"] in advisor.WHIRLS else ""
        assert data["advice"].split(" or ")[0] in tuple(move + note for move in moves)


def test_a_coupled_model_is_advised_again_on_any_rpm_change_a_lateral_one_outside_its_scan():
    from drillstring_analysis.studies.coupled_map import field_config

    def no_engine():
        raise RuntimeError("no engine in this test")
    worker = advisor.AdviceWorker(no_engine, half_width=3.0, step=1.0)
    try:
        coupled, lateral = field_config(), ModelConfig()
        assert worker.update(coupled, 30.0) and not worker.update(coupled, 30.0)
        assert worker.update(coupled, 31.0)                              # the advice is a move from 30
        assert worker.update(coupled.replace(wob_n=100e3), 31.0)         # a new WOB is a new model
        assert worker.update(lateral, 50.0) and not worker.update(lateral, 52.5)
        assert _wait(lambda: not worker.busy, 10) and "no engine in this test" in worker.error
    finally:
        worker.close()


def test_a_live_rpm_read_back_from_rad_s_is_the_scanned_point(monkeypatch):
    """The analysis reads a coupled model's rpm back from the set speed in rad/s (30 rpm comes
    back as 29.999999999999996): the advice's operating point is still the scanned 30 rpm point,
    at distance 0 (the classification is replaced here: it is what the slow test runs)."""
    from types import SimpleNamespace
    from drillstring_analysis.studies.coupled_map import field_config

    def classified(grid, *args):
        return SimpleNamespace(results={(j, i): SimpleNamespace(regime="stick-slip" if r < 40 else "backward whirl",
                                                                ssi=0.0)
                                        for j in range(len(grid.params[0][1])) for i, r in enumerate(grid.rpms)})

    monkeypatch.setattr(advisor, "_run_advice_grid", classified)
    rpm = 30.0 * 2.0 * math.pi / 60.0 * 60.0 / (2.0 * math.pi)
    assert rpm != 30.0
    advice = advisor.advise_operating_point(field_config(wob_n=150e3), rpm)
    assert advice.rpm == 30.0 and advice.current["regime"] == "stick-slip"
    assert advice.text().split(" or ")[0] == "raise rpm to 40 (backward whirl there)"
