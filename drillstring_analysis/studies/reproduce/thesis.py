"""The thesis's published values of chapter IV (Mongkolcheep 2009,
``shared/reference/thesis_excerpt.md``) and the settings its studies use."""
from __future__ import annotations

import numpy as np

ELEMENT_COUNTS = (4, 6, 8, 10, 12, 14)
#: Table 4.1 [Hz]: rows = mode 1..10, columns = ELEMENT_COUNTS.
TABLE_4_1 = np.array([
    [0, 0, 0, 0, 0, 0],
    [0.2822, 0.2723, 0.2674, 0.2643, 0.2622, 0.2608],
    [2.1770, 2.1700, 2.1670, 2.1654, 2.1643, 2.1635],
    [5.8763, 5.8453, 5.8365, 5.8332, 5.8315, 5.8306],
    [11.4601, 11.4328, 11.3887, 11.3734, 11.367, 11.3638],
    [20.9578, 18.9733, 18.8323, 18.7737, 18.749, 18.7373],
    [32.7622, 28.2461, 28.2262, 28.0619, 27.9876, 27.9515],
    [35.0903, 34.9655, 34.9219, 34.9017, 34.8908, 34.8841],
    [50.7697, 43.3185, 39.6099, 39.2875, 39.1063, 39.0149],
    [56.5814, 56.3502, 52.4243, 52.5086, 52.1465, 51.9479],
])
#: Table 4.6: free-free frequencies [Hz] and damping ratios of modes 1..5 (10 elements).
TABLE_4_6 = ((0.0, None), (0.2643, 0.0166), (2.1654, 0.1361), (5.8332, 0.3665), (11.3734, 0.7146))
#: Table 4.7 [Hz]: (analytical, thesis software) for axial, torsional, lateral.
TABLE_4_7 = {"axial": (56.219, 56.568), "torsional": (34.869, 34.902), "lateral": (2.097, 2.097)}
#: Table 4.2: retained modes -> chaos onset [rpm] at mu_b = 0.1.
TABLE_4_2 = {8: 52.8, 9: 52.0, 10: 51.6, 11: 51.6, 12: 51.6}
#: Fig. 4.9: (panel, description, configuration changes, thesis onset [rpm]).
FIG_4_9 = (("a", "no drag, no friction", {"drag": False, "friction": False}, 55.2),
           ("b", "drag only", {"drag": True, "friction": False}, 52.8),
           ("c", "friction only", {"drag": False, "friction": True}, 52.4),
           ("d", "drag and friction", {"drag": True, "friction": True}, 49.6))
#: Section 3.4 parameter studies: field -> values (collar lengths depend on the level).
FRICTIONS = (0.1, 0.2, 0.3)
CLEARANCES = (0.0127, 0.0254, 0.0508)
TABLE_MU, TABLE_RPM = 0.1, 55.0          # Tables 4.2-4.5 and Fig. 4.4: mu_b = 0.1, 55 rpm
CASE_RPMS = (45.0, 55.0)                  # Figs. 4.15 / 4.16 (mu_b = 0.2, the default)
