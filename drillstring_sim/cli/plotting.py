"""The one matplotlib set-up of every figure of the project: the non-interactive Agg backend
(the executables draw to files, also where there is no display), and how a figure is written.

matplotlib is imported inside the functions, so importing this module costs nothing and the
libraries do not need matplotlib.  Here, in ``drillstring_sim``, so that the model's
executables and ``drillstring_analysis.plots`` share it (``drillstring_sim`` never imports the
analysis).
"""
from __future__ import annotations

import os


def pyplot():
    """``matplotlib.pyplot`` on the Agg backend."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    return plt


def save_figure(fig, path: str | os.PathLike, dpi: int) -> None:
    """Lay ``fig`` out tightly (unless it was made with a layout engine of its own), write it
    to ``path`` at ``dpi`` dots per inch and close it."""
    if fig.get_layout_engine() is None:
        fig.tight_layout()
    fig.savefig(path, dpi=dpi)
    pyplot().close(fig)
