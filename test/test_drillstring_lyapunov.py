"""Lyapunov exponents of the drill-collar model: Jacobians, tangent flow, thesis operating points,
and the streaming estimator on the drillstring (thesis §2.5, §4.1, Figs. 4.15/4.16).

Numbers measured when these tests were written (default model, this machine) are quoted in
the comments next to the thresholds.
"""
from __future__ import annotations

import functools

import numpy as np
import pytest

from drillstring_sim.dynamics import forces
from drillstring_sim.dynamics.modal_system import ModalSystem, modal_jacobian, modal_rhs
from drillstring_sim.integration import stepper as integrator
from drillstring_sim.model.config import ModelConfig

from drillstring_analysis.chaos import poincare
from drillstring_analysis.chaos.lyapunov import LyapunovAccumulator, StreamingLyapunov, lyapunov_spectrum
from drillstring_analysis.drillstring.operating_point import AnalysisSettings, analyse_point
from drillstring_analysis.drillstring.tangent_flow import DrillstringTangentFlow

import orbits

RPM_CHAOTIC = 55.0
RPM_PERIODIC = 45.0


def interval_s(rpm: float, revolutions: float = 0.1) -> float:
    """Delta t = 0.1 revolution [s] (thesis default)."""
    return revolutions * 60.0 / rpm


@pytest.fixture(scope="module")
def system() -> ModalSystem:
    return ModalSystem.from_config(ModelConfig())


@pytest.fixture
def settled_55() -> integrator.IntegratorState:
    """The default model on its 55-rpm (chaotic) attractor (shared by the session)."""
    return orbits.settled(RPM_CHAOTIC)


# --- Jacobians ---------------------------------------------------------------------------------

def point_state(system: ModalSystem, rpm: float, contact: bool, friction_velocity: str):
    """A modal state with prescribed midspan/stabilizer motion (least squares over the modes).

    In contact both stabilizers press 30 % / 20 % beyond the clearance, out of contact they sit
    at 40 % / 50 % of it.  The tangential stabilizer velocity puts the friction's tanh argument
    at +-0.6 (whirl speed, or slip velocity r*whirl + R*Omega), where its derivative matters.
    """
    s0 = system.cfg.clearance
    omega = integrator.rpm_to_rad_s(rpm)
    maps = np.vstack([system.midspan_map, system.stabilizer_maps[0], system.stabilizer_maps[1]])
    radius = [1.3 * s0, 1.2 * s0] if contact else [0.4 * s0, 0.5 * s0]
    angle = [0.7, 2.1]
    disp = [np.array([0.6 * s0, -0.3 * s0])]
    vel = [np.array([0.05, 0.02])]
    for s in range(2):
        e_r = np.array([np.cos(angle[s]), np.sin(angle[s])])
        e_t = np.array([-e_r[1], e_r[0]])
        sign = 1.0 if s == 0 else -1.0
        if friction_velocity == "whirl":
            v_t = 0.6 * sign * system.cfg.friction_whirl_scale * radius[s]
        else:
            v_t = -system.cfg.stabilizer_radius * omega + 0.6 * sign * system.cfg.friction_slip_scale
        disp.append(radius[s] * e_r)
        vel.append(0.01 * e_r + v_t * e_t)
    y = np.linalg.lstsq(maps, np.concatenate(disp), rcond=None)[0]
    v = np.linalg.lstsq(maps, np.concatenate(vel), rcond=None)[0]
    return np.concatenate([y, v, [0.4]]), omega


def central_difference(f, x: np.ndarray, n_cols: int, step_of) -> np.ndarray:
    cols = []
    for j in range(n_cols):
        eps = step_of(j)
        xp, xm = x.copy(), x.copy()
        xp[j] += eps
        xm[j] -= eps
        cols.append((f(xp) - f(xm)) / (2.0 * eps))
    return np.column_stack(cols)


@pytest.mark.parametrize("drag_law", ["velocity_squared", "printed"])
@pytest.mark.parametrize("friction_velocity", ["whirl", "slip"])
@pytest.mark.parametrize("contact", [True, False], ids=["in_contact", "out_of_contact"])
def test_modal_jacobian_matches_finite_differences(contact, friction_velocity, drag_law):
    cfg = ModelConfig(friction_velocity=friction_velocity, drag_law=drag_law)
    system = ModalSystem.from_config(cfg)
    n = system.n_modes
    z, omega = point_state(system, RPM_CHAOTIC, contact, friction_velocity)
    gaps = [np.hypot(*(system.stabilizer_maps[s] @ z[:n])) - cfg.clearance for s in range(2)]
    assert all(g > 0 for g in gaps) if contact else all(g < 0 for g in gaps)
    # Fixed flags: the finite differences must evaluate the same smooth field as the Jacobian.
    flags = np.array([1, 1] if contact else [0, 0], dtype=np.int64)
    out = np.zeros(system.state_size)

    def rhs(zz):
        modal_rhs(zz, omega, flags, system.arrays, out)
        return out[:2 * n].copy()

    y_scale, v_scale = np.max(np.abs(z[:n])), np.max(np.abs(z[n:2 * n]))
    jac_fd = central_difference(rhs, z, 2 * n, lambda j: 1e-6 * (y_scale if j < n else v_scale))
    jac = modal_jacobian(system, z, omega, flags)
    # Measured 1e-11 .. 8e-10.
    assert np.linalg.norm(jac - jac_fd) < 1e-6 * np.linalg.norm(jac)


@pytest.mark.parametrize("drag_law", ["velocity_squared", "printed"])
@pytest.mark.parametrize("friction_velocity", ["whirl", "slip"])
def test_point_force_jacobians_match_finite_differences(friction_velocity, drag_law):
    # The modal Jacobian's norm is dominated by the contact stiffness, so check each point
    # force's own 2x2 blocks against its own size too (drag and friction are small there).
    cfg = ModelConfig(friction_velocity=friction_velocity, drag_law=drag_law)
    system = ModalSystem.from_config(cfg)
    n = system.n_modes
    z, omega = point_state(system, RPM_CHAOTIC, True, friction_velocity)
    p = system.params
    for k, phi in enumerate([system.midspan_map, *system.stabilizer_maps]):
        u, v = phi @ z[:n], phi @ z[n:2 * n]
        state = np.concatenate([u, v])
        if k == 0:
            def force(s):
                return np.array(forces.midspan_force(s[0], s[1], s[2], s[3], z[-1], omega, p))
            du, dv = np.zeros((2, 2)), np.zeros((2, 2))
            forces.midspan_jacobian(*state, p, du, dv)
        else:
            def force(s):
                return np.array(forces.stabilizer_force(s[0], s[1], s[2], s[3], omega, True, p))
            du, dv = np.zeros((2, 2)), np.zeros((2, 2))
            forces.stabilizer_jacobian(*state, omega, True, p, du, dv)
        scale = [np.max(np.abs(u))] * 2 + [np.max(np.abs(v))] * 2
        jac_fd = central_difference(force, state, 4, lambda j: 1e-6 * scale[j])
        jac = np.hstack([du, dv])
        assert np.linalg.norm(jac) > 0.0
        assert np.linalg.norm(jac - jac_fd) < 1e-6 * np.linalg.norm(jac), f"point {k}"


# --- tangent flow vs finite-difference trajectories --------------------------------------------

def tangent_vs_finite_differences(system, x0, t0, span, eps_rel):
    """(eta with Q = I, central differences of the flow map) over ``span`` seconds."""
    m = system.tangent_size
    n = system.n_modes
    flow = DrillstringTangentFlow(system, RPM_CHAOTIC)
    _, eta = flow.advance(t0, x0, np.eye(m), span)
    y_scale, v_scale = np.max(np.abs(x0[:n])), np.max(np.abs(x0[n:2 * n]))

    def phi(x):       # a fresh flow each time: no state carried between the runs
        return DrillstringTangentFlow(system, RPM_CHAOTIC).advance_state(t0, x, span)[:m]

    fd = central_difference(phi, x0, m, lambda j: eps_rel * (y_scale if j < n else v_scale))
    return eta, fd


def test_tangent_integration_matches_finite_difference_trajectories_out_of_contact():
    # A tolerance tighter than the default, so the check is about the Jacobian, not the step.
    system = ModalSystem.from_config(ModelConfig(rtol=1e-7, atol=1e-10))
    s0 = system.cfg.clearance
    maps = np.vstack([system.midspan_map, system.stabilizer_maps[0], system.stabilizer_maps[1]])
    u = np.array([0.5, -0.2, 0.3, 0.2, -0.25, 0.3]) * s0
    v = np.array([0.05, 0.03, 0.02, -0.03, -0.02, 0.01])
    z = np.concatenate([np.linalg.lstsq(maps, u, rcond=None)[0],
                        np.linalg.lstsq(maps, v, rcond=None)[0], [0.3]])
    state = integrator.new_state(system, z)
    span = 0.05
    run = integrator.simulate(system, RPM_CHAOTIC, duration_s=span, state=state.copy(), sampling="steps")
    assert run.contact_flags.max() == 0 and state.flags.max() == 0     # out of contact throughout
    eta, fd = tangent_vs_finite_differences(system, DrillstringTangentFlow(system, RPM_CHAOTIC).pack(state),
                                            0.0, span, 1e-5)
    # rtol 1e-7; (rtol 1e-5: measured 8.9e-7 matrix-wise, <= 4.8e-6 per column).
    assert np.linalg.norm(eta - fd) < 1e-5 * np.linalg.norm(fd)
    for j in range(eta.shape[1]):
        assert np.linalg.norm(eta[:, j] - fd[:, j]) < 1e-5 * np.linalg.norm(fd[:, j]), j


def test_tangent_integration_through_contact_events_needs_no_saltation():
    # Both stabilizers pressed beyond the clearance: the collar bounces (6 contact changes in
    # 0.05 s).  The contact force vanishes at r = s0, so the field is continuous there and the
    # tangent vectors carry over each event unchanged; with tight tolerances the tangent flow
    # then equals the finite-difference derivative of the flow map through the events.
    system = ModalSystem.from_config(ModelConfig(rtol=1e-10, atol=1e-13))
    z, _ = point_state(system, RPM_CHAOTIC, True, "whirl")
    state = integrator.new_state(system, z)
    span = 0.05
    run = integrator.simulate(system, RPM_CHAOTIC, duration_s=span, state=state.copy(), sampling="none")
    assert run.stats["contact_events"] >= 4
    eta, fd = tangent_vs_finite_differences(system, DrillstringTangentFlow(system, RPM_CHAOTIC).pack(state),
                                            0.0, span, 1e-6)
    assert np.linalg.norm(eta - fd) < 1e-6 * np.linalg.norm(fd)        # measured 1.1e-8


# --- thesis operating points (Figs. 4.15, 4.16; defaults N_s 2000, N_t 500, 0.1 rev) -----------

THESIS_SETTINGS = AnalysisSettings(spectrum_revolutions=200.0)


@pytest.fixture(scope="module")
def point_45():
    return analyse_point(ModelConfig(), RPM_PERIODIC, THESIS_SETTINGS)


@pytest.fixture(scope="module")
def points_55(system):
    """The thesis's 55 rpm point from three starts at rest 1e-9 apart."""
    return [analyse_point(ModelConfig(), RPM_CHAOTIC, THESIS_SETTINGS, state=integrator.new_state(system, z),
                          system=system) for z in orbits.rest_starts(system)]


@pytest.fixture(scope="module")
def point_55(points_55):
    return points_55[0]


@pytest.mark.slow
def test_45_rpm_is_period_one_with_negative_exponent(point_45):
    # Measured: lambda_max = -0.466 1/s, Poincare spread 9e-7, one 0.7500 Hz peak.
    assert point_45.max_lyapunov < -0.1
    assert point_45.regime == "period-1" and point_45.period == 1
    assert len(point_45.poincare) == THESIS_SETTINGS.poincare_revolutions
    assert poincare.classify_poincare(point_45.poincare).n_clusters == 1     # one fixed point
    assert point_45.poincare_spread < 1e-4
    peaks = point_45.spectrum["peaks"]
    assert len(peaks) == 1                       # a single spike (5 % prominence)
    assert peaks[0]["freq_hz"] == pytest.approx(RPM_PERIODIC / 60.0, abs=0.01)   # 0.75 Hz


@pytest.mark.slow
@pytest.mark.chaotic
@pytest.mark.parametrize("start", range(orbits.N_STARTS))
def test_55_rpm_is_chaotic_with_broad_spectrum(point_45, points_55, start):
    # Thesis (Fig. 4.4, 4.16) states the sign and the broad spectrum.  Measured (bench/thesis_checks.py
    # --part points, from rest): lambda_max = +0.541 1/s, Poincare spread 0.49, breadth 0.21 vs
    # 3.7e-6 at 45 rpm.  Its 95 % interval after 500 intervals never lies below 0 but need not
    # exclude it for every orbit.
    point = points_55[start]
    assert point.max_lyapunov > 0.1 and point.max_lyapunov_ci[1] > 0.0
    assert point.regime == "chaotic"
    assert point.poincare_spread > 0.1
    breadth_45 = point_45.spectrum["breadth"]
    breadth_55 = point.spectrum["breadth"]
    assert breadth_55 > 0.05
    assert breadth_55 > 10.0 * breadth_45


@pytest.mark.slow
@pytest.mark.chaotic
@pytest.mark.parametrize("start", range(orbits.N_STARTS))
def test_orthonormality_record_at_55_rpm(points_55, system, start):
    flow = DrillstringTangentFlow(system, RPM_CHAOTIC)
    res = lyapunov_spectrum(flow, points_55[start].final_state, t0=0.0, n_intervals=200,
                            interval=interval_s(RPM_CHAOTIC), k=4)
    assert len(res.orthonormality_error) == 200
    assert np.max(res.orthonormality_error) < 1e-12           # measured ~7e-16
    assert res.exponents[0] > 0.0
    assert np.all(np.isfinite(res.exponents))


@pytest.mark.slow
def test_full_spectrum_sum_equals_time_average_of_trace(system):
    # All 2N = 20 exponents at 45 rpm: sum lambda_i = (1/T) ln det = (1/T) int tr J dt (Liouville).
    rpm = RPM_PERIODIC
    start = orbits.settled(rpm)
    flow = DrillstringTangentFlow(system, rpm)
    flow.record_steps = True
    x0 = flow.pack(start)
    res = lyapunov_spectrum(flow, x0, t0=start.t, n_intervals=50, interval=interval_s(rpm),
                            k=system.tangent_size)
    times = np.concatenate([[start.t], *flow.recorded_t])
    states = np.vstack([x0[None, :], *flow.recorded_z])
    n = system.state_size
    # Trapezoid over the accepted steps; each step's trace uses the contact flags that step
    # integrated with (those of the sample at its start), so contact switches are not smeared.
    trace_start = np.array([np.trace(modal_jacobian(system, states[k - 1, :n], flow.omega, states[k - 1, n:]))
                            for k in range(1, len(times))])
    trace_end = np.array([np.trace(modal_jacobian(system, states[k, :n], flow.omega, states[k - 1, n:]))
                          for k in range(1, len(times))])
    mean_trace = np.sum(0.5 * (trace_start + trace_end) * np.diff(times)) / (times[-1] - times[0])
    linear_trace = -float(np.sum(system.damping))         # -sum 2 zeta omega = -265.5 1/s
    # The point forces (dampers, drag, friction) add a few per cent, so the check sees them.
    assert abs(mean_trace - linear_trace) > 0.01 * abs(linear_trace)
    # Measured: sum = -271.788, mean trace = -271.786 1/s (relative 8e-6): 1e-4 leaves room for
    # the trapezoid's error over steps with contact switches.
    assert res.exponents.sum() == pytest.approx(mean_trace, rel=1e-4)
    assert np.max(res.orthonormality_error) < 1e-12


# --- streaming vs batch on the drillstring -----------------------------------------------------

def test_kernel_corrects_flags_of_the_sample_where_contact_switches_before_a_step(system):
    # A state clearly out of contact whose upper flag claims contact: the kernel switches the
    # flag before its first step.  The sample already stored at that time (slot 0 of the
    # buffer) must then carry the flags the step used, or a replay from it would integrate
    # the wrong field (the streaming estimator drifted by 1e-3 over 100 intervals from this).
    z, _ = point_state(system, RPM_CHAOTIC, False, "whirl")
    stepper = integrator.Stepper(system, RPM_CHAOTIC)
    stepper.set_state(z, 0.0, np.array([1, 0]))
    stepper.set_sampling("steps")
    buffer = integrator.SampleBuffer(64, system.state_size)
    buffer.t[0], buffer.z[0], buffer.flags[0] = stepper.t, stepper.z, stepper.flags
    buffer.count = 1
    stepper.advance(0.005, buffer)
    assert buffer.count > 1
    assert buffer.flags[0].tolist() == [0, 0]
    assert buffer.flags[:buffer.count].max() == 0


@pytest.mark.chaotic
@pytest.mark.parametrize("start", range(orbits.N_STARTS))
def test_stream_with_three_vectors_across_an_rpm_change_reproduces_the_batch(system, settled_55, start):
    """k = 3 and the spindle going from 55 to 50 rpm after 20 intervals: the streaming estimator,
    fed every accepted step of the batch and told the new rpm when the batch changed it, gives
    the batch's three exponents (measured agreement ~1e-12 relative; the tolerance is that of
    orbits.assert_stream_equals_batch, for the same reasons)."""
    interval, k, switch = interval_s(RPM_CHAOTIC), 3, 20
    state = orbits.perturbed_starts(settled_55)[start]
    flow = DrillstringTangentFlow(system, RPM_CHAOTIC)
    flow.record_steps = True
    x = x0 = flow.pack(state)
    t0 = t = state.t
    acc = LyapunovAccumulator(k, t0)
    Q = np.eye(system.tangent_size)[:, :k]
    for m in range(1, 41):
        if m == switch + 1:
            flow.set_rpm(50.0)
        x, Y = flow.advance(t, x, Q, t0 + m * interval - t)
        Q = acc.renormalise(t0 + m * interval, Y)
        t = t0 + m * interval
    times, states = np.concatenate(flow.recorded_t), np.vstack(flow.recorded_z)
    stream_flow = DrillstringTangentFlow(system, RPM_CHAOTIC)
    stream = StreamingLyapunov(stream_flow, interval=interval, k=k)
    assert stream.feed(t0, x0)
    t_switch = t0 + switch * interval
    for tb, xb in zip(times, states):
        if tb > t_switch + 1e-12 and stream_flow.rpm != 50.0:
            stream_flow.set_rpm(50.0)
        assert stream.feed(tb, xb)
    assert stream.intervals_done == acc.intervals_done == 40
    np.testing.assert_allclose(stream.exponents, acc.exponents, rtol=orbits.STREAM_VS_BATCH_RTOL)
    assert not np.allclose(acc.exponents[0], acc.history[switch - 1][0], rtol=1e-3)   # the rpm mattered


def batch_and_steps(system, state, n_intervals=100):
    """A batch lambda_1 run at 55 rpm from ``state`` and every step it accepted."""
    flow = DrillstringTangentFlow(system, RPM_CHAOTIC)
    flow.record_steps = True
    x0 = flow.pack(state)
    batch = lyapunov_spectrum(flow, x0, t0=state.t, n_intervals=n_intervals,
                              interval=interval_s(RPM_CHAOTIC), k=1)
    return batch, x0, np.concatenate(flow.recorded_t), np.vstack(flow.recorded_z)


@pytest.fixture(scope="module")
def batch_and_steps_55(system):
    """batch_and_steps from each of the perturbed 55 rpm starts, computed once per module."""
    starts = orbits.perturbed_starts(orbits.settled(RPM_CHAOTIC))
    return functools.lru_cache(maxsize=None)(lambda start: (starts[start], *batch_and_steps(system, starts[start])))


@pytest.mark.chaotic
@pytest.mark.parametrize("start", range(orbits.N_STARTS))
def test_stream_fed_every_step_reproduces_the_batch(system, batch_and_steps_55, start):
    state, batch, x0, times, states = batch_and_steps_55(start)
    stream = StreamingLyapunov(DrillstringTangentFlow(system, RPM_CHAOTIC),
                               interval=interval_s(RPM_CHAOTIC), k=1)
    assert stream.feed(state.t, x0)
    assert all(stream.feed(t, x) for t, x in zip(times, states))
    assert stream.rejected_count == 0 and stream.intervals_done == 100
    orbits.assert_stream_equals_batch(stream.history[:, 0], batch)
    np.testing.assert_allclose(stream.history_t, batch.history_t, rtol=0, atol=1e-9)


@pytest.mark.slow
@pytest.mark.chaotic
@pytest.mark.parametrize("start", range(orbits.N_STARTS))
def test_stream_fed_at_50_hz_tracks_the_exponent_of_its_trajectory(system, settled_55, start):
    # A 50-Hz record of a simulate() run (dense output, contact flags per sample) against the
    # same run fed every accepted step.  The latter reproduces the batch estimate along that
    # trajectory (previous test).  The batch from the same start is not the reference here:
    # its step sequence differs (each interval ends on a boundary), and on a chaotic attractor
    # the two trajectories separate completely within a few hundred intervals (state 45 % apart
    # after 500 intervals), and their finite-time exponents differ by 6-30 % at 200-1000 intervals.
    state = orbits.perturbed_starts(settled_55)[start]
    n_intervals = 500
    interval = interval_s(RPM_CHAOTIC)
    span = n_intervals * interval + 0.05
    rate = integrator.simulate(system, RPM_CHAOTIC, duration_s=span, state=state.copy(),
                               sampling="rate", sample_rate_hz=50.0)
    steps = integrator.simulate(system, RPM_CHAOTIC, duration_s=span, state=state.copy(),
                                sampling="steps")
    # Sampling only reads the accepted steps (same code, same inputs, one process): exact.
    np.testing.assert_array_equal(rate.final.z, steps.final.z)
    assert len(steps.t) < 65536                                      # one kernel call

    def streamed(run):
        stream = StreamingLyapunov(DrillstringTangentFlow(system, RPM_CHAOTIC), interval=interval, k=1)
        stream.feed(state.t, DrillstringTangentFlow(system, RPM_CHAOTIC).pack(state))
        for t, z, f in zip(run.t, run.states, run.contact_flags):
            stream.feed(t, np.concatenate([z, f]))
        return stream

    at_50_hz, every_step = streamed(rate), streamed(steps)
    assert at_50_hz.intervals_done == n_intervals and every_step.intervals_done == n_intervals
    assert at_50_hz.rejected_count == 1          # the first sample repeats the start state
    lam_50, lam_steps = at_50_hz.exponents[0], every_step.exponents[0]
    # Measured 0.2599 vs 0.2613 1/s (0.5 %); 0.1-2.2 % at 200-1000 intervals.
    assert lam_steps > 0.1
    assert abs(lam_50 - lam_steps) < 0.05 * abs(lam_steps)


@pytest.mark.chaotic
@pytest.mark.parametrize("start", range(orbits.N_STARTS))
def test_stream_rejects_bad_samples_without_changing_the_estimate(system, batch_and_steps_55, start):
    # Clean and dirty streams get the same samples in one process: their equality is exact by construction.
    state, _, x0, times, states = batch_and_steps_55(start)
    cut = np.searchsorted(times, state.t + 10.5 * interval_s(RPM_CHAOTIC))
    times, states = times[:cut], states[:cut]

    def stream():
        return StreamingLyapunov(DrillstringTangentFlow(system, RPM_CHAOTIC),
                                 interval=interval_s(RPM_CHAOTIC), k=1)

    clean, dirty = stream(), stream()
    clean.feed(state.t, x0)
    dirty.feed(state.t, x0)
    bad_count = 0
    for i, (t, x) in enumerate(zip(times, states)):
        clean.feed(t, x)
        dirty.feed(t, x)
        if i % 97 == 5:
            nan_state = x.copy()
            nan_state[3] = np.nan
            bad = [(t + 1e-4, nan_state),            # NaN in the state
                   (t - 1e-3, x),                    # time going backwards
                   (t, x),                           # time not after the last sample
                   (t + 1e-4, x[:-1]),               # wrong length (22)
                   (t + 1e-4, x[:system.state_size]),  # z without flags: another length
                   (float("nan"), x)]                # NaN time
            for tb, xb in bad:
                before = dirty.exponents.copy(), dirty.intervals_done
                assert dirty.feed(tb, xb) is False
                bad_count += 1
                np.testing.assert_array_equal(dirty.exponents, before[0])
                assert dirty.intervals_done == before[1]
    assert dirty.rejected_count == bad_count > 0
    assert clean.rejected_count == 0
    assert dirty.intervals_done == clean.intervals_done == 10
    np.testing.assert_array_equal(dirty.exponents, clean.exponents)
    np.testing.assert_array_equal(dirty.history, clean.history)
