"""Chaos from measured series (drillstring_analysis.data_chaos) on signals made here with scipy.

Reference values: Lorenz (sigma 10, rho 28, beta 8/3) lambda_max = 0.906 1/s (Sprott 2003,
also this package's tangent-space estimator: 0.904); Henon (a 1.4, b 0.3) 0.419 per iteration.
The drill-string checks (slow) compare with the tangent-space lambda of the model itself.
"""
import json

import numpy as np
import pytest
from scipy import signal
from scipy.integrate import solve_ivp

from drillstring_analysis.data_chaos import analyse, embedding, surrogates, zero_one
from drillstring_analysis.data_chaos.divergence import scaling_region

LORENZ_LAMBDA = 0.906
HENON_LAMBDA = 0.419


def lorenz_x(n=10_000, dt=0.01, seed=0):
    u0 = np.random.default_rng(seed).normal(size=3) + [1.0, 1.0, 20.0]
    rhs = lambda t, u: [10 * (u[1] - u[0]), u[0] * (28 - u[2]) - u[1], u[0] * u[1] - 8 / 3 * u[2]]
    t = 20.0 + np.arange(n) * dt                      # 20 s transient onto the attractor
    return solve_ivp(rhs, (0, t[-1]), u0, t_eval=t, method="DOP853", rtol=1e-9, atol=1e-9).y[0]


def henon_x(n=500, seed=0):
    x, y = 0.1 * np.random.default_rng(seed).random(), 0.0
    out = np.empty(n + 1000)
    for i in range(len(out)):
        x, y = 1 - 1.4 * x * x + y, 0.3 * x
        out[i] = x
    return out[1000:]


def periodic(n=10_000, dt=0.01):
    """A period-1.0137 s wave with a harmonic (the period is no whole number of samples)."""
    w = 2 * np.pi / 1.0137 * np.arange(n) * dt
    return np.sin(w) + 0.4 * np.sin(2 * w + 1.0)


def quasi_periodic(n=10_000, dt=0.01):
    t = np.arange(n) * dt
    return np.sin(2 * np.pi * t) + 0.7 * np.sin(2 * np.pi * (np.sqrt(5) - 1) / 2 * 1.7 * t)


def ar1(n=10_000, a=0.95, seed=1):
    return signal.lfilter([1.0], [1.0, -a], np.random.default_rng(seed).normal(size=n))


def pink(n=10_000, seed=2):
    rng = np.random.default_rng(seed)
    f = np.fft.rfftfreq(n)
    spec = rng.normal(size=len(f)) + 1j * rng.normal(size=len(f))
    spec[0] = 0.0
    spec[1:] /= np.sqrt(f[1:])
    return np.fft.irfft(spec, n)


def with_noise(x, snr_db, seed=5):
    return x + np.random.default_rng(seed).normal(size=x.shape) * x.std() * 10 ** (-snr_db / 20)


@pytest.fixture(scope="module")
def lorenz():
    return lorenz_x()


@pytest.fixture(scope="module")
def lorenz_result(lorenz):
    return analyse(lorenz, 0.01)


# ----------------------------------------------------------------------------- targets

def test_lorenz_lambda_within_10_percent_with_automatic_region(lorenz_result):
    r = lorenz_result
    assert r.verdict == "chaotic", r.reasons
    assert abs(r.max_lyapunov - LORENZ_LAMBDA) < 0.10 * LORENZ_LAMBDA, r.max_lyapunov
    low, high = r.max_lyapunov_range
    assert 0 < low <= r.max_lyapunov <= high
    assert r.details["scaling_region"]
    fitted = [c for c in r.curves if c.method == "rosenstein" and c.dimension == r.details["dimension_per_channel"]][0]
    start, end = fitted.region
    assert end - start > 1.0 and end < 8.0        # the linear part, before the saturation at ~5 s
    assert r.embedding_dimension == 3
    assert r.zero_one_K > 0.95


def test_henon_lambda_within_5_percent():
    r = analyse(henon_x(), 1.0)
    assert r.verdict == "chaotic", r.reasons
    assert abs(r.max_lyapunov - HENON_LAMBDA) < 0.05 * HENON_LAMBDA, r.max_lyapunov
    assert r.delay_s == 1.0 and r.embedding_dimension == 2
    assert r.zero_one_K > 0.95


@pytest.mark.parametrize("make", [periodic, quasi_periodic], ids=["periodic", "quasi-periodic"])
def test_regular_signals_have_no_exponent(make):
    r = analyse(make(), 0.01)
    assert r.verdict == "regular", r.reasons
    assert abs(r.max_lyapunov) < 0.1 * LORENZ_LAMBDA


@pytest.mark.parametrize("make", [lambda: np.random.default_rng(3).normal(size=10_000), ar1, pink],
                         ids=["white", "AR(1)", "1/f"])
def test_noise_is_noise_never_chaos(make):
    r = analyse(make(), 0.01)
    assert r.verdict == "noise", r.reasons
    assert r.surrogate_rank > 0                    # the data are no more predictable than the surrogates


def test_lorenz_at_30_db_still_chaotic(lorenz):
    r = analyse(with_noise(lorenz, 30), 0.01)
    assert r.verdict == "chaotic", r.reasons
    assert abs(r.max_lyapunov - LORENZ_LAMBDA) < 0.15 * LORENZ_LAMBDA, r.max_lyapunov


@pytest.mark.parametrize("snr_db", [20, 10, 0])
def test_noisy_lorenz_is_never_called_regular_or_noise(lorenz, snr_db):
    r = analyse(with_noise(lorenz, snr_db), 0.01)
    assert r.verdict in ("chaotic", "undetermined"), (snr_db, r.reasons)


@pytest.mark.parametrize("make, bound", [(periodic, 0.1), (quasi_periodic, 0.2)], ids=["periodic", "quasi"])
def test_zero_one_test_regular_at_20_db(make, bound):
    x = with_noise(make(20_000), 20)
    phi, step = zero_one.band_limited(x, 0.01, frequency_hz=1.0)
    assert 4 <= 100 / step <= 8
    k = zero_one.zero_one_test(phi).k
    assert k < bound, k


def test_zero_one_test_chaotic_lorenz(lorenz):
    phi, _ = zero_one.band_limited(lorenz, 0.01, frequency_hz=1 / 0.75)   # the lobe period, 6 samples each
    assert zero_one.zero_one_test(phi).k > 0.95


# ----------------------------------------------------------------------------- building blocks

def test_theiler_neighbours_match_brute_force():
    rng = np.random.default_rng(0)
    y = np.cumsum(rng.normal(size=(600, 3)), axis=0) * 0.1 + rng.normal(size=(600, 3))
    refs = np.arange(0, 600, 7)
    j, d = embedding.neighbours_outside(y, refs, theiler=15, k=3)
    full = np.linalg.norm(y[refs, None, :] - y[None, :, :], axis=-1)          # the O(N^2) reference
    full[np.abs(refs[:, None] - np.arange(600)[None, :]) <= 15] = np.inf
    expect = np.argsort(full, axis=1)[:, :3]
    assert np.array_equal(j, expect)
    assert np.allclose(d, np.take_along_axis(full, expect, axis=1))


def test_delay_and_cao():
    x = embedding.as_channels(henon_x(2000))
    tau, _ = embedding.first_minimum_delay(x[:, 0], 50)
    assert tau == 1
    c = embedding.cao(x, (1,))
    assert c.dimension == 2 and not c.stochastic
    white = embedding.as_channels(np.random.default_rng(0).normal(size=5000))
    assert embedding.cao(white, (1,)).stochastic
    lorenz = embedding.as_channels(lorenz_x(5000))
    tau, _ = embedding.first_minimum_delay(lorenz[:, 0], 100)
    assert 15 <= tau <= 18                          # 0.15-0.18 s, the usual first minimum for Lorenz x


def test_iaaft_keeps_distribution_and_spectrum(lorenz):
    x = lorenz[:4096]
    s = surrogates.iaaft(x, np.random.default_rng(0))
    assert np.array_equal(np.sort(s), np.sort(x))
    a, b = np.abs(np.fft.rfft(x)), np.abs(np.fft.rfft(s))
    assert np.linalg.norm(a - b) / np.linalg.norm(a) < 0.05
    assert abs(np.corrcoef(x, s)[0, 1]) < 0.5      # a different realisation


def test_scaling_region_of_a_synthetic_curve():
    t = np.linspace(0, 20, 200)
    s = np.minimum(-4 + 0.8 * t, 0.0) + 0.02 * np.sin(7 * t)   # slope 0.8 until saturation at t = 5
    slope, (a, b), found = scaling_region(t, s)
    assert found and abs(slope - 0.8) < 0.02 and b <= 5.0 and b - a > 2.5
    flat = np.full_like(t, -3.0) + 0.01 * np.sin(3 * t)
    assert not scaling_region(t, flat)[2]


def test_multichannel_embedding_of_lorenz_x_and_y():
    rhs = lambda t, u: [10 * (u[1] - u[0]), u[0] * (28 - u[2]) - u[1], u[0] * u[1] - 8 / 3 * u[2]]
    t = 20 + np.arange(10_000) * 0.01
    sol = solve_ivp(rhs, (0, t[-1]), [1, 1, 20], t_eval=t, method="DOP853", rtol=1e-9, atol=1e-9)
    r = analyse(sol.y[:2].T, 0.01)
    assert r.details["channels"] == 2 and r.embedding_dimension % 2 == 0
    assert r.verdict == "chaotic"
    assert abs(r.max_lyapunov - LORENZ_LAMBDA) < 0.15 * LORENZ_LAMBDA


def test_bad_series_name_the_field():
    with pytest.raises(ValueError, match="dt"):
        analyse(np.arange(1000.0), 0.0)
    with pytest.raises(ValueError, match="NaN"):
        analyse(np.r_[np.ones(999), np.nan], 0.01)
    with pytest.raises(ValueError, match="at least 500"):
        analyse(np.random.default_rng(0).normal(size=100), 0.01)


def test_summary_is_json_without_nan(lorenz_result):
    text = json.dumps(lorenz_result.summary(), allow_nan=False)
    data = json.loads(text)
    for key in ("max_lyapunov", "max_lyapunov_range", "delay_s", "embedding_dimension", "zero_one_K",
                "surrogate_rank", "verdict", "reasons"):
        assert key in data


# ----------------------------------------------------------------------------- the drill string

def midspan_record(rpm, revolutions=300.0, snr_db=30.0, seed=7):
    """Midspan displacement (x, y) [m] at 200 Hz after 2000 settling revolutions, with white
    sensor noise at ``snr_db``."""
    from drillstring_sim import integrator
    from drillstring_sim.config import ModelConfig
    from drillstring_sim.dynamics import ModalSystem
    system = ModalSystem.from_config(ModelConfig())
    settle = integrator.simulate(system, rpm, revolutions=2000, sampling="none")
    run = integrator.simulate(system, rpm, revolutions=revolutions, state=settle.final,
                              sampling="rate", sample_rate_hz=200)
    return with_noise(run.points["midspan_displacement"], snr_db, seed)


@pytest.mark.slow
@pytest.mark.parametrize("rpm, verdict", [(45.0, "regular"), (55.0, "chaotic")])
def test_drill_string_midspan_agrees_with_tangent_space_lambda(rpm, verdict):
    from drillstring_analysis.operating_point import analyse_point
    from drillstring_sim.config import ModelConfig
    model = analyse_point(ModelConfig(), rpm)          # tangent space: -0.47 1/s at 45, +0.29..0.38 at 55
    assert (model.max_lyapunov > 0) == (verdict == "chaotic")
    r = analyse(midspan_record(rpm), 1 / 200)
    assert r.details["channels"] == 2
    assert r.verdict == verdict, r.reasons
    if verdict == "regular":
        assert abs(r.max_lyapunov) < 0.05
    else:
        assert r.max_lyapunov_range[0] > 0
