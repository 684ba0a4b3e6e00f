"""The one continuation of the studies: chains of operating points on the engine.

A *chain* is a sequence of points run in order, each starting from the previous point's final
state (:func:`drillstring_analysis.studies.engine.continuation_start`); a point started from
rest is a chain of one.  :func:`run_chains` walks every chain through the cache, submits its
first missing point and, as each point finishes, its successor, so the chains run in parallel
on the engine and a rerun resumes where each chain stopped.  The grids of ``sweep``
(:mod:`.grid`: one chain per line, or per point) and the sweeps of ``bifurcation`` (one chain,
or one per value) both run their points here.
"""
from __future__ import annotations

from dataclasses import replace
from typing import Callable, Hashable, Mapping, Sequence

from drillstring_analysis.drillstring.operating_point import PointResult

from .cache import PointCache, code_version
from .engine import Engine, PointTask, analyse_task, continuation_start

#: ``accept(chain id, position, point key, point or its exception, from the cache)``.
AcceptFn = Callable[[Hashable, int, str, "PointResult | Exception", bool], None]


def visit_order(values: Sequence[float], start: str) -> list[int]:
    """Indices of ``values`` in the order a continuation visits them: increasing for
    ``start="up"``, decreasing for ``"down"``."""
    return sorted(range(len(values)), key=lambda i: values[i], reverse=start == "down")


# --- chains ---------------------------------------------------------------------------------------
def run_chains(chains: Mapping[Hashable, Sequence[PointTask]], engine: Engine, accept: AcceptFn,
               cache: PointCache | None = None) -> bool:
    """Run every chain (its tasks' own ``start_z`` is ignored: the first point starts from rest,
    each next one from the previous one's final state); ``accept`` is called once per point as
    it arrives.  Returns whether the run was interrupted (Ctrl-C keeps what finished)."""
    version = code_version()
    keys: dict = {}        # (chain, position) -> point key
    submitted: dict = {}   # (chain, position) -> the PointTask with its start state

    def first_uncached(cid, pos: int, start_z) -> list:
        """The chain's first point from ``pos`` on that is not cached ([] if none); the cached
        ones before it are accepted on the way."""
        while pos < len(chains[cid]):
            pid, task = (cid, pos), replace(chains[cid][pos], start_z=start_z)
            keys[pid] = task.key(version)
            hit = cache.load(keys[pid]) if cache is not None else None
            if hit is None:
                submitted[pid] = task
                return [(pid, task)]
            accept(cid, pos, keys[pid], hit, True)
            pos += 1
            if pos < len(chains[cid]):   # (a point from rest has no successor to start)
                start_z = continuation_start(task, hit)
        return []

    def follow(pid, point) -> list:
        cid, pos = pid
        if pos + 1 == len(chains[cid]):
            return []
        return first_uncached(cid, pos + 1, continuation_start(submitted[pid], point))

    tasks = dict(pair for cid in chains for pair in first_uncached(cid, 0, None))
    stream = engine.stream(analyse_task, tasks, follow=follow, keys=keys)
    try:
        for pid, point in stream:
            if cache is not None and not isinstance(point, Exception):
                cache.store(keys[pid], point)
            accept(*pid, keys[pid], point, False)
    except KeyboardInterrupt:
        return True
    finally:
        stream.close()
    return False
