"""A node parameter as plain data: :class:`ParameterSpec` (no rclpy).

The parameter tables of the nodes (``drillstring_sim.ros.sim_parameters``,
``drillstring_analysis.ros.analysis_parameters``) are lists of these, so the offline replay and
the tests read them without ROS; :func:`drillstring_sim.ros.support.declare_parameters` turns
each into a declared parameter with its descriptor.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any


@dataclass(frozen=True)
class ParameterSpec:
    """One node parameter: its default (whose Python type is the parameter's type), the unit,
    the closed range ``[low, high]`` (numbers), the allowed strings, and whether it can change
    while the node runs."""

    name: str
    default: bool | int | float | str
    description: str
    unit: str = ""
    low: float | int | None = None
    high: float | int | None = None
    choices: tuple[str, ...] = ()
    read_only: bool = False
    read_only_reason: str = ""

    @property
    def kind(self) -> type:
        return type(self.default)

    def check(self, value: Any) -> str | None:
        """None when ``value`` is acceptable, else a reason naming the field and the limit."""
        if self.kind is float and isinstance(value, (int, float)) and not isinstance(value, bool):
            if not math.isfinite(value):
                return f"{self.name}: must be finite, got {value!r}"
        if self.low is not None and isinstance(value, (int, float)) and not self.low <= value <= self.high:
            return (f"{self.name}: {value!r} is out of range [{self.low}, {self.high}]"
                    + (f" {self.unit}" if self.unit else ""))
        if self.choices and value not in self.choices:
            return f"{self.name}: must be one of {', '.join(self.choices)}, got {value!r}"
        return None
