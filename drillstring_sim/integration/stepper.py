"""Time integration of the modal model: the :class:`Stepper` solver object and its front ends.

* :class:`Stepper` -- THE integrator object (in the manner of scipy's ``OdeSolver``): it owns
  the modal state, contact flags, tangent vectors and statistics, advances to any time, follows
  spindle-speed changes without a jump in the imbalance phase (the spindle angle is part of the
  state), samples into caller-owned :class:`SampleBuffer` s and writes the physical point motion
  into a preallocated array.  The compiled Dormand-Prince kernel it drives, with contact event
  location, is :mod:`drillstring_sim.integration.kernel`.
* :func:`simulate` -- a span (seconds or revolutions) sampled every step, at a fixed rate, or once
  per revolution at a fixed spindle phase: a loop over a Stepper.
* :func:`simulate_physical` -- the full physical-coordinate model with scipy's implicit solver,
  for validation of the modal reduction.
"""
from __future__ import annotations

import math
import time
import warnings
from dataclasses import dataclass, field

import numpy as np

from drillstring_sim.dynamics.modal_system import (N_POINTS, N_STABILIZERS, POINT_COLUMNS, ModalSystem,
                                                   PhysicalSystem, point_motion)
from drillstring_sim.model.config import ModelConfig

from . import kernel
from .kernel import (N_STATS, SAMPLE_NONE, SAMPLE_RATE, SAMPLE_REVOLUTION, SAMPLE_STEPS, ST_CONTACT_LOWER,
                     ST_CONTACT_UPPER, ST_EVENTS, ST_REJECTED, ST_RHS, ST_STEPS, STATUS_BUFFER_FULL,
                     STATUS_DONE, STATUS_NON_FINITE, STATUS_STEP_TOO_SMALL)

__all__ = ["IntegrationError", "IntegratorState", "SampleBuffer", "SimulationResult", "Stepper",
           "check_rpm", "new_state", "rpm_to_rad_s", "simulate", "simulate_physical",
           "N_STABILIZERS", "POINT_COLUMNS", "SAMPLING_MODES", "STATUS_BUFFER_FULL", "STATUS_DONE"]

TWO_PI = 2.0 * math.pi
#: First step after a contact change: this fraction of the contact spring's period.
CONTACT_STEP_FRACTION = 0.02
#: Sampling modes of :meth:`Stepper.set_sampling` and :func:`simulate`.
SAMPLING_MODES = {"none": SAMPLE_NONE, "steps": SAMPLE_STEPS, "rate": SAMPLE_RATE,
                  "revolution": SAMPLE_REVOLUTION}
#: Buffer size of one chunk of every-step samples in :func:`simulate`.
STEP_CHUNK = 1 << 16


class IntegrationError(RuntimeError):
    """The integration could not continue (non-finite state, step underflow)."""


def rpm_to_rad_s(rpm: float) -> float:
    """Spindle speed [rad/s] from revolutions per minute."""
    return rpm * TWO_PI / 60.0


def check_rpm(rpm: float) -> float:
    """``rpm`` as a float; ValueError naming it unless finite and positive."""
    rpm = float(rpm)
    if not math.isfinite(rpm) or rpm <= 0.0:
        raise ValueError(f"rpm: must be a finite positive number, got {rpm!r}")
    return rpm


def step_control(system: ModalSystem, omega: float) -> kernel.StepControl:
    """Step-size settings at spindle speed omega [rad/s]: h_max [s] from the stiffest retained
    mode and the revolution, h_contact [s] from the contact spring, tolerances from the config."""
    cfg = system.cfg
    h_max = TWO_PI / omega / cfg.steps_per_revolution
    if system.max_modal_frequency > 0.0:
        h_max = min(h_max, cfg.max_step_fraction * TWO_PI / system.max_modal_frequency)
    omega_contact = system.contact_stiffness_frequency
    h_contact = CONTACT_STEP_FRACTION * TWO_PI / omega_contact if omega_contact > 0 else h_max
    return kernel.StepControl(omega=omega, rtol=cfg.rtol, atol=cfg.atol, h_max=h_max,
                              h_contact=min(h_contact, h_max), gap_tol=cfg.rtol * cfg.clearance)


@dataclass
class IntegratorState:
    """A snapshot of what carries over between integration calls."""

    t: float                        # s
    z: np.ndarray                   # modal state [y, y', theta]
    flags: np.ndarray               # contact flags per stabilizer (1 in contact)
    h: float = 0.0                  # next trial step [s]; 0 = choose
    stats: np.ndarray = field(default_factory=lambda: np.zeros(N_STATS))

    def copy(self) -> "IntegratorState":
        return IntegratorState(self.t, self.z.copy(), self.flags.copy(), self.h, self.stats.copy())


def new_state(system: ModalSystem, z0: np.ndarray | None = None, t0: float = 0.0) -> IntegratorState:
    """A state at time t0 [s] from modal state z0 (default: at rest), flags from its gaps."""
    z = system.initial_state() if z0 is None else np.array(z0, dtype=float)
    if z.shape != (system.state_size,):
        raise ValueError(f"state: expected {system.state_size} values, got shape {z.shape}")
    if not np.all(np.isfinite(z)):
        raise ValueError("state: contains non-finite values")
    return IntegratorState(float(t0), z, system.contact_flags(z))


class SampleBuffer:
    """Caller-owned sample arrays the Stepper fills without allocating.

    Attributes
    ----------
    t : (capacity,) sample times [s]
    z : (capacity, 2N+1) modal states [y, y', theta]
    flags : (capacity, 2) int64 contact flags (1 in contact) the next step uses
    count : samples filled so far (``clear()`` starts again at 0)
    """

    def __init__(self, capacity: int, state_size: int):
        self.t = np.zeros(int(capacity))
        self.z = np.zeros((int(capacity), state_size))
        self.flags = np.zeros((int(capacity), N_STABILIZERS), dtype=np.int64)
        self._count = np.zeros(1, dtype=np.int64)
        self.kernel_view = kernel.Samples(t=self.t, z=self.z, flags=self.flags, count=self._count)

    @property
    def capacity(self) -> int:
        return self.t.size

    @property
    def count(self) -> int:
        return int(self._count[0])

    @count.setter
    def count(self, value: int) -> None:
        self._count[0] = value

    @property
    def full(self) -> bool:
        return self.count >= self.capacity

    def clear(self) -> None:
        self._count[0] = 0


class Stepper:
    """Integrates the modal model: the one solver object (cf. scipy's ``OdeSolver``).

    Parameters
    ----------
    system : ModalSystem
        The model.
    rpm : float
        Spindle speed [rev/min]; change it with :meth:`set_rpm` between calls.
    state : IntegratorState, optional
        Start (time, modal state, contact flags, trial step, statistics); copied.  Default:
        at rest at t = 0.

    Properties
    ----------
    t : float -- time [s].  rpm [rev/min], omega [rad/s] -- spindle speed.
    z : (2N+1,) -- modal state [y (sqrt(kg) m), y' (sqrt(kg) m/s), theta (rad)], a read-only
        view of the live state.
    flags : (2,) int64 -- contact flags (1 in contact), upper and lower stabilizer, read-only view.
    eta : (2N, k) -- the tangent vectors integrated along (:meth:`set_tangent_vectors`), view.
    h : float -- next trial step [s] (0: choose); settable.
    steps, rejected, events, rhs_evaluations : int -- accepted steps, rejected trial steps,
        contact changes and right-hand-side evaluations since construction.
    contact_time : (2,) -- seconds each stabilizer has been in contact.
    stats : dict -- all the statistics by name.
    state : IntegratorState -- a snapshot (copy) for restarting or a new Stepper.

    Methods
    -------
    advance_to(t, samples=None) / advance(dt, samples=None) -- integrate; True when t was
        reached, False when ``samples`` (a :class:`SampleBuffer`) filled first.
    set_sampling(mode, rate_hz=, phase_rad=) -- "none", "steps" (every accepted step), "rate"
        (dense output every 1/rate_hz s), "revolution" (when theta passes phase_rad mod 2 pi).
    point_motion(out=None) -- (3, 6) [ux, uy (m), vx, vy (m/s), contact fx, fy (N)] of midspan,
        upper and lower stabilizer into ``out``.
    set_state, set_tangent_vectors, set_system (same basis: keep the state; new basis:
        project it, :meth:`ModalSystem.project_state`).

    Integration errors (non-finite state, step underflow) raise :class:`IntegrationError`.
    """

    def __init__(self, system: ModalSystem, rpm: float, state: IntegratorState | None = None):
        state = new_state(system) if state is None else state
        self._rpm = check_rpm(rpm)
        self._clock = np.zeros(kernel.N_CLOCK)
        self._clock[kernel.CLOCK_T], self._clock[kernel.CLOCK_H] = float(state.t), float(state.h)
        self._clock[kernel.CLOCK_ERR_OLD] = kernel.ERR_OLD_START
        self._flags = np.array(state.flags, dtype=np.int64)
        self._stats = np.array(state.stats, dtype=float)
        self._bind(system, np.array(state.z, dtype=float))
        self._mode, self._sample_dt, self._phase = SAMPLE_NONE, 0.0, 0.0

    # --- set-up ---------------------------------------------------------------------------
    def _bind(self, system: ModalSystem, z: np.ndarray) -> None:
        """Use ``system`` from modal state z, with no tangent vectors."""
        if z.shape != (system.state_size,):
            raise ValueError(f"state: expected {system.state_size} values, got shape {z.shape}")
        self.system = system
        self._arrays = system.arrays
        self._nz = system.state_size
        self._buffers: dict[int, tuple[np.ndarray, kernel.Workspace]] = {}
        self._y = self._buffer(0)[0]
        self._y[:self._nz] = z
        self._k = 0
        self._control = step_control(system, self.omega)
        self._no_samples = SampleBuffer(0, self._nz).kernel_view
        self._retrajectory()

    def _buffer(self, k: int) -> tuple[np.ndarray, kernel.Workspace]:
        if k not in self._buffers:
            size = self._nz + self.system.tangent_size * k
            self._buffers[k] = (np.zeros(size), kernel.make_workspace(self._nz, size))
        return self._buffers[k]

    def _retrajectory(self) -> None:
        self._work = self._buffer(self._k)[1]
        self._trajectory = kernel.Trajectory(y=self._y, flags=self._flags, clock=self._clock,
                                             stats=self._stats)

    def set_tangent_vectors(self, vectors: np.ndarray | None) -> None:
        """Integrate the tangent vectors ``vectors`` (2N, k) along from now (None or k = 0: none)."""
        k = 0 if vectors is None else vectors.shape[1]
        if k != self._k:
            y = self._buffer(k)[0]
            y[:self._nz] = self._y[:self._nz]
            self._y, self._k = y, k
            self._retrajectory()
        if k:
            self._y[self._nz:].reshape(self.system.tangent_size, k)[:, :] = vectors

    def set_state(self, z: np.ndarray, t: float | None = None, flags: np.ndarray | None = None) -> None:
        """Continue from modal state z (copied) at time t [s] (default: now), contact flags
        ``flags`` (default: from the gaps).  Cheap: no allocation."""
        if len(z) != self._nz:
            raise ValueError(f"state: expected {self._nz} values, got {len(z)}")
        self._y[:self._nz] = z
        self._flags[:] = self.system.contact_flags(self._y) if flags is None else flags
        self._clock[kernel.CLOCK_ERR_OLD] = kernel.ERR_OLD_START
        if t is not None:
            self._clock[kernel.CLOCK_T] = float(t)
            self._resync_samples()

    def set_system(self, system: ModalSystem) -> None:
        """Continue on ``system``: the state is kept on the same modal basis (a force or
        numerics change, :meth:`ModalSystem.with_config`) and projected onto a new basis."""
        if system.same_basis(self.system):
            z, flags = self._y[:self._nz].copy(), self._flags.copy()
        else:
            z = system.project_state(self._y[:self._nz], self.system)
            flags = system.contact_flags(z)
            self._clock[kernel.CLOCK_H] = 0.0
        self._bind(system, z)
        self._flags[:] = flags
        if self._mode == SAMPLE_REVOLUTION:
            self._schedule_revolution(self._phase)

    def set_rpm(self, rpm: float) -> None:
        """Spindle speed [rev/min] from now on (the spindle angle stays continuous)."""
        self._rpm = check_rpm(rpm)
        self._control = step_control(self.system, self.omega)
        if self._mode == SAMPLE_REVOLUTION:
            self._schedule_revolution(self._phase)

    def set_sampling(self, mode: str, rate_hz: float | None = None, phase_rad: float = 0.0) -> None:
        """What :meth:`advance_to` writes into a SampleBuffer: ``"none"``, ``"steps"`` (every
        accepted step), ``"rate"`` (every 1/rate_hz [s] from now, the first sample now) or
        ``"revolution"`` (whenever the spindle angle passes ``phase_rad`` [rad] mod 2 pi)."""
        if mode not in SAMPLING_MODES:
            raise ValueError(f"sampling: must be one of {', '.join(SAMPLING_MODES)}, got {mode!r}")
        self._mode, self._sample_dt = SAMPLING_MODES[mode], 0.0
        if mode == "rate":
            if rate_hz is None or not (math.isfinite(rate_hz) and rate_hz > 0):
                raise ValueError(f"sample_rate_hz: must be > 0, got {rate_hz!r}")
            self._sample_dt = 1.0 / rate_hz
            self._set_grid(self.t)
        elif mode == "revolution":
            if not math.isfinite(phase_rad):
                raise ValueError(f"phase_rad: must be finite, got {phase_rad!r}")
            self._phase = float(phase_rad)
            self._clock[kernel.CLOCK_T_NEXT] = self.t         # a passage now is still to sample
            self._schedule_revolution(self._phase)

    def _schedule_revolution(self, phase: float) -> None:
        """Next time the spindle angle passes ``phase`` at the current omega."""
        omega = self.omega
        self._sample_dt = TWO_PI / omega
        ahead = (phase - self._y[self._nz - 1]) % TWO_PI
        if ahead < 1e-12 and self._clock[kernel.CLOCK_T_NEXT] > self.t:
            ahead = TWO_PI                      # this passage was sampled already
        self._set_grid(self.t + ahead / omega)

    def _set_grid(self, t_first: float, index: int = 0) -> None:
        """Samples at t_first + k * sample_dt from k = index on."""
        self._clock[kernel.CLOCK_ORIGIN], self._clock[kernel.CLOCK_INDEX] = t_first, float(index)
        self._clock[kernel.CLOCK_T_NEXT] = t_first + index * self._sample_dt

    def _resync_samples(self) -> None:
        """Move the next sample time past now after time passed without a buffer."""
        t, t_next = self.t, self._clock[kernel.CLOCK_T_NEXT]
        if self._mode == SAMPLE_RATE and t_next <= t:
            origin = self._clock[kernel.CLOCK_ORIGIN]
            self._set_grid(origin, math.floor((t - origin) / self._sample_dt) + 1)
        elif self._mode == SAMPLE_REVOLUTION:
            self._clock[kernel.CLOCK_T_NEXT] = t
            self._schedule_revolution(self._phase)

    # --- integration ----------------------------------------------------------------------
    def advance_to(self, t: float, samples: SampleBuffer | None = None) -> bool:
        """Integrate to time t [s] (>= now).  Samples (per :meth:`set_sampling`) go into
        ``samples`` after its ``count`` entries; returns False if it filled before t (call
        again with room to continue), True when t was reached."""
        t_end = float(t)
        if not (math.isfinite(t_end) and t_end >= self.t):
            raise ValueError(f"t: must be finite and >= the current time {self.t!r} s, got {t!r}")
        sampling = samples is not None and self._mode != SAMPLE_NONE
        plan = kernel.SamplePlan(mode=self._mode if sampling else SAMPLE_NONE, dt=self._sample_dt)
        status = kernel.integrate_kernel(system=self._arrays, control=self._control, trajectory=self._trajectory,
                                         t_end=t_end, plan=plan,
                                         samples=samples.kernel_view if sampling else self._no_samples,
                                         work=self._work)
        if not sampling and self._mode != SAMPLE_NONE:
            self._resync_samples()
        if status == STATUS_NON_FINITE or not np.all(np.isfinite(self._y)):
            raise IntegrationError(f"integration diverged at t = {self.t:.6g} s: the state is no longer finite")
        if status == STATUS_STEP_TOO_SMALL:
            raise IntegrationError(f"step size underflow at t = {self.t:.6g} s (h = {self.h:.3g} s)")
        return status == STATUS_DONE

    def advance(self, dt: float, samples: SampleBuffer | None = None) -> bool:
        """Integrate over dt [s] (>= 0); see :meth:`advance_to`."""
        dt = float(dt)
        if not (math.isfinite(dt) and dt >= 0.0):
            raise ValueError(f"dt: must be finite and >= 0, got {dt!r}")
        return self.advance_to(self.t + dt, samples)

    def point_motion(self, out: np.ndarray | None = None) -> np.ndarray:
        """(3, 6) motion of midspan, upper and lower stabilizer now: ux, uy [m], vx, vy [m/s]
        and the wellbore contact force fx, fy [N] (spring + friction; 0 out of contact and at
        midspan), written into ``out`` (float64, C order) when given."""
        out = np.zeros((N_POINTS, len(POINT_COLUMNS))) if out is None else out
        point_motion(self._y, self.omega, self._flags, self._arrays, out)
        return out

    def points(self) -> dict[str, np.ndarray]:
        """``"<point>_displacement"`` [m] and ``"<point>_velocity"`` [m/s] now (new arrays)."""
        return self.system.points(self.z)

    # --- properties -----------------------------------------------------------------------
    @property
    def t(self) -> float:
        return float(self._clock[kernel.CLOCK_T])

    @property
    def h(self) -> float:
        return float(self._clock[kernel.CLOCK_H])

    @h.setter
    def h(self, value: float) -> None:
        self._clock[kernel.CLOCK_H] = float(value)

    @property
    def rpm(self) -> float:
        return self._rpm

    @property
    def omega(self) -> float:
        return rpm_to_rad_s(self._rpm)

    @property
    def z(self) -> np.ndarray:
        view = self._y[:self._nz]
        view.flags.writeable = False
        return view

    @property
    def flags(self) -> np.ndarray:
        view = self._flags[:]
        view.flags.writeable = False
        return view

    @property
    def eta(self) -> np.ndarray:
        return self._y[self._nz:].reshape(self.system.tangent_size, self._k)

    @property
    def steps(self) -> int:
        return int(self._stats[ST_STEPS])

    @property
    def rejected(self) -> int:
        return int(self._stats[ST_REJECTED])

    @property
    def events(self) -> int:
        return int(self._stats[ST_EVENTS])

    @property
    def rhs_evaluations(self) -> int:
        return int(self._stats[ST_RHS])

    @property
    def contact_time(self) -> np.ndarray:
        return self._stats[ST_CONTACT_UPPER:ST_CONTACT_LOWER + 1].copy()

    @property
    def stats(self) -> dict[str, float]:
        return {"steps": self.steps, "rejected_steps": self.rejected, "contact_events": self.events,
                "rhs_evaluations": self.rhs_evaluations, "contact_time_upper_s": float(self._stats[ST_CONTACT_UPPER]),
                "contact_time_lower_s": float(self._stats[ST_CONTACT_LOWER])}

    @property
    def state(self) -> IntegratorState:
        return IntegratorState(self.t, self._y[:self._nz].copy(), self._flags.copy(), self.h, self._stats.copy())


# ---------------------------------------------------------------------------------------------
# simulate: a span at constant rpm
# ---------------------------------------------------------------------------------------------
def radial_amplitude(xy: np.ndarray, last_fraction: float = 1.0) -> float | None:
    """Largest radial displacement [m] of (samples, 2) over their last fraction (None if empty)."""
    if len(xy) == 0:
        return None
    start = int(len(xy) * (1.0 - last_fraction))
    return float(np.max(np.hypot(xy[start:, 0], xy[start:, 1])))


@dataclass
class SimulationResult:
    """Samples of a run: times [s], modal states (2N+1 each) and the physical point motion."""

    t: np.ndarray
    states: np.ndarray
    points: dict[str, np.ndarray]
    final: IntegratorState
    rpm: float
    wall_time_s: float
    stats: dict[str, float]
    contact_flags: np.ndarray       # (n, 2) contact state of each stabilizer at each sample
    truncated: bool = False         # True when sampling stopped at max_samples

    @property
    def sim_time_s(self) -> float:
        return float(self.stats["sim_time_s"])

    def amplitude(self, name: str = "midspan_displacement", last_fraction: float = 1.0) -> float:
        """Largest radial displacement [m] over the last fraction of the samples (nan if none)."""
        value = radial_amplitude(self.points[name], last_fraction)
        return float("nan") if value is None else value


def simulate(system: ModalSystem, rpm: float, duration_s: float | None = None,
             revolutions: float | None = None, state: IntegratorState | None = None,
             sampling: str = "rate", sample_rate_hz: float = 100.0, phase_rad: float = 0.0,
             max_samples: int = 50_000_000) -> SimulationResult:
    """Integrate the modal model at constant ``rpm`` [rev/min] for a span and return the samples.

    Parameters
    ----------
    duration_s, revolutions : the span [s] or [rev]; give exactly one.
    state : IntegratorState, optional -- start; updated in place to the end state.
    sampling : ``"steps"`` (every accepted step), ``"rate"`` (``sample_rate_hz`` [Hz], dense
        output), ``"revolution"`` (when the spindle angle passes ``phase_rad`` [rad] mod 2 pi) or
        ``"none"`` (final state only).
    max_samples : at most this many samples are kept; beyond it the run goes on to the end of the
        span unsampled, ``result.truncated`` is True and a RuntimeWarning says so.
    """
    rpm = check_rpm(rpm)
    omega = rpm_to_rad_s(rpm)
    if (duration_s is None) == (revolutions is None):
        raise ValueError("simulate: give exactly one of duration_s and revolutions")
    span = float(duration_s) if duration_s is not None else float(revolutions) * TWO_PI / omega
    if not (math.isfinite(span) and span >= 0.0):
        raise ValueError(f"duration_s: must be finite and >= 0, got {span!r}")
    state = new_state(system) if state is None else state
    stepper = Stepper(system, rpm, state)
    stepper.set_sampling(sampling, rate_hz=sample_rate_hz, phase_rad=phase_rad)
    t0, t_end = stepper.t, stepper.t + span
    wall0 = time.perf_counter()
    chunks, truncated = _sample_span(stepper, t_end, _chunk_size(sampling, stepper, span), max_samples)
    wall = time.perf_counter() - wall0
    state.t, state.h = stepper.t, stepper.h
    state.z[:], state.flags[:] = stepper.z, stepper.flags
    delta = stepper._stats - state.stats
    state.stats[:] = stepper._stats
    t = np.concatenate([c.t[:c.count] for c in chunks]) if chunks else np.zeros(0)
    zs = np.concatenate([c.z[:c.count] for c in chunks]) if chunks else np.zeros((0, system.state_size))
    flags = (np.concatenate([c.flags[:c.count] for c in chunks]) if chunks
             else np.zeros((0, N_STABILIZERS), dtype=np.int64))
    sim_time = stepper.t - t0
    stats = {"sim_time_s": sim_time, "steps": delta[ST_STEPS], "rejected_steps": delta[ST_REJECTED],
             "contact_events": delta[ST_EVENTS], "rhs_evaluations": delta[ST_RHS],
             "contact_fraction_upper": delta[ST_CONTACT_UPPER] / sim_time if sim_time > 0 else 0.0,
             "contact_fraction_lower": delta[ST_CONTACT_LOWER] / sim_time if sim_time > 0 else 0.0}
    return SimulationResult(t, zs, system.points(zs), state, rpm, wall, stats, flags, truncated)


def _chunk_size(sampling: str, stepper: Stepper, span: float) -> int:
    """Samples per buffer: the whole span for rate/revolution sampling, STEP_CHUNK per chunk of steps."""
    if sampling == "steps":
        return STEP_CHUNK
    if sampling in ("rate", "revolution"):
        return int(span / stepper._sample_dt) + 2
    return 0


def _sample_span(stepper: Stepper, t_end: float, chunk: int, max_samples: int) -> tuple[list, bool]:
    """Advance to t_end filling buffers of ``chunk`` samples, at most ``max_samples`` in all."""
    chunks: list[SampleBuffer] = []
    total = 0
    while chunk > 0:
        room = min(chunk, max_samples - total)
        if room <= 0:
            warnings.warn(f"simulate: sampling stopped at max_samples = {max_samples} "
                          f"(t = {stepper.t:.6g} s of {t_end:.6g} s); the run went on unsampled",
                          RuntimeWarning, stacklevel=3)
            stepper.advance_to(t_end)
            return chunks, True
        buffer = SampleBuffer(room, stepper.system.state_size)
        done = stepper.advance_to(t_end, buffer)
        chunks.append(buffer)
        total += buffer.count
        if done:
            return chunks, False
    stepper.advance_to(t_end)
    return chunks, False


def simulate_physical(cfg: ModelConfig, rpm: float, duration_s: float, sample_rate_hz: float = 100.0,
                      rtol: float = 1e-6, atol: float = 1e-9, method: str = "BDF"):
    """The full physical-coordinate model (all free DOFs) with one of scipy's implicit solvers.

    Returns (t, states, points).  The contact state is read off the displacement in every
    evaluation (the solver's step control handles the kink).  The solver gets the full
    analytic Jacobian (linear part plus the point-force Jacobians), so its Newton iterations
    converge through impacts.  BDF is the default: it factors real matrices only, whereas
    Radau's complex LU is far slower with a multi-threaded BLAS; ``method="Radau"`` is kept.
    """
    import scipy.integrate

    rpm = check_rpm(rpm)
    omega = rpm_to_rad_s(rpm)
    phys = PhysicalSystem(cfg)
    y0 = np.zeros(2 * phys.n + 1)
    t_eval = np.arange(0.0, duration_s, 1.0 / sample_rate_hz)
    sol = scipy.integrate.solve_ivp(lambda t, y: phys.rhs(t, y, omega), (0.0, duration_s), y0,
                                    method=method, t_eval=t_eval, rtol=rtol, atol=atol,
                                    jac=lambda t, y: phys.jacobian(t, y, omega))
    if not sol.success:
        raise IntegrationError(f"physical model integration failed: {sol.message}")
    states = sol.y.T
    return sol.t, states, phys.points(states)
