"""The wire contract (drillstring_sim.interface): names, stamps and the QoS it describes."""
import json
import math
from types import SimpleNamespace

import numpy as np
import pytest

from drillstring_sim import interface


def test_stamps_round_trip_to_the_nanosecond():
    for t in (0.0, 1e-9, 0.5, 41.999_999_999_6, 12345.678_901_234):
        sec, nanosec = interface.split_stamp(t)
        assert 0 <= nanosec <= 999_999_999
        assert interface.stamp_seconds(sec, nanosec) == pytest.approx(t, abs=1e-9)
    t = np.array([0.0, 0.25, 7.000_000_000_4, 99.999_999_999_9])
    sec, nanosec = interface.split_stamps(t)
    assert [interface.split_stamp(x) for x in t] == list(zip(sec.tolist(), nanosec.tolist()))


def test_a_zero_stamp_is_a_time_and_a_missing_header_the_fallback():
    zero = SimpleNamespace(header=SimpleNamespace(stamp=SimpleNamespace(sec=0, nanosec=0)))
    later = SimpleNamespace(header=SimpleNamespace(stamp=SimpleNamespace(sec=3, nanosec=250_000_000)))
    assert interface.message_seconds(zero, fallback_s=17.0) == 0.0
    assert interface.message_seconds(later, fallback_s=17.0) == 3.25
    assert interface.message_seconds(SimpleNamespace(data=1.0), fallback_s=17.0) == 17.0


def test_modal_names_are_the_modes_then_spindle_then_contacts():
    assert interface.modal_names(2) == ("mode_1", "mode_2", "spindle", "contact_top", "contact_bottom")
    assert len(set(interface.LATERAL_NAMES)) == 6
    # the coupled model's modal state (the sim node's and the analysis's names): then its torsional entries
    assert interface.modal_state_names(2) == interface.modal_names(2)
    assert interface.modal_state_names(2, 3) == interface.modal_names(2) + ("torsion_1", "torsion_2", "torsion_3",
                                                                            "bit_mode")


def test_every_topic_is_absolute_and_once():
    assert len(set(interface.TOPICS)) == len(interface.TOPICS)
    assert all(t.startswith("/") and " " not in t for t in interface.TOPICS)
    assert {t for t in interface.TOPICS if t.startswith(interface.NAMESPACE + "/")} == \
        set(interface.TOPICS) - {interface.CLOCK, interface.DIAGNOSTICS}


def test_diagnostic_text_never_shows_nan():
    assert interface.diagnostic_text(0.12345, ".3f") == "0.123"
    assert [interface.diagnostic_text(v) for v in (None, math.nan, math.inf)] == [interface.NOT_AVAILABLE] * 3


def test_json_safe_values():
    from drillstring_analysis.chaos.values import finite_or_none, json_safe
    assert finite_or_none(np.float32(2.5)) == 2.5 and finite_or_none(math.nan) is None and finite_or_none(None) is None
    out = json_safe({"a": (np.float64(1.0), math.inf), "b": np.int64(3), "c": [np.bool_(True), "x"]})
    assert out == {"a": [1.0, None], "b": 3, "c": [True, "x"]}
    assert json.loads(json.dumps(out, allow_nan=False)) == out
