"""``--settings``: the analysis node's parameter names and checks, for both analysis paths."""
from __future__ import annotations

import json
from dataclasses import asdict, fields
from pathlib import Path

import yaml

from drillstring_analysis import live
from drillstring_analysis.live.whirl_monitor import WhirlMonitorSettings
from drillstring_analysis.ros.analysis_parameters import (WHIRL_SPECS, analysis_specs, measured_fields, settings_from,
                                                           whirl_settings)

from .measured import MeasuredInput

#: The analysis node's measured-path parameters that ``--settings`` takes as well.
MEASURED_SETTINGS = ('window_s', 'min_window_s', 'update_period_s', 'stick_slip_agreement_tol')
#: ... and its whirl monitor's (the lateral path of source model or both).
WHIRL_SETTINGS = tuple(spec.name for spec in WHIRL_SPECS)


def parse_settings(items: list[str], base: live.LiveSettings = live.LiveSettings()) -> live.LiveSettings:
    """``--settings``: a JSON object (text or file) and/or ``name=value`` items (YAML values, as
    ``ros2 param set`` parses them). Raises ValueError naming the field. The measured path's
    names (:data:`MEASURED_SETTINGS`) and the whirl monitor's (:data:`WHIRL_SETTINGS`) are
    accepted and left to :func:`parse_measured` and :func:`parse_whirl`."""
    return settings_from(_checked(_setting_values(items), asdict(base)))


def parse_measured(items: list[str], topic: str | None = None, field_paths: str | None = None,
                   kind: str | None = None) -> MeasuredInput:
    """The measured path's input: ``--topic``, ``--field`` (comma list: one channel each), ``--kind``
    and the ``window_s``/``min_window_s``/``update_period_s`` of ``--settings``, else the node's defaults."""
    base = asdict(MeasuredInput())
    values = _checked(_setting_values(items), {k: base[k] for k in MEASURED_SETTINGS})
    spec = MeasuredInput(topic or base['topic'],
                         measured_fields(field_paths) if field_paths is not None else base['fields'],
                         kind=kind or base['kind'], **values)
    if not spec.fields:
        raise ValueError('--field: give at least one field path (e.g. data, position[0], midspan_x)')
    spec.core()   # the node's own checks, e.g. min_window_s <= window_s
    return spec


def parse_whirl(items: list[str]) -> WhirlMonitorSettings:
    """The whirl monitor's settings: the ``whirl_*`` items of ``--settings``, else the node's defaults."""
    specs = analysis_specs()
    return whirl_settings(_checked(_setting_values(items), {k: specs[k].default for k in WHIRL_SETTINGS}))


def _setting_values(items: list[str]) -> dict:
    values: dict = {}
    for item in items:
        text = Path(item).read_text() if item.endswith('.json') and Path(item).is_file() else item
        if text.lstrip().startswith('{'):
            try:
                values.update(json.loads(text))
            except json.JSONDecodeError as err:
                raise ValueError(f'--settings: not a JSON object ({err})') from None
        elif '=' in text:
            name, _, value = text.partition('=')
            values[name.strip()] = yaml.safe_load(value)
        else:
            raise ValueError(f'--settings: expected name=value or a JSON object, got {item!r}')
    return values


def _checked(values: dict, base: dict) -> dict:
    """``base`` updated with the ``values`` of its names, each checked against the node's
    parameter spec (the other path's names are skipped; unknown names are refused)."""
    specs = analysis_specs()
    names = {f.name for f in fields(live.LiveSettings)} | set(MEASURED_SETTINGS) | set(WHIRL_SETTINGS)
    merged = dict(base)
    for name, value in values.items():
        if name not in names:
            raise ValueError(f'--settings: unknown setting {name!r} (known: {", ".join(sorted(names))})')
        if name not in merged:
            continue
        if isinstance(merged[name], float) and isinstance(value, int) and not isinstance(value, bool):
            value = float(value)
        reason = specs[name].check(value)
        if reason:
            raise ValueError(f'--settings: {reason}')
        merged[name] = value
    return merged
