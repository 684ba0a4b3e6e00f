"""replay's lateral path (``recording/replay/whirl.py``) without DDS: the node's whirl monitor
over recorded lateral states, the torsional verdict followed as the node follows it, and the
comparison with the lateral words the node put on /diagnostics.  The recorded runs through the
node are in test_live_dysfunction (a node's recording replayed) and test_replay (the live run).
"""
from types import SimpleNamespace

import numpy as np

from drillstring_sim.interface import LATERAL_NAMES

from drillstring_analysis.live.dysfunctions import Dysfunctions
from drillstring_analysis.live.stick_slip_monitor import MODEL_BIT_SPEED_FIELD, SpeedStickSlip
from drillstring_analysis.live.whirl_monitor import LateralWhirl
from drillstring_analysis.recording.replay.stick_slip import StickSlipPath
from drillstring_analysis.recording.replay.whirl import WhirlPath, agreement_lines
from test_live_dysfunction import CYCLE_LATERAL_DT, CYCLE_S, DT, SLIP_S, STICK_S, lateral_sample, torsional_state
from test_stick_slip import relaxation


def _lateral_msg(position, effort):
    return SimpleNamespace(name=list(LATERAL_NAMES), position=position, velocity=position, effort=effort)


def _cycle_then_whirl(t_change=120.0, t_end=170.0):
    """(torsional (t, msg) list, lateral (t, position, effort) list): the stick-slip cycle of
    test_live_dysfunction (the string on the wall, whirling backward at -2 Hz, while it slips)
    until ``t_change``, then the bit turning steadily and the whirl throughout."""
    t_tors = np.arange(0.0, t_end, DT)
    w = np.where(t_tors < t_change, relaxation(t_tors, STICK_S, SLIP_S, 20.0), 20.0)
    lateral = []
    for t in np.arange(0.0, t_end, CYCLE_LATERAL_DT):
        slipping = t >= t_change or np.mod(t, CYCLE_S) > STICK_S
        lateral.append((t, *(lateral_sample(t, -2.0) if slipping else (np.zeros(6), np.zeros(6)))))
    return [(t, torsional_state(t, v)) for t, v in zip(t_tors, w)], lateral


def _in_file_order(torsional, lateral):
    """Both streams merged by sample time, the torsional message first at a tie (as recorded)."""
    items = [(t, 0, m) for t, m in torsional] + [(t, 1, (p, e)) for t, p, e in lateral]
    return sorted(items, key=lambda item: (item[0], item[1]))


def test_the_replayed_lateral_words_are_the_nodes_over_stick_slip_cycles():
    """The node's classes fed as its callbacks feed them (Dysfunctions) and the replay's paths fed
    the same messages in file order give the same word at every estimate: stable over the
    cycles (the window follows the torsional period), backward whirl once the bit turns."""
    torsional, lateral = _cycle_then_whirl()
    node = Dysfunctions(SpeedStickSlip(MODEL_BIT_SPEED_FIELD), whirl=LateralWhirl())
    speed, path = StickSlipPath(MODEL_BIT_SPEED_FIELD), WhirlPath()
    node_words = []
    for t, kind, item in _in_file_order(torsional, lateral):
        if kind == 0:
            node.feed_model_speed(item, 0.0)
            path.follow_torsion(speed.feed(item, 0.0, -np.inf, np.inf))
            continue
        if node.whirl.feed_state(t, LATERAL_NAMES, item[0], item[0], item[1]):
            node_words.append((node.whirl.last.t, node.whirl.regime(chaotic=False)))
        path.feed_state(t, _lateral_msg(*item), chaotic=False)
    assert [(u.t, u.regime) for u in path.updates] == node_words
    assert path.agreement()["replayed_words"] == ["stable", "backward whirl"]
    assert speed.changes() and speed.changes()[0].flag is True      # the cycles were stick-slip


def _status(word):
    """A /diagnostics array as decoded: one status with the lateral word among its values."""
    values = [SimpleNamespace(key="torsional_regime", value="stable"), SimpleNamespace(key="lateral_regime", value=word)]
    return SimpleNamespace(status=[SimpleNamespace(name="drillstring_analysis: chaos", values=values)])


def _whirl_then_chaos(chaotic_from_s=20.0, t_end=40.0):
    path = WhirlPath()
    for t in np.arange(0.0, t_end, CYCLE_LATERAL_DT):
        path.feed_state(t, _lateral_msg(*lateral_sample(t, 1.3)), chaotic=t >= chaotic_from_s)
    return path


def test_the_chaos_flag_makes_the_word_chaotic_lateral_and_the_recorded_words_are_compared_in_order():
    path = _whirl_then_chaos()
    assert path.agreement()["replayed_words"] == ["forward whirl", "chaotic lateral"]
    assert [u.direction for u in path.updates][-1] == "forward"
    for i, word in enumerate(["waiting", "waiting", "forward whirl", "forward whirl", "chaotic lateral"]):
        path.feed_diagnostics(_status(word), float(i))
    a = path.agreement()
    assert a["recorded_words"] == ["forward whirl", "chaotic lateral"] and a["same_order"]
    assert a["recorded_statuses"] == 5
    assert agreement_lines(a) == ["lateral: recorded forward whirl -> chaotic lateral (5 statuses), replayed "
                                  "forward whirl -> chaotic lateral: the same words in the same order"]


def test_a_recorded_word_the_replay_never_gave_is_a_disagreement():
    path = _whirl_then_chaos()
    for i, word in enumerate(["chaotic lateral", "forward whirl"]):          # the wrong order
        path.feed_diagnostics(_status(word), float(i))
    assert not path.agreement()["same_order"]
    assert agreement_lines(path.agreement())[0].endswith("the words differ")


def test_a_late_recorder_and_a_missed_word_still_agree_but_a_window_is_not_compared():
    path = _whirl_then_chaos()
    path.feed_diagnostics(_status("chaotic lateral"), 0.0)                   # subscribed after the whirl word
    assert path.agreement()["same_order"]
    limited = WhirlPath(whole_file=False)
    limited.updates, limited.recorded = path.updates, path.recorded
    assert not limited.agreement()["same_order"] and not limited.agreement()["compared"]
    assert "not compared with the 1 recorded statuses" in agreement_lines(limited.agreement())[0]


def test_a_file_without_statuses_says_there_is_nothing_to_compare():
    line, = agreement_lines(_whirl_then_chaos().agreement())
    assert line.startswith("lateral: no lateral_regime on /diagnostics in the file: nothing to compare")
    assert "replayed: forward whirl -> chaotic lateral" in line
