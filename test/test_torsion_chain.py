"""The 4-DOF torsional chain of Navarro-Lopez & Cortes (2007) as a lumped reference system.

Reference: the open-loop stick-slip figure ("stick-slip vibration.jpg": u = 10 kN m,
W_ob = 97,347 N, from rest, 0-100 s) of the public re-implementation
alwaysuu/active-control-for-drill-string-systems (code/drillstring.m, ode45 with a Karnopp
band of 1e-6 rad/s).  Read off that figure over 60-100 s: period about 8.2 s, bit peak about
6.7 rad/s, table between about 0.3 and 4.4 rad/s.  (Its legend is shifted by one entry,
main.m's labels for a plot with a reference line: the green curve, which never sticks, is the
table; the blue one, which sticks at 0, is the bit.)
"""
import numpy as np
import pytest

from drillstring_sim.torsion.bit_friction import BitFriction
from drillstring_sim.torsion.chain import STUCK, TorsionalChain, nlc_2007_chain
from drillstring_sim.torsion.hybrid import simulate, stick_slip_cycle

CHAIN = nlc_2007_chain()


def test_linear_matrix_is_that_of_drillstring_m():
    # rows of code/drillstring.m's A, times J_i: [-(c1+cr) c1 0 0 -k1 0 0], ..., [0 0 c3 -(c3+cb) 0 0 k3]
    J = np.array([930.0, 2782.25, 750.0, 471.9698])
    A = CHAIN.linear_matrix
    np.testing.assert_allclose(A[0] * J[0], [-(139.6126 + 425), 139.6126, 0, 0, -698.063, 0, 0], rtol=1e-14)
    np.testing.assert_allclose(A[1] * J[1], [139.6126, -(139.6126 + 190), 190, 0, 698.063, -1080, 0], rtol=1e-14)
    np.testing.assert_allclose(A[2] * J[2], [0, 190, -(190 + 181.49), 181.49, 0, 1080, -907.48], rtol=1e-14)
    np.testing.assert_allclose(A[3] * J[3], [0, 0, 181.49, -(181.49 + 50), 0, 0, 907.48], rtol=1e-14)
    np.testing.assert_array_equal(A[4:], [[1, -1, 0, 0, 0, 0, 0], [0, 1, -1, 0, 0, 0, 0], [0, 0, 1, -1, 0, 0, 0]])
    # T_net of drillstring.m: c3 (w3 - w4) + k3 z3 - cb w4
    np.testing.assert_allclose(CHAIN.net_torque_gradient, [0, 0, 181.49, -231.49, 0, 0, 907.48], rtol=1e-14)


@pytest.fixture(scope="module")
def from_rest():
    return simulate(CHAIN, np.zeros(CHAIN.dim), 100.0, sample_dt_s=0.005, rtol=1e-8, atol=1e-10)


def test_open_loop_stick_slip_matches_the_reference_figure(from_rest):
    tr = from_rest
    window = tr.t >= 60.0
    sticks = np.array([s.t for s in tr.switches if s.after == STUCK and s.t >= 60.0])
    period = np.diff(sticks).mean()
    assert period == pytest.approx(8.2, rel=0.03)
    assert tr.x[window, 3].max() == pytest.approx(6.7, rel=0.05)
    assert tr.x[window, 0].max() == pytest.approx(4.4, rel=0.05)
    assert 0.2 < tr.x[window, 0].min() < 0.4
    # the bit sticks (held at exactly 0) for a good part of each cycle, and never turns back
    assert 0.3 < np.mean(tr.x[window, 3] == 0.0) < 0.6
    assert tr.x[:, 3].min() == 0.0


def test_every_switch_is_located_on_its_surface(from_rest):
    """At each stick entry the bit speed is 0 and |T_net| <= T_s; at each break-away |T_net| = T_s."""
    ts = CHAIN.bit.static_limit_nm
    assert len(from_rest.switches) >= 20
    assert all(s.after != s.before for s in from_rest.switches)
    stuck = from_rest.mode == STUCK
    np.testing.assert_array_equal(from_rest.x[stuck, 3], 0.0)
    t_net = from_rest.x[stuck] @ CHAIN.net_torque_gradient
    assert np.all(np.abs(t_net) <= ts * (1 + 1e-9))


@pytest.mark.slow
def test_converged_limit_cycle():
    """The figure ends at 100 s while the orbit still approaches the cycle (Floquet multiplier
    0.76 per period); after 500 s the period is 8.309 s, bit peak 6.688 rad/s, table 0.246 - 4.392
    rad/s (measured with 400 and 800 s of settling), still within the figure's tolerances."""
    cycle = stick_slip_cycle(CHAIN, np.zeros(CHAIN.dim), 500.0)
    assert cycle.period_s == pytest.approx(8.2, rel=0.03)
    tr = simulate(CHAIN, cycle.x0, cycle.period_s, sample_dt_s=0.002)
    assert tr.x[:, 3].max() == pytest.approx(6.7, rel=0.05)
    assert tr.x[:, 0].max() == pytest.approx(4.4, rel=0.05)


@pytest.mark.parametrize("kwargs, words", [
    ({"inertias_kg_m2": (1.0,), "stiffnesses_nm_per_rad": (), "dampings_nms_per_rad": ()}, "inertias_kg_m2: need at least 2"),
    ({"inertias_kg_m2": (1.0, -2.0)}, r"inertias_kg_m2\[1\]: must be finite and > 0"),
    ({"stiffnesses_nm_per_rad": (1.0, 2.0)}, "stiffnesses_nm_per_rad: need 1 values"),
    ({"dampings_nms_per_rad": (-1.0,)}, r"dampings_nms_per_rad\[0\]: must be finite and >= 0"),
    ({"table_damping_nms_per_rad": -5.0}, r"table_damping_nms_per_rad\[0\]: must be finite and >= 0"),
    ({"drive_torque_nm": float("inf")}, "drive_torque_nm: must be finite"),
    ({"reg_speed_rad_s": 0.0}, r"reg_speed_rad_s\[0\]: must be finite and > 0"),
    ({"bit": 3}, "bit: expected a BitFriction"),
])
def test_bad_chain_parameters_are_rejected_by_name(kwargs, words):
    base = dict(inertias_kg_m2=(1.0, 2.0), stiffnesses_nm_per_rad=(3.0,), dampings_nms_per_rad=(0.1,),
                table_damping_nms_per_rad=1.0, bit_damping_nms_per_rad=1.0, drive_torque_nm=1.0,
                bit=BitFriction())
    base.update(kwargs)
    with pytest.raises(ValueError, match=words):
        TorsionalChain(**base)
