"""``python -m drillstring_analysis.studies.reproduce``: the ``reproduce`` executable."""
from .command import main

raise SystemExit(main())
