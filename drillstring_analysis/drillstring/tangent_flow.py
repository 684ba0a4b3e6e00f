"""The drill-collar modal model as a :class:`TangentFlow` for the Lyapunov estimator.

The state is the simulator's modal state ``z = [y, y', theta]`` followed by the two contact
flags (1.0 in contact), so a shadowing estimator uses the simulator's own contact state at a
received sample instead of guessing it from a gap that is zero to rounding; the tangent space is
the 2 N_r modal coordinates and velocities (the driven spindle angle carries no perturbation).
State and tangent vectors are advanced together by one :class:`~drillstring_sim.integration.stepper.Stepper`
(compiled Dormand-Prince with contact event location and the analytic force Jacobians).
"""
from __future__ import annotations

import numpy as np

from drillstring_sim.dynamics.modal_system import ModalSystem
from drillstring_sim.integration import stepper as integrator

from drillstring_analysis.chaos.lyapunov import TangentFlow

#: Samples per buffer when ``record_steps`` is on.
RECORD_CHUNK = 4096


class DrillstringTangentFlow(TangentFlow):
    """Advance the modal state and tangent vectors at spindle speed ``rpm`` [rev/min].

    Every call loads the given state into one Stepper (no allocation beyond the returned state
    vector), so a batch run that passes back the state it got continues exactly, and a
    streaming estimator's received samples cost no more.  :meth:`set_rpm` follows a change of
    spindle speed.  The returned tangent vectors are a view of the flow's buffer, valid until
    the next call (copy them to keep them).
    """

    def __init__(self, system: ModalSystem, rpm: float):
        self.system = system
        self.dim = system.tangent_size
        self.stepper = integrator.Stepper(system, rpm)
        self._n = system.state_size
        #: Set to keep every accepted step's time and [z, flags] (tests, streaming reproduction).
        self.record_steps = False
        self.recorded_t: list[np.ndarray] = []
        self.recorded_z: list[np.ndarray] = []
        self._record = integrator.SampleBuffer(RECORD_CHUNK, self._n)

    @property
    def rpm(self) -> float:
        return self.stepper.rpm

    @property
    def omega(self) -> float:
        """Spindle speed [rad/s]."""
        return self.stepper.omega

    def set_rpm(self, rpm: float) -> None:
        """Spindle speed [rev/min] of the following calls."""
        self.stepper.set_rpm(rpm)

    def pack(self, state: integrator.IntegratorState) -> np.ndarray:
        """The flow's state vector: modal state z followed by the contact flags (0.0/1.0)."""
        return np.concatenate([state.z, state.flags.astype(float)])

    def unpack(self, x: np.ndarray, t: float) -> integrator.IntegratorState:
        """An integrator state from x = z (flags derived from the gap) or z + flags."""
        x = np.asarray(x, dtype=float)
        state = integrator.new_state(self.system, x[:self._n], t)
        if x.size == self._n + integrator.N_STABILIZERS:
            state.flags[:] = np.rint(x[self._n:]).astype(np.int64)
        elif x.size != self._n:
            raise ValueError(f"state: expected {self._n} or {self._n + integrator.N_STABILIZERS} values, "
                             f"got {x.size}")
        return state

    def _load(self, t: float, x: np.ndarray, dt: float) -> None:
        """Put (t, x) into the stepper: z, and the flags from x or from the gaps."""
        x = np.asarray(x, dtype=float)
        flags = x[self._n:] if x.size == self._n + integrator.N_STABILIZERS else None
        if flags is None and x.size != self._n:
            raise ValueError(f"state: expected {self._n} or {self._n + integrator.N_STABILIZERS} values, "
                             f"got {x.size}")
        self.stepper.set_state(x[:self._n], t, None if flags is None else np.rint(flags))
        # Try the whole span as the first step (the kernel caps it at its maximum step): a
        # stream fed every step of a batch run then repeats the batch's own accepted steps.
        self.stepper.h = max(self.stepper.h, dt)

    def _run(self, t_end: float) -> None:
        """Integrate to t_end; with ``record_steps`` on, keep every accepted step."""
        stepper = self.stepper
        if not self.record_steps:
            stepper.advance_to(t_end)
            return
        stepper.set_sampling("steps")
        buffer = self._record
        done = False
        while not done:
            # Slot 0 holds the start state: the kernel corrects its contact flags when they
            # switch before the first step, and the last recorded sample (the same time and
            # state) must then carry them too, so a replay from it takes the same step.
            buffer.count = 1
            buffer.t[0], buffer.z[0], buffer.flags[0] = stepper.t, stepper.z, stepper.flags
            done = stepper.advance_to(t_end, buffer)
            n = buffer.count
            previous = next((z for z in reversed(self.recorded_z) if len(z)), None)
            if previous is not None and np.array_equal(previous[-1, :self._n], buffer.z[0]):
                previous[-1, self._n:] = buffer.flags[0]
            self.recorded_t.append(buffer.t[1:n].copy())
            self.recorded_z.append(np.hstack([buffer.z[1:n], buffer.flags[1:n].astype(float)]))
        stepper.set_sampling("none")

    def _state_vector(self) -> np.ndarray:
        out = np.empty(self._n + integrator.N_STABILIZERS)
        out[:self._n] = self.stepper.z
        out[self._n:] = self.stepper.flags
        return out

    def advance(self, t: float, x: np.ndarray, Q: np.ndarray, dt: float) -> tuple[np.ndarray, np.ndarray]:
        """State x (z or z + flags) and tangent vectors Q (2N, k) over [t, t + dt] [s]."""
        self._load(t, x, dt)
        self.stepper.set_tangent_vectors(Q)
        self._run(t + dt)
        return self._state_vector(), self.stepper.eta

    def advance_state(self, t: float, x: np.ndarray, dt: float) -> np.ndarray:
        """The state alone over [t, t + dt] [s]."""
        self._load(t, x, dt)
        self.stepper.set_tangent_vectors(None)
        self._run(t + dt)
        return self._state_vector()
