"""The thesis's chapter IV regenerated side by side (executable ``reproduce``, also
``python -m drillstring_analysis.studies.reproduce``).

``thesis`` (the published values), ``runner`` (:class:`Level` -- the thesis's settings or
``--quick`` -- every study as sweep grids, and their run on the engine), ``markdown`` (numbers,
tables, the :class:`Report`), one module per report section (``modal``: Tables 4.1, 4.6, 4.7;
``onsets``: Table 4.2, Fig. 4.9; ``convergence``: Tables 4.3-4.5; ``parameters``: section 3.4;
``case_study``: Figs. 4.15-4.16), ``report`` (the writer), ``command`` (the command line).

May import: ``drillstring_sim`` (not its ``ros/``), ``drillstring_analysis.chaos``,
``.drillstring``, the rest of ``studies`` and, inside the functions that draw, ``.plots``.

Public names: ``main``, ``build_parser``, ``run_studies``, ``study_grids``, ``write_report``,
``Level``, ``FULL``, ``QUICK``, ``table_4_1``, ``table_4_6``, ``table_4_7``, ``TABLE_4_1``.
"""
from .command import build_parser, main
from .modal import table_4_1, table_4_6, table_4_7
from .report import write_report
from .runner import FULL, QUICK, Level, run_studies, study_grids
from .thesis import TABLE_4_1

__all__ = ["main", "build_parser", "run_studies", "study_grids", "write_report", "Level", "FULL", "QUICK",
           "table_4_1", "table_4_6", "table_4_7", "TABLE_4_1"]
