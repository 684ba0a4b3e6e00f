"""The numpy JointState codec against rclpy's own serialisation (the reference): rclpy reads
our bytes back to the same message, we read rclpy's, and malformed input is a ValueError."""
import numpy as np
import pytest
from rclpy.serialization import deserialize_message, serialize_message
from sensor_msgs.msg import JointState

from drillstring_sim.ros.joint_state_cdr import JointStateDecoder, JointStateEncoder

CASES = [  # names, frame_id, (n position, n velocity, n effort)
    (["midspan_x", "midspan_y", "stabilizer_top_x"], "", (3, 3, 3)),
    ([f"mode_{i}" for i in range(1, 11)] + ["spindle", "contact_top", "contact_bottom"], "", (13, 13, 0)),
    (["a", "bb", "ccc", "dddd"], "base_link", (4, 0, 2)),
    ([], "x", (0, 1, 0)),
]


def reference(names, frame_id, sec, nanosec, arrays) -> bytes:
    msg = JointState(name=list(names))
    msg.header.frame_id = frame_id
    msg.header.stamp.sec, msg.header.stamp.nanosec = int(sec), int(nanosec)
    msg.position, msg.velocity, msg.effort = (a.tolist() for a in arrays)
    return serialize_message(msg)


@pytest.mark.parametrize("names, frame_id, sizes", CASES)
def test_encoder_writes_the_bytes_rclpy_writes(names, frame_id, sizes):
    rng = np.random.default_rng(1)
    k = 5
    sec, nanosec = rng.integers(0, 2**31 - 1, k), rng.integers(0, 999_999_999, k)
    arrays = [rng.normal(size=(k, n)) for n in sizes]
    got = JointStateEncoder(names, *sizes, frame_id=frame_id).encode(sec, nanosec, *arrays)
    for i, data in enumerate(got):
        ref = reference(names, frame_id, sec[i], nanosec[i], [a[i] for a in arrays])
        # rclpy leaves its padding bytes uninitialised and its buffer longer than the message:
        # compare what rclpy reads from ours, and the bytes outside padding
        back = deserialize_message(data, JointState)
        assert back.name == list(names) and back.header.frame_id == frame_id
        assert (back.header.stamp.sec, back.header.stamp.nanosec) == (sec[i], nanosec[i])
        for field, a in zip(("position", "velocity", "effort"), arrays):
            assert np.array_equal(np.asarray(getattr(back, field)), a[i])
        same = np.frombuffer(data, np.uint8) == np.frombuffer(ref[:len(data)], np.uint8)
        assert same.sum() >= len(data) - 8 * (len(names) + 4)     # at most the pads differ


@pytest.mark.parametrize("names, frame_id, sizes", CASES)
def test_decoder_reads_what_rclpy_writes(names, frame_id, sizes):
    rng = np.random.default_rng(2)
    decoder = JointStateDecoder()
    for _ in range(3):      # the second and third reuse the cached names
        arrays = [rng.normal(size=n) for n in sizes]
        sec, nanosec = int(rng.integers(0, 1000)), int(rng.integers(0, 999_999_999))
        msg = decoder.decode(reference(names, frame_id, sec, nanosec, arrays))
        assert (msg.sec, msg.nanosec, msg.frame_id, msg.name) == (sec, nanosec, frame_id, tuple(names))
        for got, want in zip((msg.position, msg.velocity, msg.effort), arrays):
            assert np.array_equal(got, want)


def test_decoder_follows_a_change_of_names():
    decoder = JointStateDecoder()
    one = decoder.decode(reference(["a", "b"], "", 1, 0, [np.ones(2), np.zeros(0), np.zeros(0)]))
    two = decoder.decode(reference(["a", "c"], "", 2, 0, [np.ones(2), np.zeros(0), np.zeros(0)]))
    assert one.name == ("a", "b") and two.name == ("a", "c")


@pytest.mark.parametrize("cut", [0, 3, 11, 30, -9])
def test_malformed_bytes_raise_value_error(cut):
    data = reference(["mode_1", "mode_2"], "", 1, 2, [np.ones(2), np.ones(2), np.zeros(0)])
    with pytest.raises(ValueError, match="JointState|CDR"):
        JointStateDecoder().decode(data[:cut] if cut else b"\x01\x01\x00\x00" + data[4:])
