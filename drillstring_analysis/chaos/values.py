"""Numbers made safe for JSON and reports: NaN and infinity become None (no NaN is ever
published or written), numpy scalars become Python ones."""
from __future__ import annotations

import math

import numpy as np


def finite_or_none(x) -> float | None:
    """``float(x)``, or None when ``x`` is None, NaN or infinite."""
    if x is None:
        return None
    x = float(x)
    return x if math.isfinite(x) else None


def json_safe(value):
    """``value`` with every non-finite float replaced by None and numpy scalars by Python ones,
    recursively through dicts, lists and tuples (tuples become lists)."""
    if isinstance(value, dict):
        return {k: json_safe(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [json_safe(v) for v in value]
    if isinstance(value, (float, np.floating)):
        return finite_or_none(value)
    if isinstance(value, (np.integer, np.bool_)):
        return value.item()
    return value
