"""The drill-collar modal model as a :class:`TangentFlow` for the Lyapunov estimator.

The state is the simulator's modal state ``z = [y, y', theta]`` followed by the two contact
flags (1.0 in contact), so a shadowing estimator uses the simulator's own contact state at a
received sample instead of guessing it from a gap that is zero to rounding; the tangent space is the
2 N_r modal coordinates and velocities (the driven spindle angle carries no perturbation).
State and tangent vectors are advanced together by the compiled Dormand-Prince kernel with
contact event location (:mod:`drillstring_sim.integrator`), using the analytic Jacobian of the
contact, friction, drag and damper forces.
"""
from __future__ import annotations

import numpy as np

from drillstring_sim import integrator
from drillstring_sim.dynamics import ModalSystem

from .lyapunov_estimator import TangentFlow


class DrillstringTangentFlow(TangentFlow):
    """Advance the modal state and tangent vectors at a fixed spindle speed ``rpm``.

    The contact flags are carried from one call to the next when the call starts where the
    previous one ended (the batch estimator); for any other start (the streaming estimator
    shadowing received states) they are re-derived from the displacement.
    """

    def __init__(self, system: ModalSystem, rpm: float):
        self.system = system
        self.rpm = integrator.check_rpm(rpm)
        self.omega = integrator.rpm_to_rad_s(self.rpm)
        self.dim = system.tangent_size
        self._work: dict[int, integrator.Workspace] = {}
        self._last: integrator.IntegratorState | None = None
        #: Set to keep every accepted step's time and state (tests, streaming reproduction).
        self.record_steps = False
        self.recorded_t: list[np.ndarray] = []
        self.recorded_z: list[np.ndarray] = []

    def pack(self, state: integrator.IntegratorState) -> np.ndarray:
        """The flow's state vector: modal state z followed by the contact flags (0.0/1.0)."""
        return np.concatenate([state.z, state.flags.astype(float)])

    def unpack(self, x: np.ndarray, t: float) -> integrator.IntegratorState:
        """An integrator state from x = z (flags derived from the gap) or z + flags."""
        x = np.asarray(x, dtype=float)
        n = self.system.state_size
        state = integrator.new_state(self.system, x[:n], t)
        if x.size == n + integrator.N_STABILIZERS:
            state.flags[:] = np.rint(x[n:]).astype(np.int64)
        elif x.size != n:
            raise ValueError(f"state: expected {n} or {n + integrator.N_STABILIZERS} values, got {x.size}")
        return state

    def _state_at(self, t: float, x: np.ndarray, dt: float) -> integrator.IntegratorState:
        last = self._last
        if last is not None and abs(last.t - t) <= 1e-12 * max(1.0, abs(t)) and np.array_equal(self.pack(last), x):
            state = last
        else:
            state = self.unpack(x, t)
        # Try the whole span as the first step (the kernel caps it at its maximum step): a
        # stream fed every step of a batch run then repeats the batch's own accepted steps,
        # whatever the step controller's memory suggested.
        state.h = max(state.h, dt)
        return state

    def _workspace(self, k: int) -> integrator.Workspace:
        if k not in self._work:
            self._work[k] = integrator.Workspace(self.system, k)
        return self._work[k]

    def _run(self, state: integrator.IntegratorState, t_end: float, eta: np.ndarray | None) -> None:
        """Integrate in place; with ``record_steps`` on, keep every accepted step's (t, z)."""
        k = 0 if eta is None else eta.shape[1]
        if not self.record_steps:
            integrator.advance(self.system, state, self.omega, t_end, eta=eta, work=self._workspace(k))
            return
        while True:
            out_t, out_z = np.zeros(4096), np.zeros((4096, self.system.state_size))
            out_f = np.zeros((4096, integrator.N_STABILIZERS), dtype=np.int64)
            # Slot 0 holds the start state: the kernel corrects its contact flags when they
            # switch before the first step, and the last recorded sample (the same time and
            # state) must then carry them too, so a replay from it takes the same step.
            out_t[0], out_z[0], out_f[0] = state.t, state.z, state.flags
            n, _, status = integrator.advance(self.system, state, self.omega, t_end, eta=eta,
                                              work=self._workspace(k), sample_mode=integrator.SAMPLE_STEPS,
                                              out_t=out_t, out_z=out_z, out_f=out_f, n_out=1)
            previous = next((z for z in reversed(self.recorded_z) if len(z)), None)
            if previous is not None and np.array_equal(previous[-1, :-integrator.N_STABILIZERS], out_z[0]):
                previous[-1, -integrator.N_STABILIZERS:] = out_f[0]
            self.recorded_t.append(out_t[1:n])
            self.recorded_z.append(np.hstack([out_z[1:n], out_f[1:n].astype(float)]))
            if status != integrator.STATUS_BUFFER_FULL:
                return

    def advance(self, t: float, x: np.ndarray, Q: np.ndarray, dt: float) -> tuple[np.ndarray, np.ndarray]:
        state = self._state_at(t, x, dt)
        eta = np.array(Q, dtype=float, order="C")
        self._run(state, t + dt, eta)
        self._last = state
        return self.pack(state), eta

    def advance_state(self, t: float, x: np.ndarray, dt: float) -> np.ndarray:
        state = self._state_at(t, x, dt)
        self._run(state, t + dt, None)
        self._last = state
        return self.pack(state)
