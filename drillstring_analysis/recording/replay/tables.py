"""``replay --csv``: one table per recorded topic, and the replay's own tables next to them."""
from __future__ import annotations

import csv
import json
import math
from pathlib import Path

from ..mcap import Decoder, read_messages
from .result import ReplayResult
from .run import header_seconds


def _flatten(msg, prefix='') -> dict:
    """A message as flat columns (nested fields joined with '.', sequences as JSON)."""
    row = {}
    for name in msg.get_fields_and_field_types():
        value = getattr(msg, name)
        key = prefix + name
        if hasattr(value, 'get_fields_and_field_types'):
            row.update(_flatten(value, key + '.'))
        elif isinstance(value, (list, tuple)) or hasattr(value, 'tolist'):
            items = value.tolist() if hasattr(value, 'tolist') else list(value)
            row[key] = json.dumps([_flatten(v) if hasattr(v, 'get_fields_and_field_types') else v for v in items])
        else:
            row[key] = value.hex() if isinstance(value, bytes) else value
    return row


def _joint_state_row(msg) -> dict:
    row = {}
    for kind in ('position', 'velocity', 'effort'):
        for name, value in zip(msg.name, getattr(msg, kind)):
            row[f'{name}.{kind}'] = value
    return row


def write_csv(path, out_dir, t_from=-math.inf, t_to=math.inf) -> dict:
    """One table per topic (a row per message: t [s] from the header stamp when there is one,
    log_time_ns, then its fields; JointState as one column per joint and quantity)."""
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    decode, rows = Decoder(), {}
    for record in read_messages(path):
        msg = decode(record)
        if msg is None:
            continue
        row = {'log_time_ns': record.log_time_ns}
        if hasattr(msg, 'header'):
            row['t'] = header_seconds(msg)
            if not t_from <= row['t'] <= t_to:
                continue
        row.update(_joint_state_row(msg) if record.type == 'sensor_msgs/msg/JointState' else _flatten(msg))
        rows.setdefault(record.topic, []).append(row)
    written = {}
    for topic, table in rows.items():
        columns = list(dict.fromkeys(k for r in table for k in r))
        target = out_dir / (topic.strip('/').replace('/', '__') + '.csv')
        with open(target, 'w', newline='') as f:
            writer = csv.DictWriter(f, columns)
            writer.writeheader()
            writer.writerows(table)
        written[topic] = target
    return written


def write_result_tables(result: ReplayResult, out_dir) -> None:
    """The replay's own history and transitions next to the recorded topics."""
    summary = result.summary()
    if result.stick_slip:
        summary['stick_slip_speed'] = [{'t': t, 'speed': w} for t, w in result.stick_slip.samples]
    for name in ('history', 'transitions', 'segments', 'measured_history', 'agreement', 'stick_slip_history',
                 'stick_slip_speed', 'lateral_history'):
        table = summary.get(name)
        if table:
            with open(Path(out_dir) / f'replay_{name}.csv', 'w', newline='') as f:
                writer = csv.DictWriter(f, list(table[0]))
                writer.writeheader()
                writer.writerows(table)
