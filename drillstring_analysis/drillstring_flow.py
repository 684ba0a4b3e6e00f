"""The drill-collar modal model as a :class:`TangentFlow` for the Lyapunov estimator.

The state is the simulator's modal state ``z = [y, y', theta]``; the tangent space is the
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

    def _state_at(self, t: float, x: np.ndarray) -> integrator.IntegratorState:
        last = self._last
        if last is not None and abs(last.t - t) <= 1e-12 * max(1.0, abs(t)) and np.array_equal(last.z, x):
            return last
        return integrator.new_state(self.system, x, t)

    def _workspace(self, k: int) -> integrator.Workspace:
        if k not in self._work:
            self._work[k] = integrator.Workspace(self.system, k)
        return self._work[k]

    def advance(self, t: float, x: np.ndarray, Q: np.ndarray, dt: float) -> tuple[np.ndarray, np.ndarray]:
        state = self._state_at(t, x)
        eta = np.array(Q, dtype=float, order="C")
        integrator.advance(self.system, state, self.omega, t + dt, eta=eta, work=self._workspace(eta.shape[1]))
        self._last = state
        return state.z.copy(), eta

    def advance_state(self, t: float, x: np.ndarray, dt: float) -> np.ndarray:
        state = self._state_at(t, x)
        integrator.advance(self.system, state, self.omega, t + dt, work=self._workspace(0))
        self._last = state
        return state.z.copy()
