"""The real-time simulator without ROS: model, rpm ramp, fixed-rate samples, real-time budget.

:class:`SimulationCore` is what the ``sim_node`` does with time; tests and benchmarks drive it
directly with their own wall clock.  Each :meth:`SimulationCore.tick` is given the wall time
[s] and advances simulated time by the elapsed wall time x ``real_time_factor``, returning
every sample that fell due (``sample_rate_hz`` samples per simulated second, at
t = k / sample_rate_hz).  Physics is never skipped: when one tick's compute budget runs out
the rest is carried over as lag; a lag beyond :attr:`SimulationCore.max_lag_wall_s` of wall
time is forgiven (simulated time then runs slower than asked, and the status says so) rather
than caught up in a burst.

The spindle follows a new rpm at ``rpm_ramp_rate`` [rpm/s] (0 = a step), constant over each
sample interval at the ramp's value in its middle; the spindle angle is part of the
integrated state, so the imbalance phase is continuous across any change.

Force parameters (:data:`LIVE_FIELDS`) change live from the current state; every other
``ModelConfig`` field defines the modal basis and is fixed for the life of the core.  A
non-finite state is never returned: the core keeps the last good state, stops advancing and
reports the fault until the model is changed.

All the use of the integrator's Stepper is in :meth:`_new_stepper`, :meth:`_advance_to`,
:meth:`_sample_chunk` (at a steady rpm, up to :data:`CHUNK_SAMPLES` samples per integrator
call, from its dense output), :meth:`_keep_good` and :meth:`_restore`.
"""
from __future__ import annotations

import collections
import math
import time
from dataclasses import dataclass
from typing import Callable

import numpy as np
from numba import njit

from drillstring_sim.dynamics.modal_system import N_STABILIZERS, ModalSystem, _point_state
from drillstring_sim.integration.stepper import (IntegrationError, SampleBuffer, Stepper, check_rpm,
                                                 rpm_to_rad_s)
from drillstring_sim.model.config import ModelConfig
from drillstring_sim.model.config import FORCE_AND_NUMERICS_FIELDS

from .dynamics import forces

#: ModelConfig fields that only change force coefficients or the integration tolerances, so
#: the modal basis survives a change.  Every other field is read-only while running.
LIVE_FIELDS = frozenset(FORCE_AND_NUMERICS_FIELDS)
#: Samples taken in one integrator call at a steady rpm (the budget is checked between calls).
CHUNK_SAMPLES = 256
BASIS_REASON = "it changes the modal basis; restart the node with the new value"


@dataclass
class Samples:
    """Samples of one tick: times [s], modal states (k, 2N+1), contact flags (k, 2),
    spindle speed [rad/s] (k,)."""

    t: np.ndarray
    z: np.ndarray
    flags: np.ndarray
    omega: np.ndarray

    def __len__(self) -> int:
        return len(self.t)


@dataclass(frozen=True)
class SimulationStatus:
    t: float                    # simulated time [s]
    rpm: float                  # spindle speed now [rpm]
    target_rpm: float           # where the ramp is heading [rpm]
    requested_factor: float     # real_time_factor asked for
    achieved_factor: float      # simulated / wall seconds over the last few seconds
    lag_s: float                # simulated seconds the core is behind its real-time target
    behind: bool                # not keeping the requested pace
    fault: str | None           # why the state stopped advancing (non-finite state), or None
    samples: int                # samples produced since start
    model_version: int          # incremented on every model change


class SimulationCore:
    """The modal model advanced against a wall clock; see the module docstring."""

    #: Lag [s of wall time] beyond which it is forgiven instead of caught up.
    max_lag_wall_s = 0.5
    #: Span [s of wall time] over which the achieved factor is measured.
    factor_window_s = 2.0

    def __init__(self, cfg: ModelConfig, rpm: float = 45.0, sample_rate_hz: float = 200.0,
                 rpm_ramp_rate: float = 0.0, real_time_factor: float = 1.0,
                 clock: Callable[[], float] = time.perf_counter):
        self.cfg = cfg
        self.system = ModalSystem.from_config(cfg)
        self._contact_params = _contact_only(self.system.params)
        self._rpm = check_rpm(rpm)
        self._target_rpm = self._rpm
        self.sample_rate_hz = _positive("sample_rate_hz", sample_rate_hz)
        self.rpm_ramp_rate = _non_negative("rpm_ramp_rate", rpm_ramp_rate)
        self.real_time_factor = _positive("real_time_factor", real_time_factor)
        self._clock = clock
        self._stepper = self._new_stepper(self.system, None)
        self._buffer = SampleBuffer(CHUNK_SAMPLES, self.system.state_size)
        self._good = self._stepper.state.copy()
        self._next_index = 0            # index k of the next sample, at t = k / sample_rate_hz
        self._target_t = 0.0            # simulated time the wall clock asks for [s]
        self._anchor: tuple[float, float] | None = None   # (wall, simulated) time the target runs from
        self._history: collections.deque = collections.deque()
        self.fault: str | None = None
        self.samples_produced = 0
        self.model_version = 0

    # ------------------------------------------------------------------ integrator (Stepper)
    def _new_stepper(self, system: ModalSystem, state) -> Stepper:
        return Stepper(system, self._rpm, state=state)

    def _advance_to(self, t: float, rpm: float) -> None:
        if rpm != self._stepper.rpm:
            self._stepper.set_rpm(rpm)
        self._stepper.advance_to(t)

    def _keep_good(self) -> None:
        """Remember the stepper's state as the last good one (in place: once per sample)."""
        stepper, good = self._stepper, self._good
        good.t, good.h = stepper.t, stepper.h
        np.copyto(good.z, stepper.z)
        np.copyto(good.flags, stepper.flags)

    def _restore(self) -> None:
        """Put the last good state back into the stepper."""
        self._stepper = self._new_stepper(self.system, self._good.copy())

    @property
    def t(self) -> float:
        """Simulated time [s] of the current state."""
        return self._stepper.t

    @property
    def state(self) -> np.ndarray:
        """The current modal state [y, y', theta] (a copy)."""
        return self._stepper.z.copy()

    # ------------------------------------------------------------------ operator inputs
    @property
    def rpm(self) -> float:
        """The spindle speed now [rpm]."""
        return self._rpm

    @property
    def target_rpm(self) -> float:
        return self._target_rpm

    def set_rpm(self, rpm: float) -> None:
        """Head for ``rpm`` at ``rpm_ramp_rate`` (at once when it is 0)."""
        self._target_rpm = check_rpm(rpm)
        if self.rpm_ramp_rate == 0.0:
            self._rpm = self._target_rpm

    def set_rpm_ramp_rate(self, rate: float) -> None:
        self.rpm_ramp_rate = _non_negative("rpm_ramp_rate", rate)
        if self.rpm_ramp_rate == 0.0:
            self._rpm = self._target_rpm

    def set_real_time_factor(self, factor: float) -> None:
        self.real_time_factor = _positive("real_time_factor", factor)
        self._anchor = None         # the next tick re-anchors the target at the current time
        self._target_t = self.t     # and the debt of the old pace is forgiven (at factor 50 it is up
                                    # to 25 s ahead: a change to 1 would stand the clock still that long)
        self._history.clear()

    def set_sample_rate(self, rate_hz: float) -> None:
        """New sample rate; the next sample is the first of the new grid after the current time."""
        self.sample_rate_hz = _positive("sample_rate_hz", rate_hz)
        self._next_index = math.floor(self.t * self.sample_rate_hz) + 1

    def check_model(self, cfg: ModelConfig) -> None:
        """Raise ValueError naming the first field of ``cfg`` that cannot change live."""
        for name in sorted(set(cfg.to_dict())):
            if name not in LIVE_FIELDS and getattr(cfg, name) != getattr(self.cfg, name):
                raise ValueError(f"{name}: read-only while running ({BASIS_REASON})")

    def set_model(self, cfg: ModelConfig) -> None:
        """Change force parameters live, from the current (last good) state; clears a fault."""
        self.check_model(cfg)
        system = self.system.with_config(cfg)
        state = self._good.copy()
        state.h = 0.0       # the step-size history belongs to the old forces
        self.cfg, self.system = cfg, system
        self._contact_params = _contact_only(system.params)
        self._stepper = self._new_stepper(system, state)
        self.fault = None
        self.model_version += 1

    # ------------------------------------------------------------------ time
    def tick(self, wall_now: float, budget_s: float = math.inf) -> Samples:
        """Advance towards the real-time target for wall time ``wall_now`` [s], spending at most
        about ``budget_s`` of compute; returns the samples that fell due."""
        if self._anchor is None:
            self._anchor = (wall_now, self.t)
        wall0, sim0 = self._anchor
        target = sim0 + (wall_now - wall0) * self.real_time_factor
        max_lag = self.max_lag_wall_s * self.real_time_factor
        if target > self.t + max_lag:       # forgive the debt beyond the cap
            target = self.t + max_lag
            self._anchor = (wall_now, target)
        self._target_t = max(self._target_t, target)
        samples = self._run(self._target_t, self._clock() + budget_s)
        self._history.append((wall_now, self.t))
        while self._history and wall_now - self._history[0][0] > self.factor_window_s:
            self._history.popleft()
        return samples

    def run_until(self, t_end: float) -> Samples:
        """Advance to simulated time ``t_end`` [s] regardless of the wall clock (tests, batch)."""
        self._target_t = max(self._target_t, t_end)
        return self._run(t_end, math.inf)

    def _run(self, t_end: float, deadline: float) -> Samples:
        n = self.system.state_size
        capacity = max(0, int((t_end - self.t) * self.sample_rate_hz) + 2)
        out = Samples(np.empty(capacity), np.empty((capacity, n)), np.empty((capacity, N_STABILIZERS), dtype=np.int64),
                      np.empty(capacity))
        k = 0
        while self.fault is None and k < capacity:
            t_sample = self._next_index / self.sample_rate_hz
            if t_sample > t_end or self._clock() > deadline:
                break
            if self._rpm != self._target_rpm:      # ramping: the rpm changes every sample
                got = self._sample_one(t_sample, out, k)
            else:
                due = math.floor(t_end * self.sample_rate_hz) - self._next_index + 1
                got = self._sample_chunk(t_sample, min(due, CHUNK_SAMPLES, capacity - k), t_end, out, k)
            if not got:
                break
            k += got
        if self.fault is None and self._clock() <= deadline and self.t < t_end:
            self._step(t_end)       # up to the target between samples (the /clock time)
        self.samples_produced += k
        return Samples(out.t[:k], out.z[:k], out.flags[:k], out.omega[:k])

    def _sample_one(self, t_sample: float, out: Samples, k: int) -> int:
        if not self._step(t_sample):
            return 0
        out.t[k], out.z[k], out.flags[k], out.omega[k] = t_sample, self._stepper.z, self._stepper.flags, \
            rpm_to_rad_s(self._rpm)
        self._next_index += 1
        return 1

    def _sample_chunk(self, t_sample: float, count: int, t_end: float, out: Samples, k: int) -> int:
        """Up to ``count`` samples from ``t_sample`` on at a constant rpm in one integrator call
        (the Stepper's dense output fills a buffer); 0 on a fault (its samples are dropped)."""
        if count <= 1:
            return self._sample_one(t_sample, out, k)
        if not self._step(t_sample):
            return 0
        stepper, buffer, dt = self._stepper, self._buffer, 1.0 / self.sample_rate_hz
        stepper.set_sampling("rate", self.sample_rate_hz)       # the first sample now, at t_sample
        buffer.clear()
        last = min(t_end, t_sample + (count - 0.5) * dt)
        try:
            stepper.advance_to(last, buffer)
        except IntegrationError as err:
            self.fault = str(err)
            self._restore()
            return 0
        finally:
            stepper.set_sampling("none")
        got = min(buffer.count, count)
        index = self._next_index + np.arange(got)
        out.t[k:k + got] = index / self.sample_rate_hz        # the grid's own times, k / rate
        out.z[k:k + got], out.flags[k:k + got] = buffer.z[:got], buffer.flags[:got]
        out.omega[k:k + got] = rpm_to_rad_s(self._rpm)
        self._keep_good()
        self._next_index += got
        return got

    def _step(self, t: float) -> bool:
        """Integrate to t [s] with the ramped rpm; on a non-finite state keep the last good one."""
        span = t - self.t
        if span <= 0.0:
            return True
        rpm = self._ramp(span)
        try:
            self._advance_to(t, rpm)        # raises on a non-finite state
        except IntegrationError as err:
            self.fault = str(err)
            self._restore()
            return False
        self._keep_good()
        return True

    def _ramp(self, span: float) -> float:
        """The rpm over the next ``span`` [s] (its middle value) and the ramp's new position."""
        if self._rpm == self._target_rpm:
            return self._rpm
        step = self.rpm_ramp_rate * span
        gap = self._target_rpm - self._rpm
        if abs(gap) <= step:
            middle = self._rpm + 0.5 * gap
            self._rpm = self._target_rpm
            return middle
        move = math.copysign(step, gap)
        middle = self._rpm + 0.5 * move
        self._rpm += move
        return middle

    # ------------------------------------------------------------------ outputs
    def status(self) -> SimulationStatus:
        achieved = self.achieved_factor()
        lag = max(0.0, self._target_t - self.t)
        behind = (self.fault is None and
                  (lag > 0.5 * self.max_lag_wall_s * self.real_time_factor
                   or (achieved is not None and achieved < 0.9 * self.real_time_factor)))
        return SimulationStatus(self.t, self._rpm, self._target_rpm, self.real_time_factor,
                                math.nan if achieved is None else achieved, lag, behind, self.fault,
                                self.samples_produced, self.model_version)

    def achieved_factor(self) -> float | None:
        """Simulated seconds per wall second over the last ``factor_window_s``, or None before
        a full second of history."""
        if len(self._history) < 2:
            return None
        (w0, t0), (w1, t1) = self._history[0], self._history[-1]
        return (t1 - t0) / (w1 - w0) if w1 - w0 >= 1.0 else None

    def point_states(self, samples: Samples) -> dict[str, np.ndarray]:
        """Midspan and stabilizer displacement [m] / velocity [m/s] of ``samples`` (k, 2) each."""
        return self.system.points(samples.z)

    def contact_forces(self, samples: Samples) -> np.ndarray:
        """Wellbore contact force (spring and friction, no damper) [N]: (k, 2 stabilizers, 2)."""
        out = np.zeros((len(samples), N_STABILIZERS, 2))
        _contact_forces(samples.z, samples.flags, samples.omega, self.system.stabilizer_maps,
                        self._contact_params, out)
        return out


def _contact_only(params: np.ndarray) -> np.ndarray:
    """Force parameters with the stabilizer damper off: the stabilizer force is then the wellbore's."""
    p = params.copy()
    p[forces.P_STAB_DAMPING] = 0.0
    return p


@njit(cache=True)
def _contact_forces(zs, flags, omegas, stab, p, out):
    n = stab.shape[2]
    for k in range(zs.shape[0]):
        for s in range(stab.shape[0]):
            ux, uy, vx, vy = _point_state(stab[s], zs[k], n)
            fx, fy = forces.stabilizer_force(ux, uy, vx, vy, omegas[k], flags[k, s] == 1, p)
            out[k, s, 0] = fx
            out[k, s, 1] = fy


def _positive(name: str, value: float) -> float:
    value = float(value)
    if not (math.isfinite(value) and value > 0.0):
        raise ValueError(f"{name}: must be a finite number > 0, got {value!r}")
    return value


def _non_negative(name: str, value: float) -> float:
    value = float(value)
    if not (math.isfinite(value) and value >= 0.0):
        raise ValueError(f"{name}: must be a finite number >= 0, got {value!r}")
    return value
