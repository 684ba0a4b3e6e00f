"""Studies over many operating points (no ROS import).

``engine`` (the Dask engine that runs operating points), ``bifurcation`` (sweeps and onsets),
``sweep`` (grids over rpm and configuration fields, the point cache; executable ``sweep``),
``advisor`` (the rpm advice), ``reproduce`` (the thesis's chapter IV; executable
``reproduce``).  A new study goes here, built on ``engine`` and ``sweep.Grid``.

May import: ``drillstring_sim`` (not its ``ros/``), ``drillstring_analysis.chaos``,
``.drillstring``, ``.live`` (process helpers), ``.plots`` (inside the functions that draw) and
this folder.
"""
