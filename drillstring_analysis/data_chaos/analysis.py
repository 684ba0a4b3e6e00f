"""The data path front end: one measured series in, lambda_max, K, surrogate rank and a verdict out."""
from __future__ import annotations

import time
from dataclasses import dataclass, field

import numpy as np
from scipy import signal
from scipy.spatial import cKDTree

from . import divergence, embedding, surrogates, zero_one

#: lambda * T_mean (nats per mean period) below this is "no exponential divergence" (regular).
LAMBDA_REGULAR = 0.05
#: ... and above this (with a scaling region) is a clear positive exponent.
LAMBDA_CHAOTIC = 0.1
#: Nonlinear prediction gain over the surrogates that counts as determinism (with rank 0).
GAIN_MIN = 0.1
#: 0-1 test thresholds: K above K_CHAOTIC supports chaos, below K_REGULAR supports regular motion.
K_CHAOTIC = 0.5
K_REGULAR = 0.3
#: Filter transients trimmed after decimation, in periods of the cut-off frequency.
EDGE_PERIODS = 4


@dataclass(frozen=True)
class DataChaosSettings:
    """How a measured series is analysed (defaults are what the tests and the bench use)."""

    samples_per_period: float = 32.0   # the analysis rate: samples per mean period after decimation
    min_points: int = 4000             # never decimate below this many samples
    max_points: int = 20000            # embedding stages use the latest this many analysis samples
    max_dimension: int = 10            # Cao: largest total dimension tried (all channels)
    n_ref: int = 1000                  # reference points of Cao / Rosenstein / Kantz
    horizon_periods: float = 12.0      # divergence followed this many median periods (weak chaos,
                                       # lambda T ~ 0.1, needs ~40 to grow from noise to attractor size)
    kantz_radii: tuple[float, ...] = (0.5, 1.0, 2.0)   # x the median nearest-neighbour distance
    n_surrogates: int = 19
    surrogate_length: int = 4096
    zero_one_samples_per_period: float = 6.0
    zero_one_max_points: int = 5000
    seed: int = 0

    def __post_init__(self) -> None:
        checks = {"samples_per_period": self.samples_per_period >= 4, "min_points": self.min_points >= 100, "max_points": self.max_points >= self.min_points,
                  "max_dimension": self.max_dimension >= 2, "n_ref": self.n_ref >= 50,
                  "n_surrogates": self.n_surrogates >= 1, "surrogate_length": self.surrogate_length >= 256,
                  "zero_one_samples_per_period": 2 <= self.zero_one_samples_per_period <= 20,
                  "zero_one_max_points": self.zero_one_max_points >= 200}
        for name, ok in checks.items():
            if not ok:
                raise ValueError(f"{name}: invalid value {getattr(self, name)!r}")
        if not self.kantz_radii or min(self.kantz_radii) <= 0:
            raise ValueError(f"kantz_radii: need positive factors, got {self.kantz_radii!r}")


@dataclass
class DataChaosResult:
    max_lyapunov: float                     # 1/s
    max_lyapunov_range: tuple[float, float]
    delay_s: float
    embedding_dimension: int                # total (delay coordinates x channels)
    zero_one_K: float
    surrogate_rank: int
    verdict: str
    reasons: list[str]
    details: dict = field(default_factory=dict)
    curves: list = field(default_factory=list)               # DivergenceCurve
    zero_one: zero_one.ZeroOneResult | None = None

    def summary(self) -> dict:
        out = {k: getattr(self, k) for k in ("max_lyapunov", "delay_s", "embedding_dimension", "zero_one_K",
                                              "surrogate_rank", "verdict", "reasons")}
        out["max_lyapunov_range"] = list(self.max_lyapunov_range)
        out.update(self.details)
        out["curves"] = [c.brief() for c in self.curves]
        return _finite(out)


def _finite(value):
    """JSON-safe: NaN / inf become None (no NaN is ever published)."""
    if isinstance(value, dict):
        return {k: _finite(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_finite(v) for v in value]
    if isinstance(value, (float, np.floating)):
        return float(value) if np.isfinite(value) else None
    if isinstance(value, (np.integer, np.bool_)):
        return value.item()
    return value


def median_frequency(x: np.ndarray, dt: float) -> float:
    """The frequency [Hz] below which half the power of a scalar series lies.  Its period sets the
    Theiler window and the decimation; unlike the spectral peak it is not fooled by the
    low-frequency end of 1/f noise or the lobe switching of Lorenz, unlike the mean it hardly
    moves when broadband sensor noise is added."""
    f, pxx = signal.welch(x - x.mean(), fs=1.0 / dt, nperseg=min(len(x), 4096))
    cum = np.cumsum(pxx)
    return float(max(f[np.searchsorted(cum, 0.5 * cum[-1])], f[1]))


def decimate(x: np.ndarray, dt: float, band_step: float, step: int) -> tuple[np.ndarray, float]:
    """Zero-phase low-pass at 0.8 of the Nyquist frequency of a ``band_step`` times slower rate
    (sensor noise above the dynamics' band goes), then every ``step``-th sample (step <=
    band_step: short records keep more points than the band needs); the filter's start-up and
    run-out (EDGE_PERIODS cut-off periods) are trimmed at both ends."""
    if band_step < 1.5:
        return x, dt
    sos = signal.butter(6, 0.8 / band_step, output="sos")
    edge = int(EDGE_PERIODS * band_step / 0.4)
    return signal.sosfiltfilt(sos, x, axis=0)[edge:len(x) - edge:step], dt * step


def analyse(series, dt: float, settings: DataChaosSettings = DataChaosSettings()) -> DataChaosResult:
    """lambda_max (Rosenstein and Kantz), the 0-1 test, the surrogate test and the verdict of a
    series ``(n,)`` or ``(n, channels)`` sampled every ``dt`` seconds."""
    wall0 = time.perf_counter()
    if not (np.isfinite(dt) and dt > 0):
        raise ValueError(f"dt: must be a positive sample interval in seconds, got {dt!r}")
    raw = embedding.as_channels(series)
    if len(raw) < 500:
        raise ValueError(f"series: need at least 500 samples, got {len(raw)}")
    f_mean = median_frequency(raw[:, 0], dt)
    band_step = 1.0 / (f_mean * dt * settings.samples_per_period)
    step = int(max(1, min(band_step, len(raw) / settings.min_points)))
    x, dta = decimate(raw, dt, band_step, step)
    x = embedding.as_channels(x[-settings.max_points:])
    period = 1.0 / (f_mean * dta)                              # mean period [analysis samples]
    delays = tuple(embedding.first_minimum_delay(x[:, c], int(4 * period) + 10)[0] for c in range(x.shape[1]))
    theiler = int(min(max(max(delays), round(period)), len(x) // 20))
    cao = embedding.cao(x, delays, max(3, settings.max_dimension // x.shape[1]), theiler, settings.n_ref)
    m = max(2, cao.dimension)
    horizon = int(min(len(x) // 5, max(20, settings.horizon_periods * period)))
    curves = _divergence_curves(x, dta, delays, m, theiler, horizon, settings)
    lam, lam_range, region = _combine_slopes(curves, m)
    sur = surrogates.surrogate_test(x[:, 0], delays[0], min(m, 6), max(1, delays[0]), settings.n_surrogates,
                                    settings.seed, settings.surrogate_length)
    phi, zstep = zero_one.band_limited(raw[:, 0], dt, f_mean, settings.zero_one_samples_per_period)
    zo = zero_one.zero_one_test(phi[:settings.zero_one_max_points], seed=settings.seed, step=zstep)
    t_mean = 1.0 / f_mean
    verdict, reasons = decide(lam * t_mean, lam_range[0] * t_mean, region, cao, sur, zo.k)
    details = {"mean_period_s": t_mean, "analysis_dt_s": dta, "delays_s": [d * dta for d in delays],
               "channels": x.shape[1], "dimension_per_channel": m, "theiler_s": theiler * dta,
               "cao_e1": cao.e1.tolist(), "cao_e2": cao.e2.tolist(), "cao_e2_deviation": cao.e2_deviation,
               "cao_stochastic": cao.stochastic, "scaling_region": region,
               "prediction_error": sur.error, "surrogate_errors": sur.surrogate_errors.tolist(),
               "prediction_gain": sur.gain, "zero_one_step": zstep, "zero_one_points": zo.n_points,
               "n_samples": len(raw), "wall_time_s": time.perf_counter() - wall0}
    return DataChaosResult(lam, lam_range, delays[0] * dta, m * x.shape[1], zo.k, sur.rank, verdict, reasons,
                           details, curves, zo)


def _divergence_curves(x, dt, delays, m, theiler, horizon, settings) -> list:
    curves, rng = [], np.random.default_rng(settings.seed)
    for dim in sorted({max(2, m - 1), m, m + 1}):
        y = embedding.embed(x, delays, dim)
        size = divergence.log_typical_distance(y, rng)
        tree = cKDTree(y[:len(y) - horizon])
        t, s = divergence.rosenstein(y, dt, theiler, horizon, settings.n_ref, tree=tree)
        curves.append(divergence.fitted("rosenstein", dim, None, t, s, size))
        if dim == m:
            base = max(np.exp(s[0]), 1e-3)             # geometric mean nearest-neighbour distance
            radii = [f * base for f in settings.kantz_radii]
            t, ks = divergence.kantz(y, dt, theiler, horizon, np.array(radii), settings.n_ref, tree=tree)
            curves += [divergence.fitted("kantz", dim, float(r), t, s, size) for r, s in zip(radii, ks)]
    return curves


def _combine_slopes(curves, m) -> tuple[float, tuple[float, float], bool]:
    """lambda = median slope of the Rosenstein curves (the embedding dimensions), the range is
    min..max over every curve (dimensions and Kantz radii); only curves with a scaling region
    count, unless none has one.  ``region``: at least half of all the curves (dimensions and
    radii) have one -- a single curve's fit is too fragile a vote for weak chaos."""
    usable = [c for c in curves if c.has_region and np.isfinite(c.slope)] or \
             [c for c in curves if np.isfinite(c.slope)]
    if not usable:
        return float("nan"), (float("nan"), float("nan")), False
    slopes = [c.slope for c in usable]
    point = [c.slope for c in usable if c.method == "rosenstein"] or slopes
    region = 2 * sum(c.has_region for c in curves) >= len(curves)
    return float(np.median(point)), (float(np.min(slopes)), float(np.max(slopes))), region


def decide(lam_per_period: float, lam_low_per_period: float, region: bool, cao: embedding.CaoResult,
           sur: surrogates.SurrogateResult, k: float) -> tuple[str, list[str]]:
    """The verdict (see the package docstring for the rule) and the reasons behind it."""
    deterministic = sur.significant and sur.gain >= GAIN_MIN
    reasons = [f"surrogates: data predicted better than {len(sur.surrogate_errors) - sur.rank} of "
               f"{len(sur.surrogate_errors)}, gain {sur.gain:.2f} -> "
               + ("nonlinear determinism" if deterministic else "consistent with linear noise"),
               f"Cao: max |E2 - 1| = {cao.e2_deviation:.2f} -> " + ("stochastic" if cao.stochastic else "deterministic"),
               f"lambda_max x median period = {lam_per_period:.3f}"
               + (" over a scaling region" if region else " (no scaling region)"),
               f"0-1 test K = {k:.2f}"]
    if lam_per_period < LAMBDA_REGULAR and k < K_REGULAR:
        return "regular", reasons
    if not sur.significant and (cao.stochastic or not region):
        return "noise", reasons
    positive = region and lam_low_per_period > 0 and lam_per_period >= LAMBDA_CHAOTIC
    votes = sum([deterministic, not cao.stochastic, positive, k > K_CHAOTIC])
    if deterministic and positive and votes >= 3:
        return "chaotic", reasons
    return "undetermined", reasons
