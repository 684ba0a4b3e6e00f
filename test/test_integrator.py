"""Verification of the compiled integrator (drillstring_sim.integration.stepper).

Against an independent integrator (scipy DOP853), energy conservation through impacts, the
closed-form linear harmonic response, step-halving convergence, the full physical model
(thesis Fig. 4.2), the drillpipe (Fig. 4.6), input validation and divergence, the Stepper and
the sampling modes.  Figures measured when these tests were written are quoted in the
docstrings.
"""
from __future__ import annotations

import math

import numpy as np
import pytest
import scipy.integrate

from drillstring_sim.dynamics.modal_system import ModalSystem, PhysicalSystem, modal_rhs
from drillstring_sim.integration import stepper as integrator
from drillstring_sim.model.config import ModelConfig
from drillstring_sim.model.modal import ModalModel

RPM = 40.0
OMEGA = integrator.rpm_to_rad_s(RPM)          # rad/s
PERIOD = 2.0 * math.pi / OMEGA                # s, one spindle revolution (1.5 s)
DISPLACEMENTS = ("midspan_displacement", "upper_stabilizer_displacement", "lower_stabilizer_displacement")
#: 40 rpm reaches its steady forward whirl after ~15 revolutions (amplitudes constant to 1e-6).
STEADY_REVOLUTIONS = 30
STEADY_WINDOW = 0.2                           # amplitudes over the last 20 % of the samples
SAMPLE_RATE_HZ = 200.0

# Reference integrator (scipy DOP853).
REFERENCE_RTOL = 1e-10
REFERENCE_ATOL = 1e-12                        # modal units; displacements are O(1)
#: Contact hysteresis of the reference's event functions [m]: entering is located at
#: r - s0 = +EPS, leaving at -EPS, so a restart on the boundary cannot re-trigger (a spring
#: force k_b EPS = 1e-4 N, negligible).
REFERENCE_GAP_HYSTERESIS = 1e-12


def system_of(**changes) -> ModalSystem:
    return ModalSystem.from_config(ModelConfig(**changes))


def amplitudes(result, window=STEADY_WINDOW) -> np.ndarray:
    return np.array([result.amplitude(name, window) for name in DISPLACEMENTS])


def displacement_deviation(system, states, reference) -> dict[str, float]:
    """max |u - u_ref| / max |u_ref| for the midspan and each stabilizer (displacements)."""
    ours, ref = system.points(states), system.points(reference)
    return {name: float(np.abs(ours[name] - ref[name]).max() / np.abs(ref[name]).max())
            for name in DISPLACEMENTS}


# --- 1. against scipy DOP853 ----------------------------------------------------------------------
def dop853_reference(system, omega, z0, t0, t_end, t_eval, rhs_of=None):
    """The modal equations with scipy's DOP853, restarted at every contact change.

    Contact is a discrete flag per stabilizer inside each segment (the same smooth field as the
    compiled kernel), switched at events located by solve_ivp on r - s0, so no step straddles
    the kink.  ``rhs_of(flags)`` gives the right-hand side (default: the compiled modal_rhs).
    Returns the states at ``t_eval`` and the number of contact changes.
    """
    n = system.n_modes
    flags = system.contact_flags(z0)

    def compiled_rhs(t, z):
        out = np.empty_like(z)
        modal_rhs(z, omega, flags, system.arrays, out)
        return out

    rhs = compiled_rhs if rhs_of is None else rhs_of(flags)

    def gap_event(s, entering):
        shift = -REFERENCE_GAP_HYSTERESIS if entering else REFERENCE_GAP_HYSTERESIS

        def gap(t, z):
            return np.hypot(*(system.stabilizer_maps[s] @ z[:n])) - system.cfg.clearance + shift
        gap.terminal = True
        gap.direction = 1.0 if entering else -1.0
        return gap

    t, z, segments, changes = t0, np.array(z0, dtype=float), [], 0
    while t < t_end:
        events = [gap_event(s, flags[s] == 0) for s in range(len(flags))]
        sol = scipy.integrate.solve_ivp(rhs, (t, t_end), z, method="DOP853", rtol=REFERENCE_RTOL,
                                        atol=REFERENCE_ATOL, events=events, dense_output=True)
        assert sol.success, sol.message
        if sol.status != 1:
            segments.append((t_end, sol.sol))
            break
        t_event, which = min((times[0], s) for s, times in enumerate(sol.t_events) if len(times))
        segments.append((t_event, sol.sol))
        t, z = t_event, sol.sol(t_event)
        flags[which] = 1 - flags[which]
        changes += 1
    ends = np.array([end for end, _ in segments])
    index = np.minimum(np.searchsorted(ends, t_eval), len(segments) - 1)
    states = np.array([segments[k][1](tt) for k, tt in zip(index, t_eval)])
    return states, changes


def compare_with_dop853(system, state):
    """Run 2 revolutions from ``state`` both ways; deviations at every accepted step."""
    z0, t0 = state.z.copy(), state.t
    result = integrator.simulate(system, RPM, revolutions=2, state=state, sampling="steps")
    reference, changes = dop853_reference(system, OMEGA, z0, t0, t0 + 2 * PERIOD, result.t)
    return displacement_deviation(system, result.states, reference), result, changes


#: The loosest rtol at which the from-rest comparison reaches 1e-6 with some margin (see below).
FROM_REST_RTOL = 3e-7


@pytest.mark.slow   # scipy DOP853 over the full model: 5-15 s
def test_matches_dop853_from_rest_through_the_first_impacts():
    """From rest the stabilizers hit the wall 18 times before they settle into rolling contact.

    Measured (midspan / upper / lower stabilizer), with the RMS error norm of the kernel:
    default rtol 1e-5: 7.5e-7 / 1.5e-5 / 1.4e-5, so the default does NOT reach 1e-6 at the
    stabilizers (6.8e-6 normalised by the overall largest displacement); rtol 1e-6: 1.2e-7 /
    1.7e-6 / 1.9e-6; 5e-7: 6.0e-8 / 8.6e-7 / 1.0e-6 (borderline); 3e-7: 3.9e-8 / 5.6e-7 /
    6.4e-7.  Hence 1e-6 is tested at rtol = 3e-7, the default's midspan at 1e-6 and its
    stabilizers at 3e-5.  The reference agrees with itself at rtol 1e-12 to 2.5e-11.
    """
    default = ModalSystem.from_config(ModelConfig())
    deviation, result, changes = compare_with_dop853(default, integrator.new_state(default))
    assert result.stats["contact_events"] == changes >= 10
    assert deviation["midspan_displacement"] < 1e-6
    assert max(deviation.values()) < 3e-5
    tight = system_of(rtol=FROM_REST_RTOL)
    deviation, _, _ = compare_with_dop853(tight, integrator.new_state(tight))
    assert max(deviation.values()) < 1e-6


@pytest.mark.slow   # scipy DOP853 over the full model: 5-15 s
def test_matches_dop853_in_rolling_contact_default_config():
    """After 50 revolutions both stabilizers roll on the wall (3.6e-5 m deep), no impacts.

    Measured at the default rtol: 9.4e-8 (midspan), 9.0e-7 / 9.1e-7 (stabilizers) -- inside
    1e-6 with a 10 % margin only; at rtol 1e-6 it is 4.9e-8.
    """
    system = ModalSystem.from_config(ModelConfig())
    state = integrator.new_state(system)
    integrator.simulate(system, RPM, revolutions=50, state=state, sampling="none")
    assert list(state.flags) == [1, 1]
    deviation, _, _ = compare_with_dop853(system, state)
    assert max(deviation.values()) < 1e-6


# --- 2. energy conservation through impacts ----------------------------------------------------
CONSERVATIVE = dict(imbalance=False, drag=False, friction=False, stabilizer_damping=0.0,
                    rayleigh_beta=0.0, rayleigh_alpha=0.0)
#: Tight tolerances for the energy test.  Measured largest drift over 100 s (10 checkpoints):
#: 4.6e-7 here; 4.9e-6 at rtol 1e-9, 5.1e-5 at 1e-8 and 2.4e-2 at the default rtol 1e-5 /
#: atol 1e-8 (DP5 dissipates a little energy per step; the drift is proportional to the
#: tolerance; atol scaled with rtol so it does not floor the error control).
ENERGY_RTOL, ENERGY_ATOL = 1e-10, 1e-13


def impacting_initial_state(system):
    """Rigid translation towards the wall (0.05 m/s at the stabilizers) plus some pendulum and
    bending motion, so both stabilizers hit the wellbore over and over."""
    n = system.n_modes
    z = system.initial_state()
    kinds = [(m.kind, m.plane) for m in system.model.retained]
    translation = kinds.index(("translation", "x2"))
    z[n + translation] = 0.05 / abs(system.stabilizer_maps[0][0, translation])
    z[n + kinds.index(("translation", "x3"))] = 1.0
    z[n + kinds.index(("pendulum", "x2"))] = 0.3
    z[n + kinds.index(("flexible", "x3"))] = 0.2
    return z


def test_energy_is_conserved_through_impacts():
    system = system_of(rtol=ENERGY_RTOL, atol=ENERGY_ATOL, **CONSERVATIVE)
    state = integrator.new_state(system, impacting_initial_state(system))
    energy0 = system.energy(state.z, state.flags)
    events = 0
    for _ in range(10):                                  # 10 x 10 s, checked at each end
        result = integrator.simulate(system, RPM, duration_s=10.0, state=state, sampling="none")
        events += result.stats["contact_events"]
        assert abs(system.energy(state.z, state.flags) - energy0) / energy0 < 1e-6
    assert state.t == pytest.approx(100.0)
    assert events > 10                                   # measured 660


# --- 3. linear system against the closed-form harmonic response ------------------------------
LINEAR = dict(contact=False, drag=False, friction=False)


def closed_form_steady_state(system, omega):
    """Complex modal amplitudes Y of y = Re(Y e^{i Omega t}) for the linear modal system.

    (-Omega^2 I + i Omega C + Lambda) Y = Phi_mid^T F with F = m_e e0 Omega^2 (1, -i) and the
    exact modal damping C = diag(2 zeta omega) + c_d sum_s Phi_s^T Phi_s (the dampers couple
    the modes and are all that damps the rigid translation, omega = 0).  The diagonal formula
    sum_i Phi_i Phi_i^T F / (omega_i^2 - Omega^2 + i 2 zeta_i omega_i Omega), which leaves the
    dampers out, is 0.24 % lower at 40 rpm.
    """
    cfg = system.cfg
    n = system.n_modes
    damping = np.diag(system.damping) + cfg.stabilizer_damping * sum(phi.T @ phi for phi in system.stabilizer_maps)
    force = cfg.imbalance_mass * cfg.eccentricity * omega ** 2 * np.array([1.0, -1.0j])
    dynamic_stiffness = -omega ** 2 * np.eye(n) + 1j * omega * damping + np.diag(system.omega2)
    return np.linalg.solve(dynamic_stiffness, system.midspan_map.T @ force)


def radial_amplitude(complex_xy, omega):
    """max_t |Re(X e^{i Omega t})| of a complex 2-vector [m]."""
    t = np.linspace(0.0, 2.0 * math.pi / omega, 4001)
    xy = np.real(np.outer(np.exp(1j * omega * t), complex_xy))
    return float(np.hypot(xy[:, 0], xy[:, 1]).max())


def harmonic_fit_amplitude(t, xy, omega):
    """Least-squares fit xy = c + a cos(Omega t) + b sin(Omega t); the radial amplitude and c."""
    basis = np.column_stack([np.ones_like(t), np.cos(omega * t), np.sin(omega * t)])
    coef, *_ = np.linalg.lstsq(basis, xy, rcond=None)
    return radial_amplitude(coef[1] - 1j * coef[2], omega), coef[0]


def test_linear_response_stays_on_the_closed_form_steady_state():
    """Started on the closed-form steady state, it stays there (measured 1.7e-9 after 20 revs)."""
    system = system_of(**LINEAR)
    n = system.n_modes
    modal = closed_form_steady_state(system, OMEGA)
    z0 = np.concatenate([modal.real, (1j * OMEGA * modal).real, [0.0]])
    expected = radial_amplitude(system.midspan_map @ modal, OMEGA)
    assert expected == pytest.approx(0.01069, rel=1e-3)
    result = integrator.simulate(system, RPM, revolutions=20, state=integrator.new_state(system, z0),
                                 sampling="rate", sample_rate_hz=SAMPLE_RATE_HZ)
    assert result.amplitude("midspan_displacement") == pytest.approx(expected, rel=1e-6)
    assert np.abs(result.final.z[:n] - np.real(modal * np.exp(1j * OMEGA * result.final.t))).max() \
        < 1e-6 * np.abs(modal).max()


def test_linear_response_from_rest_converges_to_the_closed_form():
    """From rest the transient dies out (slowest decay rate 0.091 1/s: the dampers acting on
    the translation) except for a constant drift of the rigid translation, which no force
    restores.  Fit over 5 revolutions after 100 (150 s): harmonic part within 0.5 % (measured
    2.0e-6)."""
    system = system_of(**LINEAR)
    expected = radial_amplitude(system.midspan_map @ closed_form_steady_state(system, OMEGA), OMEGA)
    state = integrator.new_state(system)
    integrator.simulate(system, RPM, revolutions=100, state=state, sampling="none")
    result = integrator.simulate(system, RPM, revolutions=5, state=state, sampling="rate",
                                 sample_rate_hz=SAMPLE_RATE_HZ)
    amplitude, offset = harmonic_fit_amplitude(result.t, result.points["midspan_displacement"], OMEGA)
    assert amplitude == pytest.approx(expected, rel=5e-3)
    assert amplitude == pytest.approx(expected, rel=1e-5)
    assert np.hypot(*offset) > 10 * expected            # the collar has wandered off (~0.58 m)


# --- 4. step halving ----------------------------------------------------------------------------
def steady_amplitudes_adaptive(cfg):
    result = integrator.simulate(ModalSystem.from_config(cfg), RPM, revolutions=STEADY_REVOLUTIONS,
                                 sampling="rate", sample_rate_hz=SAMPLE_RATE_HZ)
    return amplitudes(result)


def assert_converged(coarse, fine, clearance):
    assert np.all(np.abs(fine / coarse - 1.0) < 1e-3)
    # The stabilizers' penetration r - s0 (3.6e-5 m) is the sensitive part; hold it to 0.1 % too.
    assert np.all(np.abs((fine[1:] - clearance) / (coarse[1:] - clearance) - 1.0) < 1e-3)


def test_halving_the_adaptive_step_changes_the_steady_amplitude_by_less_than_0_1_percent():
    """max_step_fraction / 2 and rtol / 32 (a 5th-order method: error / 32 ~ step / 2).
    Measured: midspan 5.7e-8, stabilizers 4.8e-7 (penetration 3.4e-4) relative."""
    cfg = ModelConfig()
    coarse = steady_amplitudes_adaptive(cfg)
    fine = steady_amplitudes_adaptive(cfg.replace(max_step_fraction=cfg.max_step_fraction / 2,
                                                  rtol=cfg.rtol / 32))
    assert_converged(coarse, fine, cfg.clearance)


#: The reference's penetration error: DOP853 at rtol 1e-10 agrees with itself at 1e-12 to 1e-11 m.
PENETRATION_TOLERANCE_M = 1e-6           # catches a 0.01 mm error with a factor 10 margin


def test_rolling_contact_penetration_matches_dop853_and_the_contact_force():
    """In rolling contact at 40 rpm both stabilizers sit about 3.6e-5 m deep in the wall.  The
    penetration r - s0 itself (not the amplitude, which is the clearance to 0.1 %) agrees with an
    independent integrator (DOP853, contact located by its own events) to 1e-6 m, and the
    contact force the Stepper reports is k_b times it, radially inward."""
    system = ModalSystem.from_config(ModelConfig())
    state = integrator.new_state(system)
    integrator.simulate(system, RPM, revolutions=50, state=state, sampling="none")
    z0, t0 = state.z.copy(), state.t
    stepper = integrator.Stepper(system, RPM, state)
    motion = np.zeros((3, 6))
    penetration, reported = [], []
    times = t0 + np.linspace(0.0, PERIOD, 41)[1:]
    for t in times:
        stepper.advance_to(t)
        stepper.point_motion(motion)
        for pt in (1, 2):
            ux, uy = motion[pt, :2]
            r = math.hypot(ux, uy)
            penetration.append(r - system.cfg.clearance)
            reported.append(-(ux * motion[pt, 4] + uy * motion[pt, 5]) / r / system.cfg.wellbore_stiffness)
    penetration, reported = np.array(penetration), np.array(reported)
    reference, changes = dop853_reference(system, OMEGA, z0, t0, times[-1], times)
    ref_points = system.points(reference)
    ref_penetration = np.column_stack([np.hypot(*ref_points[f"{s}_stabilizer_displacement"].T)
                                       for s in ("upper", "lower")]).ravel() - system.cfg.clearance
    assert changes == 0 and np.all(ref_penetration > 1e-5)
    assert np.abs(penetration - ref_penetration).max() < PENETRATION_TOLERANCE_M
    assert np.abs(reported - penetration).max() < 1e-12


class IndependentModalRhs:
    """The modal equations with the force laws written out again from the thesis (§2.2), in
    numpy and without drillstring_sim.dynamics.forces: imbalance m_e e0 Omega^2 (cos theta, sin theta),
    drag -c_f |v| v at midspan, dampers -c_d v and, at a stabilizer in contact, the wall spring
    -k_b (r - s0) e_r and Coulomb friction -mu_b k_b (r - s0) tanh(w / q_s) e_t, with w the whirl
    speed and e_t = (-uy, ux) / r."""

    def __init__(self, system, omega, flags):
        self.system, self.omega, self.flags, self.cfg = system, omega, flags, system.cfg

    def stabilizer(self, u, v, in_contact):
        cfg = self.cfg
        force = -cfg.stabilizer_damping * v
        if in_contact:
            r = math.hypot(u[0], u[1])
            normal = cfg.wellbore_stiffness * (r - cfg.clearance)
            whirl = (u[0] * v[1] - u[1] * v[0]) / r ** 2
            e_r, e_t = u / r, np.array([-u[1], u[0]]) / r
            mu = cfg.friction_coefficient if cfg.friction else 0.0
            force = force - normal * e_r - mu * normal * math.tanh(whirl / cfg.friction_whirl_scale) * e_t
        return force

    def __call__(self, t, z):
        s, cfg = self.system, self.cfg
        n = s.n_modes
        y, v = z[:n], z[n:2 * n]
        mid_v = s.midspan_map @ v
        force = cfg.imbalance_mass * cfg.eccentricity * self.omega ** 2 * np.array([math.cos(z[-1]), math.sin(z[-1])])
        force = force - cfg.fluid_damping_coefficient * math.hypot(*mid_v) * mid_v
        acc = -s.damping * v - s.omega2 * y + s.midspan_map.T @ force
        for k, phi in enumerate(s.stabilizer_maps):
            acc += phi.T @ self.stabilizer(phi @ y, phi @ v, self.flags[k] == 1)
        return np.concatenate([v, acc, [self.omega]])


def stabilizer_penetrations(system, states) -> np.ndarray:
    points = system.points(states)
    return np.column_stack([np.hypot(*points[f"{s}_stabilizer_displacement"].T)
                            for s in ("upper", "lower")]) - system.cfg.clearance


@pytest.mark.slow   # scipy DOP853 over the full model: 5-15 s
def test_friction_acts_in_rolling_contact_as_an_independent_force_law_says():
    """In rolling contact at 40 rpm (forward whirl at Omega, far beyond the tanh scale) the wall
    friction is mu_b k_b (r - s0) against the whirl.  Over one revolution from the rolling state the
    kernel follows DOP853 on an independently written force law to 1e-6 m in the penetration
    r - s0; the same reference without friction, from the same state, leaves it by 2e-6 m or more,
    so a friction force that did not act in the time domain fails here.  (Measured: kernel vs
    reference 1.3e-8 m, vs the frictionless reference 9.1e-6 m; steady penetration 3.58e-5 m with
    friction, 4.04e-5 m without.)  The radial force alone cannot show friction: it is
    k_b (r - s0) with or without it, to rounding, because friction is tangential."""
    system = ModalSystem.from_config(ModelConfig())
    assert system.cfg.friction and system.cfg.friction_coefficient == 0.2
    state = integrator.new_state(system)
    integrator.simulate(system, RPM, revolutions=50, state=state, sampling="none")
    z0, t0 = state.z.copy(), state.t
    result = integrator.simulate(system, RPM, revolutions=1, state=state, sampling="rate", sample_rate_hz=40.0)
    times = result.t
    reference, changes = dop853_reference(system, OMEGA, z0, t0, times[-1], times,
                                          rhs_of=lambda flags: IndependentModalRhs(system, OMEGA, flags))
    frictionless = system.with_config(system.cfg.replace(friction=False))
    no_friction, _ = dop853_reference(frictionless, OMEGA, z0, t0, times[-1], times,
                                      rhs_of=lambda flags: IndependentModalRhs(frictionless, OMEGA, flags))
    ours = stabilizer_penetrations(system, result.states)
    assert changes == 0 and np.all(ours > 1e-5)
    assert np.abs(ours - stabilizer_penetrations(system, reference)).max() < PENETRATION_TOLERANCE_M
    assert np.abs(ours - stabilizer_penetrations(system, no_friction)).max() > 2 * PENETRATION_TOLERANCE_M


# --- 5. thesis Fig. 4.2: reduced vs full model ----------------------------------------------------
@pytest.mark.slow   # scipy DOP853 over the full model: 5-15 s
def test_fig_4_2_reduced_model_matches_the_full_physical_model():
    """20 revolutions (30 s) at 40 rpm from rest, amplitudes over the last 4 revolutions.

    Measured: midspan 0.070341 m (10 modes) vs 0.070807 m (full, 129 states): -0.66 %;
    stabilizers 0.0254358 vs 0.0254360 m (-5.7e-6).  (With 24 modes the modal midspan is
    0.070783 m.)  The full model takes ~3-5 s with BDF and the analytic Jacobian.
    """
    cfg = ModelConfig()
    revolutions = 20
    reduced = integrator.simulate(ModalSystem.from_config(cfg), RPM, revolutions=revolutions,
                                  sampling="rate", sample_rate_hz=SAMPLE_RATE_HZ)
    t, _, points = integrator.simulate_physical(cfg, RPM, revolutions * PERIOD, sample_rate_hz=SAMPLE_RATE_HZ)
    start = int(len(t) * (1.0 - STEADY_WINDOW))
    full = np.array([np.hypot(*points[name][start:].T).max() for name in DISPLACEMENTS])
    assert np.all(np.abs(amplitudes(reduced) / full - 1.0) < 0.02)
    assert full[0] == pytest.approx(0.0708, rel=0.01)


def test_physical_jacobian_matches_central_differences():
    """The analytic Jacobian simulate_physical hands to BDF (measured 3e-11 relative)."""
    phys = PhysicalSystem(ModelConfig())
    rng = np.random.default_rng(7)
    for scale, upper_in_contact in ((0.01, False), (0.03, True)):
        state = rng.normal(scale=scale, size=2 * phys.n + 1)
        upper = np.hypot(*phys.points(state)["upper_stabilizer_displacement"])
        assert (upper > phys.cfg.clearance) == upper_in_contact
        analytic = phys.jacobian(0.0, state, OMEGA)
        numeric = np.zeros_like(analytic)
        for j in range(state.size):
            h = 1e-7 * max(1.0, abs(state[j]))
            step = np.zeros_like(state)
            step[j] = h
            numeric[:, j] = (phys.rhs(0.0, state + step, OMEGA) - phys.rhs(0.0, state - step, OMEGA)) / (2 * h)
        assert np.abs(analytic - numeric).max() / np.abs(analytic).max() < 1e-7


# --- 6. thesis Fig. 4.6: with and without the drillpipe ----------------------------------------
#: With a 100 m drillpipe, 44 lateral modes reach 13.2 Hz, above the collar's own third
#: flexible pair (11.4 Hz without the drillpipe), as the 10 default modes do (11.4 Hz).
DRILLPIPE_MODES = 44


def test_fig_4_6_drillpipe_changes_the_midspan_amplitude_by_less_than_5_percent():
    """Measured: 0.068337 m with the drillpipe (44 modes) vs 0.070338 m without: -2.8 %
    (60 modes, up to 98 Hz: 0.068652 m, -2.4 %); stabilizers within 2e-5."""
    pipe_cfg = ModelConfig(drillpipe_length=100.0, modes=DRILLPIPE_MODES)
    retained_hz = [m.frequency_hz for m in ModalModel(pipe_cfg).retained]
    assert max(retained_hz) > 12.0
    with_pipe = steady_amplitudes_adaptive(pipe_cfg)
    without = steady_amplitudes_adaptive(ModelConfig())
    assert abs(with_pipe[0] / without[0] - 1.0) < 0.05
    assert np.all(np.abs(with_pipe[1:] / without[1:] - 1.0) < 0.05)


# --- 7. validation and divergence ---------------------------------------------------------------
@pytest.mark.parametrize("field, value", [
    ("imbalance_mass", -1.0), ("density", -7850.0), ("clearance", 0.0), ("clearance", -0.01),
    ("collar_length", float("nan")), ("wellbore_stiffness", -1.0), ("rtol", 2.0)])
def test_out_of_range_parameters_raise_value_error_naming_them(field, value):
    with pytest.raises(ValueError, match=f"^{field}:"):
        ModelConfig(**{field: value})


@pytest.mark.parametrize("rpm", [float("nan"), -5.0, 0.0, float("inf")])
def test_bad_rpm_raises_value_error_naming_it(rpm):
    system = ModalSystem.from_config(ModelConfig())
    with pytest.raises(ValueError, match="^rpm:"):
        integrator.simulate(system, rpm, revolutions=1)
    with pytest.raises(ValueError, match="^rpm:"):
        integrator.Stepper(system, rpm)
    with pytest.raises(ValueError, match="^rpm:"):
        integrator.Stepper(system, RPM).set_rpm(rpm)


def test_bad_duration_raises_value_error_naming_it():
    system = ModalSystem.from_config(ModelConfig())
    with pytest.raises(ValueError, match="^duration_s:"):
        integrator.simulate(system, RPM, duration_s=float("nan"))
    with pytest.raises(ValueError, match="^duration_s:"):
        integrator.simulate(system, RPM, duration_s=-1.0)
    with pytest.raises(ValueError, match="^dt:"):
        integrator.Stepper(system, RPM).advance(float("nan"))
    with pytest.raises(ValueError, match="^state:"):
        integrator.new_state(system, np.full(system.state_size, np.nan))


def test_non_finite_state_raises_integration_error_at_once():
    system = ModalSystem.from_config(ModelConfig())
    state = integrator.new_state(system)
    state.z[3] = np.nan                                   # injected behind new_state's check
    with pytest.raises(integrator.IntegrationError, match="diverged at t = 0 s.*finite"):
        integrator.simulate(system, RPM, duration_s=100.0, state=state, sampling="none")
    assert state.t == 0.0                                 # stopped, not carried to the end


def test_overflowing_integration_raises_integration_error():
    """A 1e160 m/s start makes the drag force overflow: the step shrinks to nothing."""
    system = ModalSystem.from_config(ModelConfig())
    z = system.initial_state()
    z[system.n_modes:2 * system.n_modes] = 1e160
    with pytest.raises(integrator.IntegrationError, match="step size underflow|diverged"):
        integrator.simulate(system, RPM, duration_s=1.0, state=integrator.new_state(system, z))


# --- 8. Stepper -----------------------------------------------------------------------------------
def test_stepper_chunks_equal_one_simulate_call():
    """100 x 0.01 s from rest (18 impacts in that second) vs one 1 s call.  The chunks end on
    their own step boundaries, so the two differ by the integration error: measured
    9.4e-11 (relative, modal state) at rtol 1e-10 used here; 2.0e-4 at the default rtol 1e-5
    (3.6e-6 in the point displacements)."""
    system = system_of(rtol=1e-10, atol=1e-13)
    whole = integrator.new_state(system)
    result = integrator.simulate(system, RPM, duration_s=1.0, state=whole, sampling="none")
    assert result.stats["contact_events"] > 10
    stepper = integrator.Stepper(system, RPM)
    for _ in range(100):
        stepper.advance(0.01)
    assert stepper.t == pytest.approx(1.0, abs=1e-12)
    scale = np.abs(whole.z[:-1]).max()
    assert np.abs(stepper.state.z - whole.z).max() / scale < 1e-9


def test_set_rpm_keeps_the_spindle_angle_continuous():
    system = ModalSystem.from_config(ModelConfig())
    stepper = integrator.Stepper(system, RPM)
    stepper.advance(0.75)
    theta_before = stepper.state.z[-1]
    assert theta_before == pytest.approx(OMEGA * 0.75, rel=1e-13)
    stepper.set_rpm(55.0)
    stepper.advance(0.25)
    assert stepper.state.z[-1] == pytest.approx(theta_before + integrator.rpm_to_rad_s(55.0) * 0.25, rel=1e-13)


def test_runs_are_deterministic():
    system = ModalSystem.from_config(ModelConfig())
    first = integrator.simulate(system, 55.0, revolutions=10, sampling="steps")
    second = integrator.simulate(system, 55.0, revolutions=10, sampling="steps")
    assert np.array_equal(first.t, second.t) and np.array_equal(first.states, second.states)
    assert first.stats == second.stats
    steppers = [integrator.Stepper(system, 55.0) for _ in range(2)]
    for stepper in steppers:
        for _ in range(50):
            stepper.advance(0.1)
    assert np.array_equal(steppers[0].state.z, steppers[1].state.z)


#: A chaotic point (55 rpm) with its tangent vector: fingerprint of its end state and lambda.
_FINGERPRINT = """
import hashlib, json
import numpy as np
from drillstring_sim.model.config import ModelConfig
from drillstring_analysis.drillstring.operating_point import AnalysisSettings, analyse_point
r = analyse_point(ModelConfig(), 55.0, AnalysisSettings(settle_revolutions=200, intervals=50, poincare_revolutions=50))
print(json.dumps([r.max_lyapunov, hashlib.sha1(np.asarray(r.final_state).tobytes()).hexdigest()]))
"""


@pytest.mark.slow
def test_a_fresh_compile_gives_the_same_bits_as_the_cached_build(tmp_path):
    """A process that compiles the kernels itself (empty NUMBA_CACHE_DIR: ~50 s) and one that loads
    the cached build give the same chaotic orbit bit for bit: what makes a cold remote dask worker
    equal a serial run.  Exact by construction: the same strict-IEEE kernels (no fast-math, so no
    reassociation) on the same inputs on one host; a SHA-1 of the end state is the strictest check
    of that, and any other machine, BLAS or numba target only has to agree with itself."""
    import json
    import os
    import subprocess
    import sys

    def fingerprint(env):
        out = subprocess.run([sys.executable, "-c", _FINGERPRINT], env=env, capture_output=True, text=True,
                             timeout=300, check=True).stdout
        return json.loads(out.splitlines()[-1])

    fresh = fingerprint(dict(os.environ, NUMBA_CACHE_DIR=str(tmp_path)))
    assert list(tmp_path.rglob("*.nbi")), "the fresh process did not compile into its own cache"
    assert fingerprint(dict(os.environ)) == fresh

# --- 9. sampling ----------------------------------------------------------------------------------
def test_revolution_samples_are_one_period_apart_at_the_phase():
    system = ModalSystem.from_config(ModelConfig())
    phase = 1.0
    result = integrator.simulate(system, 55.0, revolutions=30, sampling="revolution", phase_rad=phase)
    period = 2.0 * math.pi / integrator.rpm_to_rad_s(55.0)
    assert len(result.t) == 30
    assert np.abs(np.diff(result.t) - period).max() < 1e-9
    assert result.t[0] == pytest.approx(phase / integrator.rpm_to_rad_s(55.0), abs=1e-12)
    wrapped = np.angle(np.exp(1j * (result.states[:, -1] - phase)))
    assert np.abs(wrapped).max() < 1e-9


def test_rate_sample_times_are_exact():
    system = ModalSystem.from_config(ModelConfig())
    result = integrator.simulate(system, RPM, duration_s=50.0, sampling="rate", sample_rate_hz=100.0)
    assert len(result.t) == 5001
    assert np.abs(result.t - np.arange(5001) / 100.0).max() < 1e-9
    assert np.abs(result.states[:, -1] - OMEGA * result.t).max() < 1e-9


def test_step_samples_are_the_accepted_steps():
    system = ModalSystem.from_config(ModelConfig())
    result = integrator.simulate(system, RPM, revolutions=5, sampling="steps")
    assert len(result.t) == result.stats["steps"] > 0
    assert np.all(np.diff(result.t) > 0.0)
    assert result.t[-1] == pytest.approx(5 * PERIOD, rel=1e-14)


# --- 10. the Stepper as a solver object -------------------------------------------------------------
def test_stepper_sampling_into_small_buffers_equals_one_large_buffer():
    """Rate samples written 7 at a time into one reused buffer are the samples of one big buffer."""
    system = ModalSystem.from_config(ModelConfig())
    one = integrator.Stepper(system, 55.0)
    one.set_sampling("rate", rate_hz=50.0)
    big = integrator.SampleBuffer(200, system.state_size)
    assert one.advance_to(2.0, big)
    chunked = integrator.Stepper(system, 55.0)
    chunked.set_sampling("rate", rate_hz=50.0)
    small = integrator.SampleBuffer(7, system.state_size)
    times, states = [], []
    while True:
        small.clear()
        done = chunked.advance_to(2.0, small)
        times.append(small.t[:small.count].copy())
        states.append(small.z[:small.count].copy())
        if done:
            break
    assert big.count >= 100                                  # 50 Hz over 2 s
    np.testing.assert_array_equal(np.concatenate(times), big.t[:big.count])
    np.testing.assert_array_equal(np.concatenate(states), big.z[:big.count])
    assert chunked.steps == one.steps and chunked.rhs_evaluations == one.rhs_evaluations


def test_stepper_statistics_and_views():
    system = ModalSystem.from_config(ModelConfig())
    stepper = integrator.Stepper(system, 55.0)
    stepper.advance(1.0)
    stats = stepper.stats
    assert stats["steps"] == stepper.steps > 16 and stepper.events == stats["contact_events"] > 0
    # Every trial step costs 6 evaluations plus one per (re)start: the FSAL count.
    assert stepper.rhs_evaluations >= 6 * (stepper.steps + stepper.rejected)
    assert 0.0 < stepper.contact_time[0] < 1.0
    with pytest.raises(ValueError):
        stepper.z[0] = 1.0                                  # a read-only view of the live state
    with pytest.raises(ValueError, match="t: must be finite and >= the current time"):
        stepper.advance_to(0.5)


def test_revolution_sampling_follows_an_rpm_change():
    """Once per revolution at phase 0 while the spindle goes from 40 to 55 rpm: every sample
    sits on the phase, one revolution of the speed of its time apart."""
    system = ModalSystem.from_config(ModelConfig())
    stepper = integrator.Stepper(system, 40.0)
    stepper.set_sampling("revolution", phase_rad=0.0)
    buffer = integrator.SampleBuffer(20, system.state_size)
    stepper.advance(3.2 * 60.0 / 40.0, buffer)
    stepper.set_rpm(55.0)
    stepper.advance(3.5 * 60.0 / 55.0, buffer)
    t = buffer.t[:buffer.count]
    assert buffer.count == 7                                # t = 0, 3 at 40 rpm, 3 at 55 rpm
    wrapped = np.angle(np.exp(1j * buffer.z[:buffer.count, -1]))
    assert np.abs(wrapped).max() < 1e-9
    np.testing.assert_allclose(np.diff(t)[:3], 1.5, rtol=1e-12)
    np.testing.assert_allclose(np.diff(t)[-2:], 60.0 / 55.0, rtol=1e-12)


def test_point_motion_is_the_modal_state_mapped_to_the_points():
    system = ModalSystem.from_config(ModelConfig())
    stepper = integrator.Stepper(system, RPM)
    stepper.advance(3.0)
    motion = stepper.point_motion()
    points = stepper.points()
    for row, name in enumerate(("midspan", "upper_stabilizer", "lower_stabilizer")):
        np.testing.assert_allclose(motion[row, 0:2], points[f"{name}_displacement"], rtol=1e-13)
        np.testing.assert_allclose(motion[row, 2:4], points[f"{name}_velocity"], rtol=1e-13)
    assert np.all(motion[0, 4:] == 0.0)                     # no wall at midspan
    for row in (1, 2):
        in_contact = stepper.flags[row - 1] == 1
        assert (np.hypot(*motion[row, 4:]) > 0.0) == in_contact


def test_with_config_reuses_the_modes_and_equals_a_fresh_system():
    system = ModalSystem.from_config(ModelConfig())
    changes = dict(clearance=0.02, friction_coefficient=0.1, drag_law="printed", rayleigh_beta=0.01, rtol=1e-6)
    reused = system.with_config(system.cfg.replace(**changes))
    fresh = ModalSystem.from_config(ModelConfig(**changes))
    assert reused.model is system.model
    rng = np.random.default_rng(7)
    z = np.concatenate([rng.normal(scale=0.05, size=2 * system.n_modes), [0.3]])
    np.testing.assert_allclose(reused.rhs(z, OMEGA), fresh.rhs(z, OMEGA), rtol=1e-9, atol=1e-9)
    with pytest.raises(ValueError, match="elements"):
        system.with_config(system.cfg.replace(elements=12))


def test_projection_between_bases():
    """10 -> 12 modes -> 10 is the identity (the 10 modes are among the 12); onto a finer mesh the
    midspan and stabilizer displacements carry over to 1e-3 of their size, and a Stepper continues
    on the new basis."""
    system = ModalSystem.from_config(ModelConfig())
    state = integrator.new_state(system)
    integrator.simulate(system, RPM, revolutions=20, state=state, sampling="none")
    more = ModalSystem.from_config(ModelConfig(modes=12))
    there = more.project_state(state.z, system)
    np.testing.assert_allclose(system.project_state(there, more), state.z, rtol=0, atol=1e-12)
    finer = ModalSystem.from_config(ModelConfig(elements=14))
    moved = finer.project_state(state.z, system)
    for name, xy in system.points(state.z).items():
        assert np.abs(finer.points(moved)[name] - xy).max() < 1e-3 * np.abs(xy).max(), name
    stepper = integrator.Stepper(system, RPM, state)
    stepper.set_system(finer)
    stepper.advance(1.0)
    assert stepper.z.shape == (finer.state_size,) and np.all(np.isfinite(stepper.z))


# --- 11. simulate's buffers ---------------------------------------------------------------------------
def test_simulate_over_many_step_buffers_equals_one_buffer(monkeypatch):
    system = ModalSystem.from_config(ModelConfig())
    whole = integrator.simulate(system, RPM, revolutions=2, sampling="steps")
    monkeypatch.setattr(integrator, "STEP_CHUNK", 37)
    chunked = integrator.simulate(system, RPM, revolutions=2, sampling="steps")
    assert len(whole.t) > 5 * 37
    np.testing.assert_array_equal(chunked.t, whole.t)
    np.testing.assert_array_equal(chunked.states, whole.states)
    np.testing.assert_array_equal(chunked.contact_flags, whole.contact_flags)


def test_max_samples_truncation_is_reported():
    system = ModalSystem.from_config(ModelConfig())
    with pytest.warns(RuntimeWarning, match="max_samples = 25"):
        result = integrator.simulate(system, RPM, duration_s=2.0, sampling="rate", max_samples=25)
    assert result.truncated and len(result.t) == 25
    assert result.final.t == pytest.approx(2.0)            # the run itself went to the end
    full = integrator.simulate(system, RPM, duration_s=2.0, sampling="rate")
    assert not full.truncated and len(full.t) == 201


# --- 12. the other force-law options in the time domain ------------------------------------------
@pytest.mark.slow
@pytest.mark.parametrize("changes", [dict(friction_velocity="slip"), dict(drag_law="printed"),
                                     dict(gravity_tension="exact")])
def test_other_force_options_match_dop853_from_rest(changes):
    """The same from-rest comparison as the default (2 revolutions, the first impacts) for each
    option, at rtol 3e-7: displacements within 1e-6 of the independent integrator's."""
    system = system_of(rtol=FROM_REST_RTOL, **changes)
    deviation, result, changes_seen = compare_with_dop853(system, integrator.new_state(system))
    assert result.stats["contact_events"] == changes_seen >= 1
    assert max(deviation.values()) < 1e-6
