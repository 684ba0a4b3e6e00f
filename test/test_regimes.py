"""The regime vocabulary: the words are the interface (printed, published on /diagnostics,
written to JSON), so they are pinned here as literals; each mapping is checked on its cases."""
from __future__ import annotations

import math

import pytest

from drillstring_analysis.chaos import regimes


def test_words_users_see_are_unchanged():
    assert (regimes.CHAOTIC, regimes.PERIODIC, regimes.QUASI_PERIODIC, regimes.UNDETERMINED) == \
        ("chaotic", "periodic", "quasi-periodic", "undetermined")
    assert (regimes.REGULAR, regimes.LIMIT_CYCLE, regimes.NOISE) == ("regular", "limit cycle", "noise")
    assert (regimes.WAITING, regimes.SETTLING, regimes.INSUFFICIENT_DATA) == \
        ("waiting", "settling", "insufficient-data")
    assert regimes.DATA_VERDICTS == ("chaotic", "regular", "noise", "undetermined")


@pytest.mark.parametrize("low, high, word", [
    (0.01, 0.2, "chaotic"), (-0.2, -0.01, "periodic"), (-0.1, 0.1, "undetermined"),
    (0.0, 0.1, "undetermined"), (-0.1, 0.0, "undetermined"),      # touching 0 is not excluding it
    (math.nan, math.nan, "undetermined"), (0.1, math.inf, "undetermined")])
def test_interval_regime(low, high, word):
    assert regimes.interval_regime(low, high) == word


@pytest.mark.parametrize("lam, word", [(0.2, "chaotic"), (-0.2, "quasi-periodic"), (0.05, None),
                                       (-0.1, None), (math.nan, None), (None, None)])
def test_exponent_regime_needs_a_clear_sign(lam, word):
    assert regimes.exponent_regime(lam, threshold=0.1) == word


def test_period_words_round_trip():
    assert regimes.period_regime(3) == "period-3"
    assert regimes.is_period_regime(regimes.period_regime(1))
    assert not regimes.is_period_regime("quasi-periodic")


def test_model_regime_reads_the_flag_then_the_section():
    assert regimes.model_regime(True, "quasi-periodic") == "chaotic"
    assert regimes.model_regime(False, "quasi-periodic") == "quasi-periodic"
    assert regimes.model_regime(False, "period-2") == "periodic"
    assert regimes.model_regime(False, None) == "periodic"


def test_data_regime_and_chaos_flag():
    assert regimes.data_regime("regular", True) == "limit cycle"
    assert regimes.data_regime("regular", False) == "regular"
    assert regimes.data_regime("chaotic", True) == "chaotic"
    assert [regimes.chaos_flag(v) for v in regimes.DATA_VERDICTS] == [True, False, False, None]


@pytest.mark.parametrize("model, verdict, word", [
    ("chaotic", "chaotic", "agree"), ("periodic", "regular", "agree"), ("quasi-periodic", "regular", "agree"),
    ("periodic", "chaotic", "disagree"), ("chaotic", "regular", "disagree"),
    ("chaotic", "noise", "unknown"), ("chaotic", "undetermined", "unknown"), ("chaotic", None, "unknown"),
    ("settling", "chaotic", "unknown"), ("undetermined", "regular", "unknown")])
def test_agreement(model, verdict, word):
    assert regimes.agreement(model, verdict) == word
