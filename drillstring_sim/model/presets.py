"""Named configurations beyond the thesis's defaults.

:func:`field_string` -- a field-like vertical string for torsional stick-slip (issue 20): a
12 1/4 in hole drilled with 5 in drill pipe over a collar BHA.  The numbers and their sources:

* drill pipe: 5 in 19.50 lb/ft (grade E/S, the most common size): OD 127.0 mm, ID 108.6 mm
  (4.276 in) -- API RP 7G, Table 1 (drill pipe dimensional data);
* collars: the thesis's 9 in x 3 in collar (OD 228.6 mm, ID 76.2 mm; Mongkolcheep 2009,
  Table 3.1), which is also API RP 7G's 9 in drill collar with a 3 in bore;
* lengths: 2000 m of pipe over 150 m of collars -- a design value in the 1000-3000 m /
  100-200 m span of issue 20, giving a first torsional mode of 1.129 rad/s (period 5.6 s; a
  stick-slip period of several seconds, the order field strings of this length show);
* bit: 12 1/4 in (R_b = 0.155575 m), W_ob = 150 kN (15 t, a usual 12 1/4 in weight; above the
  Hopf onset 116 kN at 60 rpm, so the preset sticks and slips) and the friction law of
  Navarro-Lopez & Cortes (2007)
  (mu_cb 0.5, mu_sb 0.8, gamma_b 0.9, v_f 1 rad/s), the ModelConfig defaults;
* steel: E = 210 GPa, rho = 7850 kg/m^3, nu = 0.3 (G = 80.8 GPa), the ModelConfig defaults;
* mesh: 60 pipe elements (33 m) and 10 collar elements, so the first three torsional modes are
  within 0.1 % of the two-section closed form (test_torsion_preset);
* 3 torsional modes, damping ratio 0.02 in the first (C = beta K; a design value).
"""
from __future__ import annotations

from .config import ModelConfig

__all__ = ["field_string"]

#: 5 in 19.50 lb/ft drill pipe (API RP 7G): outer and inner diameter [m].
DRILL_PIPE_5IN_OD_M = 0.127
DRILL_PIPE_5IN_ID_M = 0.1086


def field_string(**changes) -> ModelConfig:
    """The field preset (module docstring) with optional field ``changes``."""
    preset = dict(drillpipe_length=2000.0, drillpipe_outer_diameter=DRILL_PIPE_5IN_OD_M,
                  drillpipe_inner_diameter=DRILL_PIPE_5IN_ID_M, drillpipe_elements=60,
                  collar_length=150.0, elements=10, torsional_modes=3, wob_n=150_000.0)
    return ModelConfig().replace(**{**preset, **changes})
