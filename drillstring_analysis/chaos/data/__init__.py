"""Chaos from measured signals: lambda_max, the 0-1 test and a surrogate test on a time series.

    from drillstring_analysis.chaos.data import analyse
    result = analyse(series, dt=0.005)          # (n,) or (n, channels), dt in seconds
    result.verdict, result.max_lyapunov, result.summary()

    python -m drillstring_analysis.cli.data_chaos --csv run.csv --column x --column y --dt 0.005 --json

Steps (numpy/scipy, and numba for the divergence curves' pair separations; modules in brackets):

1. Channels are scaled to unit variance; the series is low-pass filtered at 0.8 of the
   Nyquist frequency of ``samples_per_period`` (32) samples per median period (the frequency
   halving the power) and decimated as far as ``min_points`` allows [analysis].
2. Delay per channel: the first minimum of the average mutual information, no later than the
   lag where the autocorrelation (signed: an alternating map is decorrelated) falls below 1/e
   [embedding].
3. Dimension m per channel by Cao's method (first d with E1(d) >= 0.9); E2(d) within 0.1 of 1
   for every d flags a stochastic series.  Several channels are embedded together, m delay
   coordinates each [embedding].
4. lambda_max: Rosenstein's curve at m - 1, m, m + 1 and Kantz's at m for 0.5, 1 and 2 times the
   mean nearest-neighbour distance, neighbours on a KD-tree outside a Theiler window of one
   median period, followed 40 median periods (or four times the saturation time when the
   curve saturates sooner); the linear scaling region of each curve is found automatically.
   lambda is the slope of the curve whose region spans the most e-folds (the small-neighbourhood
   limit) [divergence].  On a sampled flow the local-Jacobian estimate (the mean of the delay
   map's companion form, Sano & Sawada 1985, and its full Jacobian over half a delay, Eckmann
   et al. 1986) replaces it where the two agree within 0.7-1.6x: the divergence slopes of
   flows are biased low [jacobian].  A fit above that band is re-made in more coordinates while
   each divides its lambda by 1.75 or more (false neighbours) [analysis].
   ``max_lyapunov_range`` spans both and every curve with a scaling region.  A chaotic call's
   lambda is "rough" (a reason says why, the verdict stands) below 150 median periods (a map:
   below 2000 samples), on a flow recorded below 20 samples per period, or with an expanded
   uncertainty (95 %: the growth rates' standard error and the estimator's spread) above 15 %
   [analysis].  A map's divergence regions start after its first iteration.
   The analysis rate is 32 samples per median period, or 10 per cycle of the 90 % power
   frequency where the spectrum ends well below Nyquist (Chua's spiral); a coarser such record
   is interpolated (band-limited) to it [analysis].
5. The 0-1 test (modified K_c, median over 100 random c) on the signal band-limited and
   decimated to 6 samples per median period; below 100 decimated samples it is not run [zero_one].
6. Surrogate test: the nonlinear prediction error of the data against 19 IAAFT surrogates;
   rank = how many surrogates predict at least as well (0: p = 0.05), gain = 1 - e / median(e_s)
   [surrogates].
7. Cycles: cut at upward mean crossings of the analysis series; period, peak-to-peak amplitude,
   their cycle-to-cycle variation and the return map of successive amplitudes [cycles].

The verdict (:func:`analysis.decide`).  No single statistic decides: coloured noise has a
positive fixed-window lambda and K ~ 1, a phase-coherent attractor can give a small K, a noisy
limit cycle beats linear surrogates and its divergence curve rises (noise decorrelating around
the cycle), and a surrogate test alone misfires on some noise series.  With lambda measured per
median period T (nats per cycle):

* ``undetermined`` at once for fewer than 500 samples or 20 median periods ("too short: ...");
* ``regular``, regime ``limit cycle``: the cycles repeat -- cycle-to-cycle variation of period
  and amplitude <= 7.5 % and no deterministic structure in the amplitudes' return map (decided
  by the cycles, whatever the divergence curves say); the detail gives the period, the
  amplitude and the variation;
* ``regular`` otherwise: lambda T < 0.05 (no exponential divergence) and K < 0.3 (bounded p, q;
  or the 0-1 test not run);
* ``noise``: at least one surrogate predicts as well as the data (rank > 0) and Cao's E2 is
  flat or the divergence curve has no scaling region (data beating every surrogate, even by a
  small gain, are never called noise: that is heavy noise on a deterministic signal, or the
  5 % chance of a noise series -- both "undetermined");
* ``chaotic``: nonlinear determinism (rank 0 and gain >= 0.1) and a positive exponent (a scaling
  region in at least half of the divergence curves, or in one whose slope the local Jacobians
  confirm; lambda T >= 0.1 and the whole range > 0),
  and at least three of the five indicators (determinism, Cao deterministic, positive exponent,
  K > 0.5, cycles that wander) agree -- the 0-1 test votes but never vetoes (it is unreliable
  on phase-coherent and oversampled flows);
* ``undetermined`` otherwise, e.g. determinism without a clean scaling region (heavy noise on a
  chaotic signal) -- ``reasons`` lists every indicator so an operator sees why.

May import: numpy, scipy, numba and ``chaos/`` only (the CLI and its file readers are
``drillstring_analysis/cli/data_chaos*.py``, the live ``source:=measured`` core is
``live/measured.py``).  Public names: ``analyse``, ``decide``, ``DataChaosSettings``,
``DataChaosResult``, ``Evidence``.
"""
from .analysis import DataChaosResult, DataChaosSettings, Evidence, analyse, decide

__all__ = ["DataChaosResult", "DataChaosSettings", "Evidence", "analyse", "decide"]
