"""Linear stability of steady rotation of the NL&C 2007 chain against simulation.

At steady rotation the bit sees the damping c_b + dT_b/dw, lowered by velocity weakening.
As the drive torque u falls the speed falls, the weakening steepens, and a complex pair of the
slipping Jacobian crosses the imaginary axis (a Hopf point) at u_c = 9263.05 N m, 0.3 % above
the fold u_fold = 9236.34 N m where steady rotation ceases to exist.  Simulation: the bit
sticks from a perturbed steady rotation below u_c and not above it (bisected onset within
0.5 %); likewise in weight on bit at u = 10 kN m.  The stick-slip cycle is not born at u_c: it coexists with stable steady rotation from
about 9.9 kN m (below, the open-loop drive stalls with the bit stuck) up to about 10.55 kN m
(continuation upwards from the u = 10 kN m cycle) -- strongly subcritical, hysteretic.
"""
import numpy as np
import pytest

from drillstring_sim.torsion.chain import STUCK, nlc_2007_chain
from drillstring_sim.torsion.hybrid import integrate, simulate
from drillstring_sim.torsion.stability import (stability_onset, stability_onset_torque, steady_eigenvalues,
                                               steady_speeds, steady_state, with_drive_torque, with_wob)

CHAIN = nlc_2007_chain()
BIT_KICK_RAD_S = 1e-3


def at(u_nm):
    return with_drive_torque(CHAIN, u_nm)


@pytest.fixture(scope="module")
def onset():
    return stability_onset_torque(CHAIN, 9240.0, 9400.0)


def test_steady_rotation_balances_every_torque():
    chain = at(11_000.0)
    (slow, fast) = steady_speeds(chain)  # the balance u(Omega) falls, then rises: two speeds
    assert 0.0 < slow < fast
    for omega in (slow, fast):
        x = steady_state(chain, omega)
        np.testing.assert_allclose(chain.rhs(x, 1), 0.0, atol=1e-9)
    assert len(steady_speeds(at(9000.0))) == 0  # below the fold no steady rotation exists


def test_onset_is_a_hopf_point_just_above_the_fold(onset):
    assert onset == pytest.approx(9263.05, abs=0.05)
    lead = steady_eigenvalues(at(onset))[0]
    assert abs(lead.real) < 1e-6
    assert abs(lead.imag) == pytest.approx(0.995, abs=0.005)  # rad/s: the second torsional mode
    omegas = np.linspace(2.0, 3.0, 2001)
    balance = (CHAIN.table_damping_nms_per_rad + CHAIN.bit_damping_nms_per_rad) * omegas + np.array(
        [CHAIN.bit.slip_torque(w) for w in omegas])
    assert balance.min() == pytest.approx(9236.34, abs=0.05)
    assert onset > balance.min()


def test_simulated_decay_rate_matches_the_leading_eigenvalue(onset):
    """5 % above onset a small kick on the bit decays at Re(lambda_1) (peaks of |w_b - Omega|)."""
    chain = at(1.05 * onset)
    omega = steady_speeds(chain)[-1]
    x0 = steady_state(chain, omega)
    x0[chain.bit_index] += BIT_KICK_RAD_S
    tr = simulate(chain, x0, 120.0, sample_dt_s=0.01)
    dev = np.abs(tr.x[:, chain.bit_index] - omega)
    peaks = [i for i in range(1, len(dev) - 1) if dev[i] >= dev[i - 1] and dev[i] > dev[i + 1] and tr.t[i] > 30.0]
    rate = np.polyfit(tr.t[peaks], np.log(dev[peaks]), 1)[0]
    assert rate == pytest.approx(steady_eigenvalues(chain)[0].real, rel=0.05)


def _bit_sticks_from_steady_rotation(chain, fallback_state, duration_s=300.0):
    """Whether a steady rotation of ``chain`` (or ``fallback_state`` where none exists), kicked
    by 1e-3 rad/s at the bit, sticks within ``duration_s``."""
    speeds = steady_speeds(chain)
    x0 = steady_state(chain, speeds[-1]) if len(speeds) else fallback_state.copy()
    x0[chain.bit_index] += BIT_KICK_RAD_S
    switches = integrate(chain, 0.0, x0, duration_s, rtol=1e-8, atol=1e-10)[3]
    return any(s.after == STUCK for s in switches)


def _simulated_onset(vary, predicted, sticks_above):
    """Bisection of "a kicked steady rotation sticks" over ``vary``'s parameter in
    [0.98, 1.02] x ``predicted``, 4 halvings (a bracket 0.25 % wide); runs where no steady
    rotation exists start from the one at ``predicted``."""
    at_onset = vary(CHAIN, predicted)
    x_onset = steady_state(at_onset, steady_speeds(at_onset)[-1])
    low, high = 0.98 * predicted, 1.02 * predicted
    unstable, stable = (high, low) if sticks_above else (low, high)
    assert _bit_sticks_from_steady_rotation(vary(CHAIN, unstable), x_onset)
    assert not _bit_sticks_from_steady_rotation(vary(CHAIN, stable), x_onset)
    for _ in range(4):
        mid = 0.5 * (stable + unstable)
        if _bit_sticks_from_steady_rotation(vary(CHAIN, mid), x_onset):
            unstable = mid
        else:
            stable = mid
    return 0.5 * (stable + unstable)


def test_simulated_loss_of_steady_rotation_matches_the_prediction_in_drive_torque(onset):
    """Below the fold (0.9971 u_c) there is no steady rotation."""
    assert _simulated_onset(with_drive_torque, onset, sticks_above=False) == pytest.approx(onset, rel=0.005)


def test_simulated_loss_of_steady_rotation_matches_the_prediction_in_wob():
    """At u = 10 kN m steady rotation loses stability as the weight on bit rises, at a Hopf point
    W_c = 106.22 kN (fold 0.4 % higher)."""
    wob_c = stability_onset(CHAIN, with_wob, 97_347.0, 106_400.0)
    assert wob_c == pytest.approx(106_220.0, rel=5e-4)
    assert _simulated_onset(with_wob, wob_c, sticks_above=True) == pytest.approx(wob_c, rel=0.005)


@pytest.mark.slow
def test_stick_slip_branch_coexists_with_stable_steady_rotation():
    """Both branches at u = 10.4 kN m (12 % above u_c): a kicked steady rotation stays steady,
    while the stick-slip cycle continued upwards from u = 10 kN m persists; by 10.7 kN m the
    continued cycle has jumped to steady rotation."""
    x = integrate(CHAIN, 0.0, np.zeros(CHAIN.dim), 200.0, rtol=1e-8, atol=1e-10)[1]
    sticking = {}
    for u in (10_100.0, 10_200.0, 10_300.0, 10_400.0, 10_500.0, 10_600.0, 10_700.0):
        t, x, _, switches = integrate(at(u), 0.0, x, 200.0, rtol=1e-8, atol=1e-10)
        sticking[u] = sum(1 for s in switches if s.after == STUCK and s.t > 100.0)
    assert sticking[10_400.0] >= 10  # about 12 cycles of 8.3 s in 100 s
    assert sticking[10_700.0] == 0
    assert steady_eigenvalues(at(10_400.0))[0].real < 0.0
    assert not _bit_sticks_from_steady_rotation(at(10_400.0), None, duration_s=200.0)
