"""Reading a measured series: CSV with a header row, NPZ, or one field of an MCAP topic.

Each reader returns ``(values (n, channels), dt [s])``.  Bad input raises ValueError naming
the option or field (the executable turns it into one line and exit status 2).
"""
from __future__ import annotations

import csv

import numpy as np

from drillstring_sim import interface

from drillstring_analysis.live.measured import field_value
from drillstring_analysis.recording.mcap import ReadReport, SchemaDecoder, read_messages

#: Sample times may jitter by this share of the mean interval and still count as uniform.
UNIFORM_TOL = 0.01


def interval_from_times(t: np.ndarray, name: str) -> float:
    """The sample interval [s] of uniformly spaced, increasing times ``t``."""
    t = np.asarray(t, dtype=float)
    if len(t) < 2 or not np.all(np.isfinite(t)):
        raise ValueError(f"{name}: need at least two finite sample times")
    steps = np.diff(t)
    dt = float(np.median(steps))
    if not dt > 0 or np.max(np.abs(steps - dt)) > UNIFORM_TOL * dt:
        raise ValueError(f"{name}: samples are not uniformly spaced in time (median step {dt:g} s, "
                         f"steps from {steps.min():g} to {steps.max():g} s); resample first")
    return dt


def check_dt(dt: float | None) -> float:
    if dt is None or not (np.isfinite(dt) and dt > 0):
        raise ValueError(f"--dt: must be a positive sample interval in seconds, got {dt!r}")
    return float(dt)


def read_csv(path: str, columns: list[str], dt: float | None, time_column: str | None) -> tuple[np.ndarray, float]:
    with open(path, newline="", encoding="utf-8") as handle:
        rows = list(csv.reader(handle))
    if not rows:
        raise ValueError(f"--csv: {path} is empty")
    header = [h.strip() for h in rows[0]]
    wanted = columns + ([time_column] if time_column else [])
    for name in wanted:
        if name not in header:
            option = "--time-column" if name == time_column else "--column"
            raise ValueError(f"{option}: no column {name!r} in {path} (columns: {', '.join(header)})")
    table = {}
    for name in wanted:
        col = header.index(name)
        try:
            table[name] = np.array([float(r[col]) for r in rows[1:] if r], dtype=float)
        except (ValueError, IndexError):
            raise ValueError(f"--column: column {name!r} of {path} has a missing or non-numeric value") from None
    step = interval_from_times(table[time_column], f"--time-column {time_column}") if time_column else check_dt(dt)
    return np.column_stack([table[c] for c in columns]), step


def read_npz(path: str, columns: list[str], dt: float | None, time_column: str | None) -> tuple[np.ndarray, float]:
    with np.load(path) as data:
        names = list(data.keys())
        if not columns:
            columns = [k for k in names if k not in (time_column, "t", "time", "dt")]
            if len(columns) != 1:
                raise ValueError(f"--column: {path} holds {', '.join(names)}; name the array(s) to analyse")
        for name in columns + ([time_column] if time_column else []):
            if name not in names:
                raise ValueError(f"--column: no array {name!r} in {path} (arrays: {', '.join(names)})")
        arrays = [np.asarray(data[c], dtype=float) for c in columns]
        if dt is None and time_column is None and "dt" in names:
            dt = float(data["dt"])
        step = interval_from_times(data[time_column], f"--time-column {time_column}") if time_column else check_dt(dt)
    cols = [a[:, None] if a.ndim == 1 else a for a in arrays]
    if len({len(c) for c in cols}) != 1 or any(c.ndim != 2 for c in cols):
        raise ValueError("--column: the arrays must be 1-D or 2-D with the same length")
    return np.hstack(cols), step


def read_mcap(path: str, topic: str, fields: list[str]) -> tuple[np.ndarray, float]:
    """Values of ``fields`` on every message of ``topic``, in log-time order; times from the
    header stamp when there is one (a zero stamp is time 0), else the log time."""
    if not topic:
        raise ValueError("--topic: give the topic to read from the MCAP file")
    if not fields:
        raise ValueError("--field: give the message field to analyse (e.g. data, position[0])")
    times, rows = [], []
    for msg, log_time_ns in _decoded(path, topic):
        rows.append(_field_values(msg, fields, topic))
        times.append(interface.message_seconds(msg, log_time_ns * 1e-9))
    if not rows:
        raise ValueError(f"--topic: no messages on {topic!r} in {path}")
    return np.array(rows, dtype=float), interval_from_times(np.array(times), f"--topic {topic} (sample times)")


def _field_values(msg, fields: list[str], topic: str) -> list[float]:
    try:
        return [field_value(msg, f) for f in fields]
    except (KeyError, ValueError, IndexError, TypeError):
        bad = next(f for f in fields if not _has(msg, f))
        raise ValueError(f"--field: {bad!r} is not a numeric field of {topic} "
                         f"({type(msg).__name__}: {', '.join(_fields(msg))})") from None


def _decoded(path: str, topic: str) -> list:
    """(decoded message, log time [ns]) of every readable message on ``topic``, by log time."""
    report, decode, out = ReadReport(), SchemaDecoder(), []
    for record in read_messages(path, report):
        msg = decode(record) if record.topic == topic else None
        if msg is not None:
            out.append((msg, record.log_time_ns))
    if not report.messages and report.problems:
        raise ValueError(f"--mcap: {path} is not a readable MCAP file ({'; '.join(report.problems)})")
    if not out and decode.failures:
        raise ValueError(f"--topic: no message on {topic!r} could be decoded ({'; '.join(decode.problems())})")
    return sorted(out, key=lambda item: item[1])


def _fields(msg) -> list[str]:
    """The field names of a decoded message (generated classes have __slots__, schema-decoded
    ones plain attributes)."""
    slots = getattr(msg, "__slots__", None) or [k for k in vars(msg) if not k.startswith("_")]
    return [s.lstrip("_") for s in slots]


def _has(msg, path: str) -> bool:
    try:
        field_value(msg, path)
        return True
    except (KeyError, ValueError, IndexError, TypeError):
        return False
