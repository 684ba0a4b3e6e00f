"""The Dask engine, the one continuation and the sweep executable: bit-for-bit results on every
engine, each point of a chain starting from the previous point's final state, a worker killed
mid-sweep, resume / cache invalidation, Ctrl-C, and the --json schema.

Everything runs on 127.0.0.1 with small settings (100 settling revolutions, 40 intervals): at
those the 44 rpm points are period-1 with lambda_max < 0 and the 56 rpm points chaotic from rest
(which value one chaotic orbit takes is not asserted here: test_bifurcation checks the sign
from several starts), so the grids below have one onset line and one line without onset.  The
reference is always a serial run in this process (``Engine(workers=0)``).  The chain tests
replace the point analysis by a stand-in that records where each point started (quick tier).
"""
import json
import os
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pytest

from drillstring_sim.dynamics.modal_system import ModalSystem
from drillstring_sim.model.config import ModelConfig

from drillstring_analysis.drillstring.operating_point import AnalysisSettings
from drillstring_analysis.studies import bifurcation, continuation, sweep
from drillstring_analysis.studies.cache import PointCache
from drillstring_analysis.studies.grid import Grid, run_grid
from drillstring_analysis.studies.engine import Engine, PointTask, analyse_task

SMALL = AnalysisSettings(settle_revolutions=100, intervals=40, poincare_revolutions=40,
                         spectrum_revolutions=10, spectrum_rate_hz=10.0)
SMALL_ARGS = ["--settle-revolutions", "100", "--intervals", "40", "--poincare-revolutions", "40",
              "--spectrum-revolutions", "10", "--spectrum-rate", "10"]
REPO_ROOT = Path(__file__).resolve().parents[1]
GRID = Grid(ModelConfig(), (44.0, 52.0, 56.0), (("friction_coefficient", (0.1, 0.3)),), SMALL)


def assert_same_points(a, b):
    """Two {id: PointResult} maps are equal bit for bit (everything but the wall time): exact by
    construction, the same strict-IEEE kernels on the same inputs on one host, whichever process."""
    assert a.keys() == b.keys()
    for k in a:
        for name in ("exponents", "history_t", "history", "orthonormality_error", "poincare", "final_state"):
            assert np.array_equal(getattr(a[k], name), getattr(b[k], name)), (k, name)
        assert (a[k].regime, a[k].period, a[k].spectrum) == (b[k].regime, b[k].period, b[k].spectrum)
        assert a[k].contact_fraction == b[k].contact_fraction


@pytest.fixture(scope="module")
def serial_grid():
    with Engine(workers=0) as engine:
        return run_grid(GRID, engine)


# --- engines -------------------------------------------------------------------------------------------
def _listening_addresses():
    """TCP listening addresses of this process and its children (scheduler, nannies, workers)."""
    import psutil
    procs = [psutil.Process()] + psutil.Process().children(recursive=True)
    return {c.laddr.ip for p in procs for c in p.net_connections(kind="tcp") if c.status == psutil.CONN_LISTEN}


@pytest.mark.slow   # sweeps of real points / worker processes
def test_local_cluster_equals_serial_bit_for_bit(serial_grid):
    import urllib.error
    import urllib.request
    with Engine(workers=2) as engine:
        assert engine.worker_count() == 2
        assert engine.cluster.scheduler_address.startswith("tcp://127.0.0.1:")
        assert _listening_addresses() == {"127.0.0.1"}
        with pytest.raises(urllib.error.HTTPError, match="404"):   # no dashboard
            urllib.request.urlopen(f"http://127.0.0.1:{engine.cluster.scheduler.http_server.port}/status")
        parallel = run_grid(GRID, engine)
    assert parallel.complete and not parallel.errors
    assert_same_points(parallel.results, serial_grid.results)


@pytest.mark.slow   # sweeps of real points / worker processes
def test_continuation_on_a_local_cluster_equals_the_serial_engine():
    """The chains' successors are submitted from the cluster's results as they arrive."""
    grid = Grid(ModelConfig(), (44.0, 52.0, 56.0), (("clearance", (0.0254, 0.0508)),), SMALL, "up")
    with Engine(workers=0) as engine:
        serial = run_grid(grid, engine)
    with Engine(workers=2) as engine:
        parallel = run_grid(grid, engine)
    assert parallel.complete and not parallel.errors
    assert_same_points(parallel.results, serial.results)


# --- the one continuation, on a stand-in for the point analysis (quick) --------------------------------
STATE_SIZE = ModalSystem.from_config(ModelConfig()).state_size


@pytest.fixture
def recorded_starts(monkeypatch):
    """Replace the point analysis by one that records (rpm, clearance, start state) and ends in
    a state that names its point: rpm in every entry, plus one entry past the modal state that
    a continuation must cut off."""
    seen = []

    def analyse(task):
        seen.append((task.rpm, task.cfg.clearance, None if task.start_z is None else task.start_z.copy()))
        return SimpleNamespace(rpm=task.rpm, final_state=np.r_[np.full(STATE_SIZE, task.rpm), -1.0])
    monkeypatch.setattr(continuation, "analyse_task", analyse)
    return seen


def _starts(seen, clearance):
    return [(rpm, None if z is None else float(z[0])) for rpm, c, z in seen if c == clearance]


@pytest.mark.parametrize("start, order", [("up", (44.0, 52.0, 56.0)), ("down", (56.0, 52.0, 44.0))])
def test_each_point_of_a_grid_line_starts_from_the_previous_points_final_state(recorded_starts, start, order):
    grid = Grid(ModelConfig(), (52.0, 44.0, 56.0), (("clearance", (0.0254, 0.0508)),), SMALL, start)
    with Engine(workers=0) as engine:
        result = run_grid(grid, engine)
    assert result.complete and not result.errors
    for clearance in (0.0254, 0.0508):   # one chain per line, along rpm
        assert _starts(recorded_starts, clearance) == [(order[0], None), (order[1], order[0]), (order[2], order[1])]
    assert all(z is None or z.shape == (STATE_SIZE,) for _, _, z in recorded_starts)


def test_independent_points_start_from_rest(recorded_starts):
    with Engine(workers=0) as engine:
        run_grid(Grid(ModelConfig(), (44.0, 52.0), (), SMALL), engine)
    assert [(rpm, z) for rpm, _, z in recorded_starts] == [(44.0, None), (52.0, None)]


def test_a_chain_continues_from_a_cached_point_without_recomputing_it(recorded_starts):
    class MemoryCache:
        def __init__(self):
            self.points = {}

        def load(self, key):
            return self.points.get(key)

        def store(self, key, point):
            self.points[key] = point

    cache = MemoryCache()
    with Engine(workers=0) as engine:
        run_grid(Grid(ModelConfig(), (44.0, 52.0), (), SMALL, "up"), engine, cache)
        recorded_starts.clear()
        full = run_grid(Grid(ModelConfig(), (44.0, 52.0, 56.0), (), SMALL, "up"), engine, cache)
    assert full.cached == {(0, 0), (0, 1)} and full.complete
    assert _starts(recorded_starts, ModelConfig().clearance) == [(56.0, 52.0)]


def test_a_bifurcation_continuation_is_one_chain_in_value_order(recorded_starts):
    spec = bifurcation.SweepSpec(ModelConfig(), "clearance", (0.0508, 0.0254), rpm=50.0, settings=SMALL,
                                 start="up")
    result = bifurcation.run_sweep(spec)
    assert [p.rpm for p in result.points] == [50.0, 50.0]
    starts = [(c, None if z is None else float(z[0])) for _, c, z in recorded_starts]
    assert starts == [(0.0254, None), (0.0508, 50.0)]


@pytest.mark.slow   # sweeps of real points / worker processes
def test_bifurcation_independent_sweep_runs_on_the_engine(serial_grid):
    spec = bifurcation.SweepSpec(ModelConfig(friction_coefficient=0.1), "rpm", GRID.rpms, settings=SMALL)
    on_engine = bifurcation.run_sweep(spec, workers=2)
    assert_same_points(dict(enumerate(on_engine.points)), {i: serial_grid.results[(0, i)] for i in range(3)})


def _free_port():
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


@pytest.fixture
def external_cluster():
    """`dask scheduler` and two `dask worker` processes (no nanny, so a kill is final), all on
    127.0.0.1 without dashboards."""
    port = _free_port()
    address = f"tcp://127.0.0.1:{port}"
    env = {**os.environ, "PYTHONPATH": os.pathsep.join([str(REPO_ROOT), os.environ.get("PYTHONPATH", "")])}
    dask = os.path.join(os.path.dirname(sys.executable), "dask")   # the venv's dask command
    procs = [subprocess.Popen([dask, "scheduler", "--host", "127.0.0.1", "--port", str(port), "--no-dashboard"],
                              env=env, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)]
    try:
        for _ in range(2):
            procs.append(subprocess.Popen(
                [dask, "worker", address, "--host", "127.0.0.1", "--nthreads", "1", "--no-nanny",
                 "--no-dashboard", "--death-timeout", "60"],
                env=env, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL))
        yield address, procs[1:]
    finally:
        for p in reversed(procs):   # workers first: without a scheduler they would wait for it
            p.terminate()
            try:
                p.wait(timeout=10)
            except subprocess.TimeoutExpired:
                p.kill()
                p.wait()


def _engine_on(address) -> Engine:
    engine = Engine(scheduler=address)
    engine.start()
    engine.client.wait_for_workers(2, timeout=60)
    return engine


@pytest.mark.slow   # sweeps of real points / worker processes
def test_separate_scheduler_and_two_workers_equal_serial(external_cluster, serial_grid):
    address, _ = external_cluster
    with _engine_on(address) as engine:
        assert engine.worker_count() == 2
        assert all(w.startswith("tcp://127.0.0.1:") for w in engine.client.scheduler_info()["workers"])
        result = run_grid(GRID, engine)
    assert_same_points(result.results, serial_grid.results)


@pytest.mark.slow   # sweeps of real points / worker processes
def test_bifurcation_cli_on_a_separate_scheduler_equals_its_serial_run(external_cluster, capsys):
    """`bifurcation --scheduler` runs the same points through the same engine: the JSON summary
    equals the serial run's (--workers 1, in this process) but for the wall time."""
    from drillstring_analysis.cli import bifurcation as bifurcation_cli
    address, _ = external_cluster
    argv = ["--rpm", "44,56", *SMALL_ARGS[:6], "--json", "--quiet"]   # (bifurcation keeps no spectrum)
    summaries = []
    for extra in (["--workers", "1"], ["--scheduler", address]):
        assert bifurcation_cli.main([*argv, *extra]) == 0
        summary = json.loads(capsys.readouterr().out)
        summary.pop("wall_time_s")
        summaries.append(summary)
    assert summaries[1] == summaries[0]
    # 44 rpm is periodic (a stable orbit: any machine); the 56 rpm sign from several starts is
    # test_bifurcation's test_small_sweep_signs_and_onset.
    assert summaries[0]["points"][0]["regime"] != "chaotic"


@pytest.mark.slow   # sweeps of real points / worker processes
def test_a_worker_killed_mid_sweep_loses_no_point(external_cluster, serial_grid):
    address, workers = external_cluster
    killed = []

    def kill_first_worker(result, pid, point):
        if not killed:
            workers[0].send_signal(signal.SIGKILL)
            workers[0].wait(timeout=10)
            killed.append(len(result.results))

    with _engine_on(address) as engine:
        result = run_grid(GRID, engine, on_point=kill_first_worker)
        deadline = time.monotonic() + 10
        while engine.worker_count() != 1 and time.monotonic() < deadline:
            time.sleep(0.2)
        assert engine.worker_count() == 1
    assert killed == [1]   # killed after the first point, with five still to run
    assert result.complete and not result.errors
    assert_same_points(result.results, serial_grid.results)


# --- cache, resume, Ctrl-C --------------------------------------------------------------------------------
@pytest.mark.slow   # sweeps of real points / worker processes
def test_rerun_reads_every_point_from_the_cache_and_a_changed_setting_misses(tmp_path, serial_grid):
    cache = PointCache(tmp_path)
    with Engine(workers=0) as engine:
        first = run_grid(GRID, engine, cache)
        again = run_grid(GRID, engine, cache)
        assert not first.cached and again.cached == set(again.results) and again.complete
        assert_same_points(again.results, serial_grid.results)
        assert [r["point_key"] for r in again.rows()] == [r["point_key"] for r in first.rows()]
        # one more rpm: only the new points are computed
        wider = Grid(GRID.cfg, GRID.rpms + (60.0,), GRID.params, SMALL)
        assert len(run_grid(wider, engine, cache).cached) == 6
        # any change of an analysis setting or of the model recomputes everything
        for changed in (Grid(GRID.cfg, GRID.rpms, GRID.params,
                                   AnalysisSettings(**{**SMALL.__dict__, "intervals": 41})),
                        Grid(GRID.cfg.replace(drag=False), GRID.rpms, GRID.params, SMALL)):
            assert not run_grid(changed, engine, cache).cached
        # continuation: only the first point of each line starts from rest, as independent ones do
        assert run_grid(Grid(GRID.cfg, GRID.rpms, GRID.params, SMALL, "up"), engine,
                              cache).cached == {(0, 0), (1, 0)}


@pytest.mark.slow   # sweeps of real points / worker processes
def test_continuation_resumes_along_the_chain(tmp_path):
    grid = Grid(ModelConfig(), (44.0, 52.0, 56.0), (), SMALL, "up")
    cache = PointCache(tmp_path)
    with Engine(workers=0) as engine:
        head = run_grid(Grid(grid.cfg, (44.0, 52.0), (), SMALL, "up"), engine, cache)
        full = run_grid(grid, engine, cache)
        reference = run_grid(grid, engine)   # the same chain without the cache
    assert full.cached == {(0, 0), (0, 1)} and full.complete
    assert_same_points(full.results, reference.results)
    assert_same_points({k: full.results[k] for k in head.results}, head.results)


@pytest.mark.slow   # sweeps of real points / worker processes
def test_interrupt_keeps_finished_points_and_the_rerun_resumes(tmp_path):
    def interrupt_after_two(result, pid, point):
        if len(result.results) == 2:
            raise KeyboardInterrupt

    cache = PointCache(tmp_path / "cache")
    with Engine(workers=0) as engine:
        partial = run_grid(GRID, engine, cache, on_point=interrupt_after_two)
        assert partial.interrupted and len(partial.results) == 2
        sweep.write_outputs(partial, tmp_path / "out", plots=False)
        assert len((tmp_path / "out" / "points.csv").read_text().splitlines()) == 3   # header + 2
        resumed = run_grid(GRID, engine, cache)
    assert resumed.cached == set(partial.results) and resumed.complete


@pytest.mark.slow   # sweeps of real points / worker processes
@pytest.mark.parametrize("signum", [signal.SIGINT, signal.SIGTERM])
def test_sigint_or_sigterm_to_the_executable_keeps_points_and_exits_130(tmp_path, signum):
    args = [sys.executable, "-m", "drillstring_analysis.studies.sweep", "--rpm", "44:56:1", "--workers", "0",
            "--output", str(tmp_path / "out"), "--cache", str(tmp_path / "cache"), "--no-plots", *SMALL_ARGS]
    proc = subprocess.Popen(args, cwd=REPO_ROOT, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    deadline = time.monotonic() + 120
    while not list((tmp_path / "cache").glob("*/*.npz")) and time.monotonic() < deadline:
        time.sleep(0.1)
    proc.send_signal(signum)
    out, err = proc.communicate(timeout=60)
    assert proc.returncode == 130, err
    kept = len((tmp_path / "out" / "points.csv").read_text().splitlines()) - 1
    assert 1 <= kept < 13 and "rerun the same command to resume" in err
    assert len(list((tmp_path / "cache").glob("*/*.npz"))) >= kept


# --- the executable ---------------------------------------------------------------------------------------
@pytest.mark.slow   # sweeps of real points / worker processes
def test_json_schema_tables_and_plots(tmp_path, capsys):
    out = tmp_path / "out"
    code = sweep.main(["--rpm", "44,52,56", "--grid", "friction_coefficient=0.1,0.3", "--grid", "clearance=0.0254",
                       "--set", "modes=10", "--workers", "0", "--output", str(out), "--cache", str(tmp_path / "c"),
                       "--json", *SMALL_ARGS])
    assert code == 0
    data = json.loads(capsys.readouterr().out)
    assert {"points", "lines", "wall_time_s"} <= set(data) and data["wall_time_s"] > 0
    assert len(data["points"]) == 6
    for p in data["points"]:
        assert {"friction_coefficient", "clearance", "rpm", "max_lyapunov", "regime", "poincare_spread",
                "dominant_frequency_hz", "contact_fraction", "wall_time_s", "package_version",
                "config_hash", "point_key"} <= set(p)
    assert [line["parameters"] for line in data["lines"]] == [
        {"friction_coefficient": 0.1, "clearance": 0.0254}, {"friction_coefficient": 0.3, "clearance": 0.0254}]
    by_line = {line["parameters"]["friction_coefficient"]: line["onset_rpm"] for line in data["lines"]}
    lam = {(p["friction_coefficient"], p["rpm"]): p["max_lyapunov"] for p in data["points"]}
    for mu, onset in by_line.items():   # the onset is the first rpm with lambda > 0 after one with lambda <= 0
        signs = [lam[(mu, r)] > 0 for r in (44.0, 52.0, 56.0)]
        expected = next((r for r, prev, now in zip((52.0, 56.0), signs, signs[1:]) if now and not prev), None)
        assert onset == expected
    assert lam[(0.1, 44.0)] < 0      # periodic; the chaotic sign from several starts: test_bifurcation
    import pyarrow.parquet
    table = pyarrow.parquet.read_table(out / "points.parquet").to_pylist()
    assert [r["point_key"] for r in table] == [p["point_key"] for p in data["points"]]
    with np.load(out / "poincare.npz") as store:
        assert sorted(store.files) == sorted(r["point_key"] for r in table)
        assert all(store[k].shape == (40, 4) for k in store.files)
    assert len({r["config_hash"] for r in table}) == 2
    for name in ("bifurcation", "lyapunov", "onset", "regime_map"):
        assert (out / f"{name}.png").stat().st_size > 10_000


def test_no_onset_is_null_and_bad_grid_names_the_field(tmp_path, capsys):
    assert sweep.main(["--rpm", "44,45", "--workers", "0", "--no-cache", "--no-plots", "--json",
                       "--output", str(tmp_path), *SMALL_ARGS]) == 0
    data = json.loads(capsys.readouterr().out)
    assert data["lines"] == [{"parameters": {}, "onset_rpm": None, "onset_confirmed": False, "points": 2}]
    assert sweep.main(["--grid", "colar_length=15:25:1", "--output", str(tmp_path)]) == 2
    assert "colar_length" in capsys.readouterr().err
    assert sweep.main(["--grid", "collar_length=25:15:1", "--output", str(tmp_path)]) == 2
    assert "--grid collar_length" in capsys.readouterr().err


def test_task_key_covers_everything_the_result_depends_on():
    base = PointTask(ModelConfig(), 50.0, SMALL)
    keys = {base.key("v1"), base.key("v2"), PointTask(ModelConfig(), 50.4, SMALL).key("v1"),
            PointTask(ModelConfig(modes=8), 50.0, SMALL).key("v1"),
            PointTask(ModelConfig(), 50.0, SMALL, start_z=np.zeros(20)).key("v1")}
    assert len(keys) == 5 and base.key("v1") == PointTask(ModelConfig(), 50.0, SMALL).key("v1")
    assert analyse_task(base).rpm == 50.0
