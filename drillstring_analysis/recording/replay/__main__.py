"""``python -m drillstring_analysis.recording.replay``: the ``replay`` executable."""
import sys

from .cli import main

sys.exit(main())
