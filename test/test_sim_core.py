"""SimulationCore driven directly (no ROS): sampling grid, agreement with the batch integrator,
real-time pacing against a fake wall clock, the compute budget, the rpm ramp, live force
changes, read-only basis fields and the non-finite-state hold."""
import math

import numpy as np
import pytest

from drillstring_sim.dynamics import forces
from drillstring_sim.integration.stepper import simulate
from drillstring_sim.model.config import ModelConfig
from drillstring_sim.realtime import LIVE_FIELDS, SimulationCore

CFG = ModelConfig()


def test_samples_on_the_fixed_grid():
    core = SimulationCore(CFG, rpm=45.0, sample_rate_hz=200.0)
    a = core.run_until(0.5)
    b = core.run_until(1.0)
    t = np.concatenate([a.t, b.t])
    assert len(t) == 201
    np.testing.assert_array_equal(t, np.arange(201) / 200.0)
    assert core.t == 1.0 and core.samples_produced == 201
    assert np.all(b.omega == pytest.approx(45.0 * 2 * math.pi / 60))


def test_matches_the_batch_integrator():
    """Independent path: simulate() samples by dense output inside its own steps; the core
    lands a step on every sample.  Both at rtol 2e-5, so they agree to ~1e-4 of the amplitude."""
    core = SimulationCore(CFG, rpm=45.0, sample_rate_hz=100.0)
    live = core.run_until(3.0)
    batch = simulate(core.system, 45.0, duration_s=3.0, sampling="rate", sample_rate_hz=100.0)
    n = min(len(live), len(batch.t))
    np.testing.assert_allclose(live.t[:n], batch.t[:n], atol=1e-12)
    mid_live = core.point_states(live)["midspan_displacement"][:n]
    mid_batch = batch.points["midspan_displacement"][:n]
    amplitude = np.abs(mid_batch).max()
    assert amplitude > 1e-3      # a real response, not the rest state
    assert np.abs(mid_live - mid_batch).max() < 1e-3 * amplitude


def test_real_time_factor_against_a_wall_clock():
    core = SimulationCore(CFG, rpm=45.0, sample_rate_hz=200.0, real_time_factor=5.0)
    count = 0
    for i in range(41):                         # 2 s of wall time at 20 Hz ticks
        count += len(core.tick(0.05 * i))
    assert core.t == pytest.approx(10.0, abs=1e-9)
    assert count == 2001
    status = core.status()
    assert status.achieved_factor == pytest.approx(5.0, rel=1e-6)
    assert not status.behind and status.lag_s == pytest.approx(0.0, abs=1e-9)


class _SlowClock:
    """A compute clock that advances 1 ms per reading: the budget runs out after a few samples."""

    def __init__(self):
        self.now = 0.0

    def __call__(self):
        self.now += 1e-3
        return self.now


def test_budget_carries_lag_without_skipping_physics():
    """The budget is checked between integrator calls (a call takes up to CHUNK_SAMPLES samples):
    at 100x real time a 50 ms tick asks for 1000 samples, the 3 ms budget allows two calls."""
    factor = 100.0
    core = SimulationCore(CFG, rpm=45.0, sample_rate_hz=200.0, real_time_factor=factor, clock=_SlowClock())
    times = []
    for i in range(21):                         # 1 s of wall time, 3 ms budget per tick
        times.extend(core.tick(0.05 * i, budget_s=0.003).t)
    times = np.array(times)
    np.testing.assert_array_equal(times, np.arange(len(times)) / 200.0)   # contiguous grid
    status = core.status()
    assert core.t < 0.9 * factor and status.lag_s > 0.1 * factor and status.behind
    assert status.achieved_factor < 0.9 * factor


def test_lag_beyond_the_cap_is_forgiven_not_caught_up():
    core = SimulationCore(CFG, rpm=45.0, sample_rate_hz=50.0)
    assert len(core.tick(0.0)) == 1                 # the sample at t = 0
    assert len(core.tick(10.0, budget_s=0.0)) == 0  # a 10 s stall with no compute
    assert core.status().lag_s == pytest.approx(core.max_lag_wall_s)
    samples = core.tick(10.0)                       # only the capped debt is caught up
    assert core.t == pytest.approx(core.max_lag_wall_s)
    assert len(samples) == round(core.max_lag_wall_s * 50)


def test_ramp_and_continuous_spindle_angle():
    core = SimulationCore(CFG, rpm=45.0, sample_rate_hz=200.0, rpm_ramp_rate=10.0)
    core.run_until(1.0)
    core.set_rpm(55.0)
    assert core.rpm == 45.0 and core.target_rpm == 55.0
    core.run_until(1.5)
    assert core.rpm == pytest.approx(50.0)
    core.run_until(3.0)
    assert core.rpm == 55.0
    # theta = integral of the spindle speed: 45 rpm for 1 s, the ramp (mean 50) for 1 s, 55 for 1 s
    expected = 2 * math.pi / 60 * (45.0 + 50.0 + 55.0)
    assert core.state[-1] == pytest.approx(expected, rel=1e-12)


def test_step_change_keeps_phase():
    core = SimulationCore(CFG, rpm=45.0, sample_rate_hz=100.0)
    core.run_until(2.0)
    theta = core.state[-1]
    core.set_rpm(55.0)
    s = core.run_until(2.5)
    assert s.z[0, -1] == pytest.approx(theta + 55.0 * 2 * math.pi / 60 * 0.01, rel=1e-12)
    assert core.rpm == 55.0


def test_live_force_change_and_read_only_basis():
    core = SimulationCore(CFG, rpm=45.0)
    core.run_until(1.0)
    z = core.state
    core.set_model(CFG.replace(friction_coefficient=0.3, clearance=0.02))
    assert core.model_version == 1
    assert core.system.params[forces.P_FRICTION] == 0.3
    assert core.system.params[forces.P_CLEARANCE] == 0.02
    np.testing.assert_array_equal(core.state, z)      # continues from the same state
    assert core.t == 1.0
    core.run_until(1.5)
    with pytest.raises(ValueError, match="collar_length: read-only"):
        core.set_model(CFG.replace(collar_length=20.0))
    with pytest.raises(ValueError, match="modes: read-only"):
        core.set_model(CFG.replace(modes=8))
    assert core.model_version == 1 and core.cfg.collar_length == 23.0


def test_live_fields_are_force_or_tolerance_fields():
    # Every live field must leave the modal basis (frequencies, maps) unchanged, and all but the
    # Rayleigh coefficients the modal damping too.
    base = SimulationCore(CFG).system
    changed = {"imbalance": False, "drag": False, "contact": False, "friction": False,
               "drag_law": "printed", "friction_velocity": "slip"}
    for name in LIVE_FIELDS:
        old = getattr(CFG, name)
        if name in changed:
            value = changed[name]
        elif isinstance(old, int):
            value = old * 2
        else:
            value = old * 0.5
        other = SimulationCore(CFG.replace(**{name: value})).system
        np.testing.assert_array_equal(other.omega2, base.omega2, err_msg=name)
        if not name.startswith("rayleigh_"):
            np.testing.assert_array_equal(other.damping, base.damping, err_msg=name)
        np.testing.assert_array_equal(other.stabilizer_maps, base.stabilizer_maps, err_msg=name)


def test_non_finite_state_is_held_and_reported():
    core = SimulationCore(CFG, rpm=45.0, sample_rate_hz=200.0)
    core.run_until(1.0)
    good = core.state
    corrupted = core.state
    corrupted[0] = math.nan                       # fault injection: a corrupted state
    core._stepper.set_state(corrupted, flags=core._stepper.flags.copy())
    samples = core.run_until(2.0)
    assert len(samples) == 0                     # nothing published from the corrupted state
    status = core.status()
    assert status.fault and "finite" in status.fault and not status.behind
    np.testing.assert_array_equal(core.state, good)
    assert core.t == 1.0
    assert len(core.run_until(3.0)) == 0        # holds until the model changes
    core.set_model(CFG.replace(friction_coefficient=0.25))
    assert core.fault is None
    resumed = core.run_until(3.0)
    assert len(resumed) == 400 and np.all(np.isfinite(resumed.z))


def test_contact_force_is_the_wellbore_force():
    core = SimulationCore(CFG, rpm=55.0, sample_rate_hz=200.0)
    s = core.run_until(20.0)
    f = core.contact_forces(s)
    pts = core.point_states(s)
    r = np.hypot(*pts["upper_stabilizer_displacement"].T)
    in_contact = s.flags[:, 0] == 1
    assert in_contact.any() and (~in_contact).any()
    assert np.all(f[~in_contact, 0] == 0.0)
    # normal component = k_b (r - s0) along -u (friction is tangential)
    u = pts["upper_stabilizer_displacement"][in_contact]
    normal = -(f[in_contact, 0] * u).sum(axis=1) / r[in_contact]
    np.testing.assert_allclose(normal, CFG.wellbore_stiffness * (r[in_contact] - CFG.clearance), rtol=1e-9)


def test_live_rayleigh_damping_matches_a_rebuilt_model():
    # Rayleigh damping depends on the frequencies only, so a live change reuses the modes and
    # must give the damping a model built from scratch has (2 zeta omega = alpha + beta omega^2).
    core = SimulationCore(CFG)
    changed = CFG.replace(rayleigh_alpha=0.1, rayleigh_beta=0.04)
    core.set_model(changed)
    rebuilt = SimulationCore(changed).system
    np.testing.assert_allclose(core.system.damping, rebuilt.damping, rtol=1e-12, atol=0.0)
    assert not np.array_equal(core.system.damping, SimulationCore(CFG).system.damping)
