"""Starts on the default model's attractors, computed once per test process and shared.

A test that integrates chaotic motion must not depend on the last bits of one orbit (another
CPU, BLAS kernel or numba build rounds differently and the orbit amplifies it).  Such a test
runs from :func:`perturbed_starts` -- the settled state and copies of it scaled by 1 + i 1e-9 --
asserts what must hold for every one of them, and carries ``@pytest.mark.chaotic``.

Starts 1e-9 apart only separate after ln(1e9)/lambda ~ 40 s at 55 rpm: a shorter test sees one
orbit segment three times.  A test that asserts a statistic of a short segment (when a flag sets,
say) runs from :func:`attractor_starts` instead: points ATTRACTOR_SPACING_S apart along the orbit.
"""
from __future__ import annotations

import functools

import numpy as np

from drillstring_sim.dynamics.modal_system import ModalSystem
from drillstring_sim.integration import stepper
from drillstring_sim.model.config import ModelConfig

#: Revolutions from rest to the attractor (the thesis settles 2000; 300 are far past the
#: transient at 45 and 55 rpm, and these starts only have to lie on the attractor).
SETTLE_REVOLUTIONS = 300.0
#: Relative size of the perturbation between the starts of a chaotic test.
PERTURBATION = 1e-9
#: Starts per chaotic test.
N_STARTS = 3
#: Time [s] between the starts of attractor_starts: ~20 e-folds at 55 rpm (lambda ~ 0.5 1/s), so
#: the segments that follow them are unrelated.
ATTRACTOR_SPACING_S = 37.0


@functools.lru_cache(maxsize=None)
def default_system() -> ModalSystem:
    return ModalSystem.from_config(ModelConfig())


@functools.lru_cache(maxsize=None)
def _settled(rpm: float) -> stepper.IntegratorState:
    return stepper.simulate(default_system(), rpm, revolutions=SETTLE_REVOLUTIONS, sampling="none").final


def settled(rpm: float) -> stepper.IntegratorState:
    """The default model after SETTLE_REVOLUTIONS from rest at ``rpm`` (a copy: callers may
    advance it)."""
    return _settled(float(rpm)).copy()


def perturbed(state: stepper.IntegratorState, factor: float) -> stepper.IntegratorState:
    """A copy of ``state`` with its modal coordinates and rates scaled by ``factor`` (spindle
    angle, time, contact flags and step size kept)."""
    out = state.copy()
    n = len(out.z) - 1
    out.z = np.concatenate([out.z[:n] * factor, out.z[n:]])
    return out


def perturbed_starts(state: stepper.IntegratorState, n: int = N_STARTS,
                     eps: float = PERTURBATION) -> list[stepper.IntegratorState]:
    """``state`` and ``n - 1`` copies scaled by 1 + i eps: starts that differ at the eps level."""
    return [perturbed(state, 1.0 + i * eps) for i in range(n)]


@functools.lru_cache(maxsize=None)
def _attractor_starts(rpm: float, n: int) -> tuple[stepper.IntegratorState, ...]:
    starts = [_settled(rpm)]
    for _ in range(n - 1):
        starts.append(stepper.simulate(default_system(), rpm, duration_s=ATTRACTOR_SPACING_S,
                                          state=starts[-1].copy(), sampling="none").final)
    return tuple(starts)


def attractor_starts(rpm: float, n: int = N_STARTS) -> list[stepper.IntegratorState]:
    """The settled state at ``rpm`` and the states ATTRACTOR_SPACING_S, 2 ATTRACTOR_SPACING_S, ...
    later on the same orbit (copies): starts on the attractor whose next minutes are unrelated."""
    return [s.copy() for s in _attractor_starts(float(rpm), n)]


#: Relative agreement of the streaming and batch estimates of lambda fed one trajectory.
STREAM_VS_BATCH_RTOL = 1e-4


def assert_stream_equals_batch(stream_history: np.ndarray, batch) -> None:
    """The streaming estimator fed every accepted step of a batch run gives the batch's lambda.

    Both integrate the tangent vector along the same (received) states, so the orbit's chaos
    does not separate them (the tangent directions converge); what differs is the rounding of
    dt = t[k] - t[k-1] against the batch's own step and what the step controller makes of it,
    local errors that add up linearly.  Measured at 55 rpm over 100 intervals: up to 3e-10
    (final) and 7e-9 (history) relative on three starts, with OPENBLAS_CORETYPE unset and
    Haswell (two different orbits).  The stale-flag bug this guards against gave 1e-3, a core
    that thinned two event steps 2 us apart 1.6e-6 (final) and 1e-2 (history); lambda's own
    95 % half-width after 100 intervals is ~0.5 1/s.
    """
    scale = abs(batch.exponents[0])
    assert abs(stream_history[-1] - batch.exponents[0]) < STREAM_VS_BATCH_RTOL * scale
    assert np.max(np.abs(stream_history - batch.history[:len(stream_history), 0])) < STREAM_VS_BATCH_RTOL * scale


def rest_starts(system: ModalSystem, n: int = N_STARTS, eps: float = PERTURBATION) -> list[np.ndarray]:
    """Modal states at rest but for the first coordinate, i eps (the coordinates are O(1) on the
    55 rpm attractor, ~1.8 at most): starts from rest that differ at the eps level."""
    starts = []
    for i in range(n):
        z = system.initial_state()
        z[0] = i * eps
        starts.append(z)
    return starts
