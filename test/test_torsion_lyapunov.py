"""Lyapunov exponents of the NL&C 2007 stick-slip limit cycle through the stick/slip switches.

The tangent vectors jump by the saltation matrix at every switch (Mueller 1995; Leine &
Nijmeijer 2004).  Checks, each against something computed independently:

* the saltation matrices have their closed forms (stick entry annihilates the bit-speed
  perturbation; break-away is continuous);
* the monodromy matrix of the tangent integration equals the central-difference Jacobian of
  the state-only flow map over the same period (no tangent code in the latter);
* the generic estimator (:func:`lyapunov_spectrum`, QR every 2 s) on :class:`ChainTangentFlow`
  from 3 initial conditions: lambda_1's interval contains 0 (the cycle is periodic) and the
  Floquet exponent ln|mu_2|/T; lambda_2's interval lies below 0;
* the regularised (tanh) law at w_reg = 1e-5 rad/s gives Floquet exponents inside those
  intervals (at 1e-3 it does not; see the test).
"""
import dataclasses

import numpy as np
import pytest

from drillstring_sim.torsion.chain import SLIP_BACKWARD, SLIP_FORWARD, STUCK, nlc_2007_chain
from drillstring_sim.torsion.hybrid import (flow_map_jacobian, integrate, saltation_matrix, smooth_cycle_from,
                                            stick_slip_cycle)

from drillstring_analysis.chaos.lyapunov import lyapunov_spectrum
from drillstring_analysis.drillstring.torsion_flow import ChainTangentFlow

CHAIN = nlc_2007_chain()
B = CHAIN.bit_index


def _stuck_state(t_net_fraction):
    """A stuck state whose net bit torque is ``t_net_fraction`` T_s (twist of the last spring only)."""
    x = np.zeros(CHAIN.dim)
    x[2] = 1.0  # w3 [rad/s]
    t_net = t_net_fraction * CHAIN.bit.static_limit_nm
    x[-1] = (t_net - CHAIN.net_torque_gradient[2] * x[2]) / CHAIN.net_torque_gradient[-1]
    return x


def test_saltation_at_stick_entry_annihilates_the_bit_speed_perturbation():
    x = _stuck_state(0.5)
    S = saltation_matrix(CHAIN, x, SLIP_FORWARD, STUCK)
    expected = np.eye(CHAIN.dim)
    expected[B, B] = 0.0
    np.testing.assert_allclose(S, expected, atol=1e-12)
    # it maps the incoming field onto the outgoing one (so the flow direction keeps exponent 0)
    np.testing.assert_allclose(S @ CHAIN.rhs(x, SLIP_FORWARD), CHAIN.rhs(x, STUCK), atol=1e-12)


def test_saltation_at_breakaway_is_identity_and_at_reversal_has_its_closed_form():
    x = _stuck_state(1.0)  # on the break-away surface: mu_b(0) = mu_sb makes the field continuous
    np.testing.assert_allclose(saltation_matrix(CHAIN, x, STUCK, SLIP_FORWARD), np.eye(CHAIN.dim), atol=1e-9)
    x = _stuck_state(-1.5)  # forward slip through 0 beyond the static limit: the bit reverses
    f_minus = CHAIN.rhs(x, SLIP_FORWARD)[B]
    S = saltation_matrix(CHAIN, x, SLIP_FORWARD, SLIP_BACKWARD)
    expected = np.eye(CHAIN.dim)
    expected[B, B] += 2.0 * CHAIN.bit.static_limit_nm / CHAIN.inertias_kg_m2[-1] / f_minus
    np.testing.assert_allclose(S, expected, rtol=1e-12)


@pytest.fixture(scope="module")
def cycle():
    return stick_slip_cycle(CHAIN, np.zeros(CHAIN.dim), 600.0)


@pytest.mark.slow
def test_monodromy_through_saltations_equals_finite_difference_flow_map(cycle):
    t0 = 0.0
    x0 = integrate(CHAIN, t0, cycle.x0, 1.0)[1]  # one second into the stick phase
    _, _, M, switches = integrate(CHAIN, t0, x0, cycle.period_s, np.eye(CHAIN.dim))
    assert [s.after for s in switches] == [SLIP_FORWARD, STUCK]
    M_fd = flow_map_jacobian(CHAIN, t0, x0, cycle.period_s)
    np.testing.assert_allclose(M, M_fd, atol=1e-4 * np.abs(M).max())
    # Floquet multipliers: 1 (along the flow), 0.763, ..., and exactly 0 (the stick projection)
    mu = cycle.multipliers
    assert abs(mu[0] - 1.0) < 1e-6
    assert abs(mu[1]) == pytest.approx(0.7631, abs=2e-4)
    assert abs(mu[-1]) < 1e-12


#: Renormalisation interval [s] and intervals in the estimate.
QR_INTERVAL_S = 2.0
N_INTERVALS = 100
#: Intervals over which the tangent vectors turn into the growing directions before the sums
#: start (about 16 periods).  The monodromy matrix is far from normal (the stick projection):
#: the flow direction and the second Floquet vector are nearly parallel, so a vector that has
#: not yet shed its second component (which decays like 0.763 per period) has a norm that
#: grows as the cancellation fades.  With 5 intervals of alignment that growth biased lambda_1
#: to +0.009..+0.012 1/s over 200 s (and lambda_2 low by the same, their sum right), and one of
#: the three intervals excluded 0; with 64 it is +1e-4.
ALIGN_INTERVALS = 64


@pytest.fixture(scope="module")
def spectra():
    """lambda_1..3 from 3 initial conditions (rest, table spinning, last spring wound)."""
    starts = [np.zeros(CHAIN.dim), np.eye(CHAIN.dim)[0] * 2.0, np.eye(CHAIN.dim)[-1] * 5.0]
    flow = ChainTangentFlow(CHAIN, rtol=1e-9, atol=1e-11)
    return [lyapunov_spectrum(flow, x0, settle_time=300.0, n_intervals=N_INTERVALS, interval=QR_INTERVAL_S,
                              k=3, align_intervals=ALIGN_INTERVALS) for x0 in starts]


@pytest.mark.slow
def test_stick_slip_cycle_has_lambda1_zero_and_lambda2_negative(spectra, cycle):
    floquet = cycle.floquet_exponents  # 0, -0.0325, -0.2355, ... 1/s
    for res in spectra:
        assert res.ci_low[0] <= 0.0 <= res.ci_high[0]
        assert res.ci_high[1] < 0.0
        assert res.ci_low[1] <= floquet[1] <= res.ci_high[1]
        assert res.exponents[2] == pytest.approx(floquet[2], abs=0.01)


@pytest.mark.slow
def test_regularised_law_agrees_within_the_intervals(spectra, cycle):
    """The tanh law at w_reg = 1e-5 rad/s: its Floquet exponents (finite-difference monodromy
    over one period of the smooth flow) lie inside the event-driven intervals.

    The regularised cycle converges to the non-smooth one only as w_reg -> 0, because its bit
    creeps while "stuck" and breaks free gradually before |T_net| reaches T_s.  Measured
    (lambda_2 [1/s], period [s]): w_reg 1e-2: -0.0646, 7.947; 1e-3: -0.0408, 8.237;
    1e-4: -0.0337, 8.300; 1e-5: -0.03267, 8.3081; non-smooth -0.03254, 8.3092.  So at
    w_reg >= 1e-3 rad/s lambda_2 falls outside the intervals (half-width about 0.003 1/s):
    there the two laws describe measurably different cycles, not the same motion.  The stick
    phase of the smooth law is a fast but finite contraction (last exponent about -2 1/s)
    instead of the projection's -inf."""
    smooth = dataclasses.replace(CHAIN, reg_speed_rad_s=1e-5)
    t, x, _, _ = integrate(CHAIN, 0.0, np.zeros(CHAIN.dim), 300.0)
    t, x, _, _ = integrate(smooth, t, x, t + 80.0, smooth=True, rtol=1e-8, atol=1e-10)
    smooth_cycle = smooth_cycle_from(smooth, t, x)
    floquet = smooth_cycle.floquet_exponents
    assert smooth_cycle.period_s == pytest.approx(cycle.period_s, rel=1e-3)
    assert abs(floquet[0]) < 1e-4
    assert floquet[1] == pytest.approx(cycle.floquet_exponents[1], abs=5e-4)
    for res in spectra:
        assert res.ci_low[0] <= floquet[0] <= res.ci_high[0]
        assert res.ci_low[1] <= floquet[1] <= res.ci_high[1]
