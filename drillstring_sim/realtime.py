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

With ``torsional_modes`` > 0 the core runs the coupled lateral-torsional model
(:class:`~drillstring_sim.dynamics.coupled_system.CoupledSystem`) through :class:`CoupledStepper`,
an object with the Stepper's interface around the compiled coupled kernel: the same timing,
budget, ramp and fault handling, samples with three flags (the two contacts and the bit mode, 0
stuck, +/-1 slipping).  The rpm is then the kinematic top's imposed speed or the inertia top's
PI set point (:meth:`CoupledSystem.with_rpm`: no FE rebuild), and the bit-law coefficients,
``wob_n`` and the top-drive gains change live too (:data:`COUPLED_LIVE_FIELDS`).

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

from drillstring_sim.dynamics.coupled_system import (PT_OMEGA_REF, PT_SPEED0, PT_SPIN, PT_TS, STUCK, CoupledSystem,
                                                     build_system, project_stuck, reaction_torque,
                                                     stabilizer_force_and_moment)
from drillstring_sim.dynamics.modal_system import N_STABILIZERS, ModalSystem, _point_state, point_states
from drillstring_sim.integration.coupled_kernel import (STATUS_BUFFER_FULL, STATUS_DONE, STATS, CoupledKernel,
                                                        integrate_coupled, make_work)
from drillstring_sim.integration.kernel import ERR_OLD_START
from drillstring_sim.integration.stepper import (IntegrationError, IntegratorState, SampleBuffer, Stepper,
                                                 check_rpm, rpm_to_rad_s)
from drillstring_sim.model.config import BIT_FRICTION_FIELDS, FORCE_AND_NUMERICS_FIELDS, ModelConfig

from .dynamics import forces

#: ModelConfig fields that only change force coefficients or the integration tolerances, so
#: the modal basis survives a change.  Every other field is read-only while running.
LIVE_FIELDS = frozenset(FORCE_AND_NUMERICS_FIELDS)
#: With the coupled model (``cfg.coupled``) these change live as well: the bit law's fields and
#: the top drive's PI gains, which enter only the bit torque and the PI loop, not the lateral or
#: torsional bases.  The bit radius is kept out although it too enters only the bit law: it is
#: the bit's size, which changes only when the string is tripped for another bit -- a new model,
#: not an operating change.
COUPLED_LIVE_FIELDS = (LIVE_FIELDS | (frozenset(BIT_FRICTION_FIELDS) - {"bit_radius_m"})
                       | {"top_drive_kp", "top_drive_ki"})
#: Samples taken in one integrator call at a steady rpm (the budget is checked between calls).
CHUNK_SAMPLES = 256
BASIS_REASON = "it changes the modal basis; restart the node with the new value"


def live_fields(cfg: ModelConfig) -> frozenset:
    """The fields of ``cfg`` that change while running (the rest define a basis)."""
    return COUPLED_LIVE_FIELDS if cfg.coupled else LIVE_FIELDS


class CoupledBuffer(SampleBuffer):
    """A SampleBuffer for the coupled kernel: flags (capacity, 3) = contacts and bit mode."""

    def __init__(self, capacity: int, state_size: int):
        super().__init__(capacity, state_size)
        self.flags = np.zeros((int(capacity), N_STABILIZERS + 1), dtype=np.int64)
        self.kernel_view = (self.t, self.z, self.flags, self._count)


class CoupledStepper:
    """The coupled kernel (:func:`~drillstring_sim.integration.coupled_kernel.integrate_coupled`)
    behind the Stepper's interface as SimulationCore uses it: ``t``, ``h``, ``z``, ``flags`` (3:
    contacts, bit mode), ``rpm``, ``state``, ``set_rpm``, ``set_sampling("rate" | "none")``,
    ``advance_to(t, buffer)``.  The kernel's clock (time, trial step, controller memory, sample
    index) carries over between calls, as the Stepper's does."""

    def __init__(self, system: CoupledSystem, state: IntegratorState | None = None):
        self._bind(system)
        if state is None:       # the start-up of CoupledKernel.run
            z = system.initial_state()
            state = IntegratorState(0.0, z, self._kernel.initial_flags(z))
            if state.flags[2] == STUCK:
                project_stuck(z, system.arrays)
        self._y = np.array(state.z, dtype=float)
        self._flags = np.array(state.flags, dtype=np.int64)
        self._clock = np.array([float(state.t), float(state.h), ERR_OLD_START, 0.0])
        self.stats = np.zeros(len(STATS))
        nz = system.state_size
        self._work = make_work(nz, nz)
        self._no_samples = CoupledBuffer(0, nz).kernel_view
        self._events = (np.zeros(0), np.zeros(0, np.int64), np.zeros(0, np.int64), np.zeros(1, np.int64))
        self._sample_dt = 0.0
        self._check_bit_mode()

    def _bind(self, system: CoupledSystem) -> None:
        self.system, self._kernel = system, CoupledKernel(system)

    def _check_bit_mode(self) -> None:
        """A stuck bit whose reaction exceeds the static limit after a change of the field
        (WOB, gains, set speed) breaks free now: the kernel only sees the limit crossed from
        below.  The state is kept as it is (a held state is restored bit for bit)."""
        if self._flags[2] != STUCK:
            return
        s = self.system
        t_r = reaction_torque(self._y, self._flags, s.arrays, np.zeros((1, s.state_size)))
        if abs(t_r) > s.arrays.pt[PT_TS]:
            self._flags[2] = 1 if t_r > 0.0 else -1

    @property
    def t(self) -> float:
        return float(self._clock[0])

    @property
    def h(self) -> float:
        return float(self._clock[1])

    @property
    def z(self) -> np.ndarray:
        return self._y

    @property
    def flags(self) -> np.ndarray:
        return self._flags

    @property
    def rpm(self) -> float:
        return self.system.rpm

    @property
    def state(self) -> IntegratorState:
        return IntegratorState(self.t, self._y.copy(), self._flags.copy(), self.h)

    def set_rpm(self, rpm: float) -> None:
        """New set speed from now: the bit's speed carries over (:meth:`CoupledSystem.keep_bit_speed`)."""
        before = self.system
        self._bind(before.with_rpm(check_rpm(rpm)))
        self._y[:] = self.system.keep_bit_speed(self._y, before)
        self._check_bit_mode()

    def set_sampling(self, mode: str, rate_hz: float | None = None) -> None:
        """``"rate"``: samples every 1/rate_hz [s] on the grid k / rate_hz, the first now; ``"none"``."""
        if mode == "none":
            self._sample_dt = 0.0
            return
        self._sample_dt = 1.0 / rate_hz
        self._clock[3] = math.floor(self.t * rate_hz + 0.5)

    def advance_to(self, t: float, buffer: CoupledBuffer | None = None) -> bool:
        """Integrate to t [s]; False when ``buffer`` filled first.  Raises IntegrationError on a
        non-finite state or a step underflow."""
        sampling = buffer is not None and self._sample_dt > 0.0
        control = self._kernel.control._replace(sample_dt=self._sample_dt if sampling else 0.0)
        samples = buffer.kernel_view if sampling else self._no_samples
        try:
            status = integrate_coupled(self.system.arrays, control, self._y, self._flags, self._clock, self.stats,
                                       float(t), samples, self._events, self._work)
        except RuntimeError as err:      # a Zeno cascade of switches at one time
            raise IntegrationError(str(err)) from None
        if status == STATUS_BUFFER_FULL:
            return False
        if status != STATUS_DONE or not np.all(np.isfinite(self._y)):
            raise IntegrationError(f"coupled kernel stopped with status {status} at t = {self.t:.6g} s")
        return True


@dataclass
class Samples:
    """Samples of one tick: times [s], modal states (k, 2N+1; coupled: 2N+n_t+1), flags (k, 2:
    contacts; coupled k, 3: contacts and bit mode), spindle (set) speed [rad/s] (k,)."""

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
        self._rpm = check_rpm(rpm)
        self.system = build_system(cfg, self._rpm)
        self._contact_params = _contact_only(self.lateral.params)
        self._target_rpm = self._rpm
        self.sample_rate_hz = _positive("sample_rate_hz", sample_rate_hz)
        self.rpm_ramp_rate = _non_negative("rpm_ramp_rate", rpm_ramp_rate)
        self.real_time_factor = _positive("real_time_factor", real_time_factor)
        self._clock = clock
        self._stepper = self._new_stepper(self.system, None)
        self._buffer = (CoupledBuffer if self.coupled else SampleBuffer)(CHUNK_SAMPLES, self.system.state_size)
        self._good = self._stepper.state.copy()
        self._next_index = 0            # index k of the next sample, at t = k / sample_rate_hz
        self._target_t = 0.0            # simulated time the wall clock asks for [s]
        self._anchor: tuple[float, float] | None = None   # (wall, simulated) time the target runs from
        self._history: collections.deque = collections.deque()
        self.fault: str | None = None
        self.samples_produced = 0
        self.model_version = 0

    # ------------------------------------------------------------------ integrator (Stepper)
    def _new_stepper(self, system, state) -> Stepper | CoupledStepper:
        if self.coupled:
            return CoupledStepper(system, state)
        return Stepper(system, self._rpm, state=state)

    def _advance_to(self, t: float, rpm: float) -> None:
        if rpm != self._stepper.rpm:
            self._stepper.set_rpm(rpm)
            self.system = self._stepper.system     # the coupled model's set speed is in its arrays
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
    def coupled(self) -> bool:
        """The coupled lateral-torsional model runs (``torsional_modes`` > 0)."""
        return self.cfg.coupled

    @property
    def lateral(self) -> ModalSystem:
        """The lateral model (the whole model unless coupled)."""
        return self.system.lateral if self.coupled else self.system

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
        live = live_fields(self.cfg)
        for name in sorted(set(cfg.to_dict())):
            if name not in live and getattr(cfg, name) != getattr(self.cfg, name):
                raise ValueError(f"{name}: read-only while running ({BASIS_REASON})")
        if self.coupled:
            self.system.with_config(cfg)        # refuses what the coupled model cannot take, by name

    def set_model(self, cfg: ModelConfig) -> None:
        """Change force parameters live, from the current (last good) state; clears a fault."""
        self.check_model(cfg)
        system = self.system.with_config(cfg)
        state = self._good.copy()
        state.h = 0.0       # the step-size history belongs to the old forces
        self.cfg, self.system = cfg, system
        self._contact_params = _contact_only(self.lateral.params)
        self._stepper = self._new_stepper(system, state)
        self.fault = None
        self.model_version += 1

    def set_state(self, z: np.ndarray) -> None:
        """Continue from state ``z`` at the current time (contact flags, and the bit mode of a
        coupled model, read off it); clears a fault."""
        z = np.array(z, dtype=float)
        if z.shape != (self.system.state_size,) or not np.all(np.isfinite(z)):
            raise ValueError(f"state: expected {self.system.state_size} finite values, got shape {z.shape}")
        flags = CoupledKernel(self.system).initial_flags(z) if self.coupled else self.system.contact_flags(z)
        self._stepper = self._new_stepper(self.system, IntegratorState(self.t, z, flags))
        self._keep_good()
        self.fault = None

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
        out = Samples(np.empty(capacity), np.empty((capacity, n)),
                      np.empty((capacity, self._buffer.flags.shape[1]), dtype=np.int64), np.empty(capacity))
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
            self._sample_speed()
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
        out.omega[k:k + got] = self._sample_speed()
        self._keep_good()
        self._next_index += got
        return got

    def _sample_speed(self) -> float:
        """The spindle speed [rad/s] a sample carries: the ramp's position (thesis model); the
        set speed the state was integrated with (coupled model: its frame, which the torsional
        outputs need exactly, :meth:`torsional_state`)."""
        return rpm_to_rad_s(self._stepper.rpm if self.coupled else self._rpm)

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
        return self.lateral.points(samples.z)

    def contact_forces(self, samples: Samples) -> np.ndarray:
        """Wellbore contact force (spring and friction, no damper) [N]: (k, 2 stabilizers, 2);
        the coupled model's friction sees the local spin at each stabilizer."""
        out = np.zeros((len(samples), N_STABILIZERS, 2))
        if self.coupled:
            for system, rows in self._by_set_speed(samples):
                found = np.zeros((int(rows.sum()), N_STABILIZERS, 2))
                _coupled_contact_forces(np.ascontiguousarray(samples.z[rows]),
                                        np.ascontiguousarray(samples.flags[rows]), system.arrays,
                                        self._contact_params, found)
                out[rows] = found
            return out
        _contact_forces(samples.z, samples.flags, samples.omega, self.system.stabilizer_maps,
                        self._contact_params, out)
        return out

    def torsional_state(self, samples: Samples) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(angle [rad], speed [rad/s], torque [N m]), each (k, 4), at the top drive, the two
        stabilizers and the bit (``interface.TORSIONAL_NAMES``) of coupled ``samples``
        (:meth:`CoupledSystem.torsional_points`, :meth:`CoupledSystem.torques`)."""
        k = len(samples)
        angles, speeds, torques = np.empty((k, 4)), np.empty((k, 4)), np.empty((k, 4))
        for system, rows in self._by_set_speed(samples):
            angles[rows], speeds[rows] = system.torsional_points(samples.z[rows])
            torques[rows] = system.torques(samples.z[rows], samples.flags[rows])
        return angles, speeds, torques

    def _by_set_speed(self, samples: Samples):
        """(coupled system at that set speed, row mask) for each set speed in ``samples`` (one
        per sample during a ramp): a kinematic top's state lives in the frame turning at it."""
        for omega in np.unique(samples.omega):
            system = self.system
            if omega != system.arrays.pt[PT_OMEGA_REF]:
                system = system.with_rpm(omega / rpm_to_rad_s(1.0))
            yield system, samples.omega == omega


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


@njit(cache=True)
def _coupled_contact_forces(zs, flags, arrays, p, out):
    n, m = arrays.omega2.size, arrays.c.size
    speed, pt = arrays.speed, arrays.pt
    for k in range(zs.shape[0]):
        z = zs[k]
        _, _, _, _, u1x, u1y, v1x, v1y, u2x, u2y, v2x, v2y = point_states(z, n, arrays.maps)
        spin1 = spin2 = pt[PT_SPEED0]
        for i in range(m):
            spin1 += speed[1, i] * z[2 * n + i]
            spin2 += speed[2, i] * z[2 * n + i]
        if pt[PT_SPIN] == 0.0:
            spin1 = spin2 = pt[PT_OMEGA_REF]
        fx, fy, _ = stabilizer_force_and_moment(u1x, u1y, v1x, v1y, spin1, flags[k, 0] == 1, p)
        out[k, 0, 0], out[k, 0, 1] = fx, fy
        fx, fy, _ = stabilizer_force_and_moment(u2x, u2y, v2x, v2y, spin2, flags[k, 1] == 1, p)
        out[k, 1, 0], out[k, 1, 1] = fx, fy


def load_kernels(cfg: ModelConfig, rpm: float = 45.0, sample_rate_hz: float = 200.0) -> None:
    """Run a throwaway core for a few samples through every output the live simulator uses,
    so that numba compiles or loads its kernels now.  The sim node calls it while it is built:
    a signal's KeyboardInterrupt that lands inside llvmlite's object-cache callback (the load,
    in a node's first tick) crashes the process, seen once as SIGSEGV on a bringup's SIGINT
    right after its nodes answered.  A node that is up has nothing left to load."""
    probe = SimulationCore(cfg, rpm, sample_rate_hz)
    samples = probe.run_until(5.0 / sample_rate_hz)
    probe.point_states(samples)
    probe.contact_forces(samples)
    if probe.coupled:
        probe.torsional_state(samples)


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
