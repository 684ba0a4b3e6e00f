"""The one parallel engine: operating points on a dask.distributed cluster.

    with Engine() as engine:                              # LocalCluster on all cores
        for task_id, result in engine.stream(analyse_task, {0: task0, 1: task1}):
            ...                                           # in completion order
    Engine(scheduler="tcp://10.0.0.5:8786")               # an existing cluster, same code
    Engine(workers=0)                                     # in this process, no dask (serial)

A point (:class:`PointTask`, a few seconds of work) is the unit of work.  Results stream back
as they finish (``distributed.as_completed``); a worker lost mid-run loses only the points it
was running, which the scheduler reschedules on the remaining workers (up to
``distributed.scheduler.allowed-failures`` times; a point that still fails is resubmitted once
more here).  A point's result depends only on its task, so any cluster gives the same bits as
a serial run: the kernels are deterministic and there is no shared random state.

The embedded cluster uses processes with one thread each (the kernels hold the GIL only
between calls, and one thread per process keeps every core busy without oversubscription),
binds to 127.0.0.1 and has no dashboard.  ``Engine(niceness=19)`` runs its workers at low OS
priority (the live nodes' background advice: they take only the cores the live path leaves
idle).  :meth:`Engine.abandon` may be called from another thread at any time, also while the
cluster starts: a start that is abandoned kills what it built and raises :class:`EngineAbandoned`,
and distributed's exit hook never waits for an embedded cluster (the engine owns its close).
A remote cluster's workers need this package importable (installed, or on PYTHONPATH).
"""
from __future__ import annotations

import hashlib
import json
import logging
import os
import signal
import threading
from dataclasses import asdict, dataclass
from typing import Any, Callable, Hashable, Iterable, Iterator, Mapping

import numpy as np

from drillstring_sim.dynamics.modal_system import ModalSystem
from drillstring_sim.integration import stepper
from drillstring_sim.model.config import ModelConfig

from drillstring_analysis.drillstring.operating_point import AnalysisSettings, PointResult, analyse_point

from .coupled_point import CoupledSettings, MapPoint, classify_point

#: Next tasks to submit once a task finished (continuation): ``follow(task_id, result)``.
FollowFn = Callable[[Hashable, Any], Iterable[tuple[Hashable, Any]]]


#: The embedded workers' niceness, read by :func:`dask_setup` in each worker process.
NICENESS_ENV = "DRILLSTRING_WORKER_NICENESS"


def default_workers() -> int:
    """Cores this process may use."""
    if hasattr(os, "sched_getaffinity"):
        return max(1, len(os.sched_getaffinity(0)))
    return max(1, os.cpu_count() or 1)


# --- the unit of work ---------------------------------------------------------------------------
@dataclass(frozen=True)
class PointTask:
    """One operating point: model, rpm [rev/min], analysis settings and the start state.

    ``settings`` says what the point is: :class:`AnalysisSettings`, the lateral point of
    :func:`analyse_point` (a :class:`PointResult`); :class:`CoupledSettings`, the coupled
    lateral-torsional point of :func:`classify_point` (a :class:`MapPoint`; the model needs
    ``torsional_modes`` > 0 and the WOB is ``cfg.wob_n``).  ``start_z`` is the modal state to
    start from (continuation, lateral points only), or None for rest.
    """

    cfg: ModelConfig
    rpm: float
    settings: AnalysisSettings | CoupledSettings
    start_z: np.ndarray | None = None

    def key(self, code_version: str) -> str:
        """Hash of everything the result depends on (configuration, rpm, settings, start
        state, code version): the cache key and the dask task key."""
        h = hashlib.sha256()
        h.update(canonical_json({"config": self.cfg.to_dict(), "rpm": float(self.rpm),
                                 "settings": asdict(self.settings), "code": code_version}).encode())
        h.update(b"rest" if self.start_z is None else np.ascontiguousarray(self.start_z, dtype=float).tobytes())
        return h.hexdigest()[:32]


def analyse_task(task: PointTask) -> PointResult | MapPoint:
    """Run one point (on a worker)."""
    if isinstance(task.settings, CoupledSettings):
        return classify_point(task)
    system = ModalSystem.from_config(task.cfg)
    state = None if task.start_z is None else stepper.new_state(system, task.start_z, 0.0)
    return analyse_point(task.cfg, task.rpm, task.settings, state=state, system=system)


def continuation_start(task: PointTask, result: PointResult) -> np.ndarray:
    """The modal state the next point of a continuation starts from (the last one's end)."""
    if isinstance(result, MapPoint):
        raise ValueError("--start: coupled points run from start-up; use independent")
    return np.array(result.final_state[:ModalSystem.from_config(task.cfg).state_size])


def canonical_json(data: Any) -> str:
    return json.dumps(data, sort_keys=True, separators=(",", ":"))


def config_hash(cfg: ModelConfig) -> str:
    """Short stable hash of a configuration (identifies the model in tables and caches)."""
    return hashlib.sha256(canonical_json(cfg.to_dict()).encode()).hexdigest()[:16]


def dask_setup(worker=None) -> None:
    """Preload hook of the embedded cluster's worker processes (``preload=[this module]``):
    lower the process's OS priority by ``$DRILLSTRING_WORKER_NICENESS``, before any task runs.
    At 19 (the lowest) the process also gets Linux's SCHED_IDLE policy where there is one: a
    waking normal process then preempts it at once instead of after a time slice."""
    niceness = int(os.environ.get(NICENESS_ENV, "0") or 0)
    if niceness > 0:
        os.nice(niceness)
    if niceness >= 19 and hasattr(os, "SCHED_IDLE"):
        try:
            os.sched_setscheduler(0, os.SCHED_IDLE, os.sched_param(0))
        except OSError:
            pass        # not permitted here: the niceness alone


# --- the engine -----------------------------------------------------------------------------------
#: Seconds the client and the embedded cluster get to close after an interrupt (their default
#: waits, seconds each, would break the "exit within 2 s of Ctrl-C" rule).
ABANDON_TIMEOUT_S = 0.5


#: Seconds the embedded cluster's workers get to start (a worker that cannot start would
#: otherwise be waited for forever).
WORKER_START_TIMEOUT_S = 120.0


def _close_quietly(part, timeout: float | None = None) -> None:
    """Close a dask Client or cluster; an interrupted start leaves nothing to save."""
    if part is None:
        return
    try:
        part.close() if timeout is None else part.close(timeout=timeout)
    except Exception:   # noqa: BLE001 - e.g. a close cancelled by the interrupt itself
        pass


def _kill_worker_processes(cluster) -> None:
    """SIGKILL the worker processes of an embedded cluster's nannies, also those still starting
    (``_created``: the nannies not yet in ``workers``).  Each nanny is first told it is closing
    gracefully, so it closes when its worker dies instead of starting a new one."""
    from distributed.core import Status
    nannies = set(getattr(cluster, "workers", {}).values()) | set(getattr(cluster, "_created", ()))
    for nanny in nannies:
        if getattr(nanny, "status", None) == Status.running:
            nanny.status = Status.closing_gracefully
        pid = getattr(getattr(getattr(nanny, "process", None), "process", None), "pid", None)
        if pid:
            try:
                os.kill(pid, signal.SIGKILL)
            except OSError:
                pass


def _silence_closed_connections() -> None:
    """Quiet distributed's own logs for good: once the engine is abandoned its closed
    connections and killed workers are expected, and a Ctrl-C during the workers' start would
    otherwise print a nanny's "failed to start" traceback under the user's prompt."""
    for name in ("distributed", "tornado.application"):
        logging.getLogger(name).setLevel(logging.CRITICAL)


def _stop_now(client, cluster) -> None:
    """Kill an embedded cluster's workers, then close client and cluster with short timeouts."""
    if cluster is None:
        _close_quietly(client, ABANDON_TIMEOUT_S)
        return
    _kill_worker_processes(cluster)
    _close_quietly(client, ABANDON_TIMEOUT_S)
    _close_quietly(cluster, ABANDON_TIMEOUT_S)
    _kill_worker_processes(cluster)   # any a nanny was still spawning
    # A close interrupted mid-way (Ctrl-C while the client connected) leaves the cluster
    # "closing" for good.  Its workers are dead and its scheduler lives on this process's
    # event loop thread, so it is done.
    from distributed.core import Status
    cluster.status = Status.closed


class EngineAbandoned(RuntimeError):
    """The engine was abandoned (another thread stopped it) while it started or ran."""


class Engine:
    """Submit tasks to a dask.distributed cluster and stream results back as they finish.

    scheduler: address of an existing scheduler (``tcp://HOST:8786``), or None for an embedded
    LocalCluster of ``workers`` processes (default: all cores).  ``workers=0`` runs tasks in
    this process, one after another, without dask.  ``niceness`` (0..19) lowers the OS priority
    of the embedded workers (a remote cluster's workers are its own).
    """

    def __init__(self, scheduler: str | None = None, workers: int | None = None,
                 resubmissions: int = 1, niceness: int = 0):
        if workers is not None and workers < 0:
            raise ValueError(f"--workers: must be >= 0, got {workers}")
        if not 0 <= niceness <= 19:
            raise ValueError(f"niceness: must be in 0..19, got {niceness}")
        self.scheduler = scheduler
        self.workers = default_workers() if workers is None and scheduler is None else workers
        self.resubmissions = resubmissions
        self.niceness = niceness
        self.cluster = None
        self.client = None
        self._lock = threading.Lock()     # start() against an abandon() from another thread
        self._abandoned = False

    # lifecycle
    def __enter__(self) -> "Engine":
        return self   # the cluster starts with the first submitted task

    def __exit__(self, exc_type, *exc) -> None:
        if exc_type is not None:
            self.abandon()   # Ctrl-C or a failure: do not wait for running points
        self.close()

    @property
    def serial(self) -> bool:
        return self.scheduler is None and self.workers == 0

    def start(self) -> None:
        """Start the embedded cluster (or connect to the scheduler) and wait for the workers.
        Raises :class:`EngineAbandoned` when :meth:`abandon` came first or meanwhile."""
        if self.serial or self.client is not None:
            return
        from distributed import Client
        try:
            self._adopt(cluster=self._new_cluster() if self.scheduler is None else None)
            if self.cluster is not None:
                self._adopt(client=Client(self.cluster, set_as_default=False))
                self.client.wait_for_workers(self.workers, timeout=WORKER_START_TIMEOUT_S)
            else:
                self._adopt(client=Client(self.scheduler, timeout="20s", set_as_default=False))
            self._adopt()   # an abandon during the wait
        except BaseException as err:
            if self._abandoned and not isinstance(err, EngineAbandoned):
                # whatever the client raises once its cluster is gone under it
                raise EngineAbandoned("engine abandoned while it started") from err
            raise

    def _new_cluster(self):
        """A LocalCluster with no workers yet (added by :meth:`_adopt`, so a stop while they
        start finds them), no dashboard (the scheduler's HTTP endpoint for health checks on a
        free loopback port), and no place in distributed's exit hook."""
        from distributed import LocalCluster
        if self._abandoned:
            raise EngineAbandoned("engine abandoned before it started")
        cluster = LocalCluster(n_workers=0, threads_per_worker=1, processes=True, host="127.0.0.1",
                               dashboard_address="127.0.0.1:0", scheduler_kwargs={"dashboard": False},
                               silence_logs=logging.ERROR, preload=[__name__],
                               env={NICENESS_ENV: str(self.niceness)})
        cluster.shutdown_on_close = False   # (a constructor argument would be passed on to the workers)
        return cluster

    def _adopt(self, cluster=None, client=None) -> None:
        """Keep a started part, unless the engine was abandoned meanwhile: then stop it too."""
        with self._lock:
            if not self._abandoned:
                if cluster is not None:
                    self.cluster = cluster
                    cluster.scale(self.workers)
                self.client = client if client is not None else self.client
                return
        _stop_now(client, cluster)
        raise EngineAbandoned("engine abandoned while it started")

    def close(self) -> None:
        with self._lock:
            client, cluster, self.client, self.cluster = self.client, self.cluster, None, None
        _close_quietly(client)
        _close_quietly(cluster)

    def abandon(self) -> None:
        """Stop now (Ctrl-C, SIGTERM, a failure; from any thread, also during :meth:`start`):
        kill the embedded cluster's worker processes (busy in a compiled kernel they would not
        answer a polite close for seconds), then close with short timeouts.  A remote cluster's
        workers are left running; their pending points were cancelled with the stream."""
        with self._lock:
            self._abandoned = True
            client, cluster, self.client, self.cluster = self.client, self.cluster, None, None
        if client is not None or cluster is not None:
            _silence_closed_connections()
        _stop_now(client, cluster)

    def worker_count(self) -> int:
        if self.serial:
            return 1
        self.start()
        return len(self.client.scheduler_info()["workers"])

    # work
    def stream(self, fn: Callable[[Any], Any], tasks: Mapping[Hashable, Any],
               follow: FollowFn | None = None, keys: Mapping[Hashable, str] | None = None
               ) -> Iterator[tuple[Hashable, Any]]:
        """Yield ``(task_id, result)`` as tasks finish; ``result`` is the exception for a task
        that raised.  ``follow(task_id, result)`` may return new ``(task_id, task)`` pairs to
        submit (continuation).  ``keys`` names the dask tasks (stable keys let a cluster share
        work between clients); by default dask picks unique ones.  Closing the generator early
        (Ctrl-C) cancels what is still pending."""
        if self.serial:
            yield from self._stream_serial(fn, tasks, follow)
            return
        if not tasks:
            return
        from distributed import as_completed
        from distributed.scheduler import KilledWorker
        self.start()
        waiting: dict[str, list] = {}   # dask key -> [(task_id, task, attempt)] sharing its result
        futures: dict[str, Any] = {}    # dask key -> Future, while pending

        def task_key(task_id, attempt):
            return f"{keys[task_id]}-{attempt}" if keys is not None and task_id in keys else None

        def shared(task_id, task, attempt) -> bool:
            """Whether the same work is already pending under this key (then it shares the result)."""
            key = task_key(task_id, attempt)
            if key is not None and key in waiting:
                waiting[key].append((task_id, task, attempt))
                return True
            return False

        def track(fut, task_id, task, attempt):
            waiting[fut.key], futures[fut.key] = [(task_id, task, attempt)], fut
            return fut

        def submit(task_id, task, attempt=0) -> list:
            if shared(task_id, task, attempt):
                return []
            return [track(self.client.submit(fn, task, key=task_key(task_id, attempt), pure=False),
                          task_id, task, attempt)]

        # The first batch as one graph update (10,000 submits would be 10,000 messages).
        first, first_keys = [], set()
        for task_id, task in tasks.items():
            key = task_key(task_id, 0)
            if key is not None and key in first_keys:
                continue
            first_keys.add(key)
            first.append((task_id, task))
        names = [task_key(i, 0) for i, _ in first]
        launched = (self.client.map(fn, [t for _, t in first], key=names, pure=False) if None not in names
                    else [self.client.submit(fn, t, pure=False) for _, t in first])
        for fut, (task_id, task) in zip(launched, first):
            track(fut, task_id, task, 0)
        first_ids = {task_id for task_id, _ in first}
        for task_id, task in tasks.items():   # the duplicates of the first batch
            if task_id not in first_ids:
                shared(task_id, task, 0)
        # Results are fetched by the client's event loop as they finish (no round trip each).
        stream = as_completed(launched, loop=self.client.loop, with_results=True, raise_errors=False)
        try:
            for fut, result in stream:
                members = waiting.pop(fut.key)
                futures.pop(fut.key)
                if fut.status == "error":   # raise_errors=False gives (type, exception, traceback)
                    result = result[1]
                if isinstance(result, KilledWorker) and members[0][2] < self.resubmissions:
                    for task_id, task, attempt in members:
                        for again in submit(task_id, task, attempt + 1):
                            stream.add(again)
                    continue
                fut.release()
                for task_id, _, _ in members:
                    yield task_id, result
                    if follow is not None and not isinstance(result, Exception):
                        for new_id, new_task in follow(task_id, result):
                            for nxt in submit(new_id, new_task):
                                stream.add(nxt)
        finally:
            if futures:   # one message for all of them: a per-future cancel is a round trip each
                self.client.cancel(list(futures.values()))

    @staticmethod
    def _stream_serial(fn, tasks, follow):
        queue = list(tasks.items())
        while queue:
            task_id, task = queue.pop(0)
            try:
                result = fn(task)
            except Exception as err:   # noqa: BLE001
                result = err
            yield task_id, result
            if follow is not None and not isinstance(result, Exception):
                queue.extend(follow(task_id, result))

    def map(self, fn: Callable[[Any], Any], tasks: list) -> list:
        """Results of ``fn`` over ``tasks`` in task order (raises the first failure)."""
        out: list = [None] * len(tasks)
        for i, result in self.stream(fn, dict(enumerate(tasks))):
            if isinstance(result, Exception):
                raise result
            out[i] = result
        return out
