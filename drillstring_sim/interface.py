"""The wire contract of the live system: topic names, joint names, QoS and stamps (no rclpy).

Every node, the recorder, the replay, the demo, the tests and the benchmarks take the names
from here, so a topic is renamed in one place.  The QoS profiles are plain data
(:class:`QosSpec`); :func:`drillstring_sim.ros.support.qos_profile` turns one into an rclpy
``QoSProfile``.

Topics (message type; who publishes):

* ``/clock`` (rosgraph_msgs/Clock; the simulator): simulated time.
* ``/diagnostics`` (diagnostic_msgs/DiagnosticArray; every node): ``"<node>: <task>"`` statuses.
* ``/drillstring/model`` (std_msgs/String, JSON; the simulator, latched): the configuration.
* ``/drillstring/modal_state``, ``/drillstring/lateral_state`` (sensor_msgs/JointState; the
  simulator): modal coordinates; displacement, velocity, contact force at three points.
* ``/drillstring/chaotic``, ``/drillstring/forecast_chaotic`` (std_msgs/Bool; the analysis,
  latched): the live and the forecast flag.
* ``/drillstring/max_lyapunov``, ``/drillstring/forecast_lyapunov`` (std_msgs/Float64; the
  analysis): lambda_max [1/s], live and forecast (latched).
* ``/drillstring/poincare`` (geometry_msgs/PointStamped; the analysis): Poincare points [m].
* ``/drillstring/rpm_advice`` (std_msgs/String, JSON; the analysis, latched): the rpm advice.
* ``/drillstring/stick_slip_severity`` (std_msgs/Float64; the analysis): the stick-slip index
  (w_max - w_min) / (2 w_mean) of the bit speed; ``/drillstring/stick_slip`` (std_msgs/Bool;
  the analysis, latched): its hysteresis flag.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from enum import IntEnum

import numpy as np

NAMESPACE = "/drillstring"

CLOCK = "/clock"
DIAGNOSTICS = "/diagnostics"
MODEL = f"{NAMESPACE}/model"
MODAL_STATE = f"{NAMESPACE}/modal_state"
LATERAL_STATE = f"{NAMESPACE}/lateral_state"
CHAOTIC = f"{NAMESPACE}/chaotic"
MAX_LYAPUNOV = f"{NAMESPACE}/max_lyapunov"
FORECAST_CHAOTIC = f"{NAMESPACE}/forecast_chaotic"
FORECAST_LYAPUNOV = f"{NAMESPACE}/forecast_lyapunov"
POINCARE = f"{NAMESPACE}/poincare"
RPM_ADVICE = f"{NAMESPACE}/rpm_advice"
STICK_SLIP_SEVERITY = f"{NAMESPACE}/stick_slip_severity"
STICK_SLIP = f"{NAMESPACE}/stick_slip"
TORSIONAL_STATE = f"{NAMESPACE}/torsional_state"
#: Every topic of the live system.
TOPICS = (CLOCK, DIAGNOSTICS, MODEL, MODAL_STATE, LATERAL_STATE, TORSIONAL_STATE, CHAOTIC, MAX_LYAPUNOV,
          FORECAST_CHAOTIC, FORECAST_LYAPUNOV, POINCARE, RPM_ADVICE, STICK_SLIP_SEVERITY, STICK_SLIP)

# --- joint names --------------------------------------------------------------------------------
#: Joint names of ``/drillstring/lateral_state``: displacement [m], velocity [m/s] and contact
#: force [N] at the midspan and the two stabilizers, x and y.
LATERAL_NAMES = ("midspan_x", "midspan_y", "stabilizer_top_x", "stabilizer_top_y",
                 "stabilizer_bottom_x", "stabilizer_bottom_y")
#: Joint names after the modal coordinates in ``/drillstring/modal_state``.
SPINDLE_NAME = "spindle"
CONTACT_NAMES = ("contact_top", "contact_bottom")      # upper, lower stabilizer
#: Joint names of ``/drillstring/torsional_state`` (coupled model, ``torsional_modes`` > 0):
#: angle [rad], speed [rad/s] and torque [N m] -- the drive torque at the top drive, the torque
#: on bit at the bit, the wall-friction moment at each stabilizer.
TORSIONAL_NAMES = ("top_drive", "stabilizer_top", "stabilizer_bottom", "bit")
TOP_DRIVE_NAME, BIT_NAME = TORSIONAL_NAMES[0], TORSIONAL_NAMES[-1]


def modal_names(n_modes: int) -> tuple[str, ...]:
    """Joint names of a modal state with ``n_modes`` modes: ``mode_1..mode_n``, the spindle
    angle, the two contact flags."""
    return tuple(f"mode_{i}" for i in range(1, n_modes + 1)) + (SPINDLE_NAME,) + CONTACT_NAMES


#: Joint names after the lateral ones in a coupled model's ``/drillstring/modal_state``
#: (``torsional_modes`` > 0): ``torsion_1..torsion_n`` carry the torsional state entries in
#: position (CoupledSystem order: elastic modal angles, modal speeds -- the inertia top's rigid
#: mode first --, the PI integral; velocity 0), ``bit_mode`` the bit's mode in position (0
#: stuck, +1 / -1 slipping forward / backward).
TORSION_PREFIX = "torsion_"
BIT_MODE_NAME = "bit_mode"


def coupled_modal_names(n_modes: int, n_torsion: int) -> tuple[str, ...]:
    """Joint names of a coupled modal state: :func:`modal_names`, then ``torsion_1..torsion_n``
    and ``bit_mode``."""
    return (modal_names(n_modes) + tuple(f"{TORSION_PREFIX}{i}" for i in range(1, n_torsion + 1))
            + (BIT_MODE_NAME,))


def modal_state_names(n_modes: int, n_torsion: int = 0) -> tuple[str, ...]:
    """Joint names of ``/drillstring/modal_state`` for ``n_modes`` lateral modes: the coupled
    model's (:func:`coupled_modal_names`) when it has ``n_torsion`` > 0 torsional state entries,
    else the lateral model's (:func:`modal_names`).  The sim node publishes these and the
    analysis reads them."""
    return coupled_modal_names(n_modes, n_torsion) if n_torsion > 0 else modal_names(n_modes)


# --- QoS ----------------------------------------------------------------------------------------
@dataclass(frozen=True)
class QosSpec:
    """A QoS profile as plain data (the names of rclpy's policies, lower case)."""

    depth: int
    reliability: str = "reliable"          # reliable | best_effort
    durability: str = "volatile"           # volatile | transient_local
    history: str = "keep_last"             # keep_last | keep_all


#: What rclpy gives for a bare depth of 10 (``create_publisher(type, topic, 10)``): ``/clock``
#: for readers that need every tick, ``/diagnostics``.
DEFAULT_QOS = QosSpec(depth=10)
#: Latched topics (the model JSON, the chaos flags, the advice): a late subscriber gets the last value.
LATCHED_QOS = QosSpec(depth=1, durability="transient_local")
#: Streams that must not lose samples (the estimator needs every modal state): reliable, with
#: a history deep enough to ride out a reader stalled for seconds on a loaded machine (10,000
#: samples = 10 s of wall time at 1000 samples/s; a JointState is ~300 bytes). KEEP_ALL would
#: block the publisher instead, stalling the simulator behind its slowest reader.
RELIABLE_STREAM_QOS = QosSpec(depth=10000)
#: What the analysis subscribes the streams with: best effort, the newest 10,000 samples (50 s
#: at 200 samples/s). A reliable reader in the writer's own process (Fast DDS 2.14 intra-process
#: delivery, every node of ``bringup``) whose history filled stopped receiving for good:
#: ``bench/stall_repro.py`` (README, "Networking / DDS"). A best-effort reader cannot be stalled
#: by the protocol and costs the writer nothing (no acknowledgements, no retransmissions, no
#: sample held for it); what it cannot carry the middleware overwrites (the oldest first) and
#: the analysis sheds on purpose before that (``max_backlog_s``), both counted.
BEST_EFFORT_STREAM_QOS = QosSpec(depth=10000, reliability="best_effort")
#: /clock for a reader that only needs the newest time (best effort: never stalls, costs the
#: simulator nothing).
NEWEST_ONLY_QOS = QosSpec(depth=1, reliability="best_effort")
#: The analysis node's own outputs (lambda_max, Poincare points): reliable, 100 deep.
ANALYSIS_STREAM_QOS = QosSpec(depth=100)


# --- stamps -------------------------------------------------------------------------------------
def split_stamp(t: float) -> tuple[int, int]:
    """Simulated time [s] as (sec, nanosec)."""
    sec = math.floor(t)
    return int(sec), min(999_999_999, int(round((t - sec) * 1e9)))


def split_stamps(t: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """:func:`split_stamp` of an array of times [s]."""
    sec = np.floor(t)
    return sec.astype(np.int64), np.minimum(999_999_999, np.rint((t - sec) * 1e9)).astype(np.int64)


def stamp_seconds(sec: int, nanosec: int) -> float:
    """Header stamp -> simulated time [s] (one formula for node, replay and recorder)."""
    return float(sec) + float(nanosec) * 1e-9


def message_seconds(msg, fallback_s: float) -> float:
    """A message's time [s]: its header stamp, or ``fallback_s`` (receive or log time) for a
    message without a header.  A zero stamp is a time (simulated time starts at 0), not a
    missing one."""
    stamp = getattr(getattr(msg, "header", None), "stamp", None)
    return fallback_s if stamp is None else stamp_seconds(stamp.sec, stamp.nanosec)


# --------------------------------------------------------------------------- diagnostics values
class DiagnosticLevel(IntEnum):
    """``diagnostic_msgs/DiagnosticStatus`` levels (the message carries them as one byte)."""

    OK = 0
    WARN = 1
    ERROR = 2
    STALE = 3


#: How a number that is not available yet is shown on /diagnostics and in reports (never "nan").
NOT_AVAILABLE = "n/a"


def diagnostic_text(value: float | None, fmt: str = ".6g") -> str:
    """``value`` formatted with ``fmt``, or NOT_AVAILABLE for None and non-finite values."""
    if value is None or not math.isfinite(value):
        return NOT_AVAILABLE
    return format(value, fmt)
