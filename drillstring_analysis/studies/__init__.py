"""Studies over many operating points (no ROS import).

``engine`` (the Dask engine that runs operating points), ``cache`` (the per-point result
cache and the code version in its keys), ``continuation`` (the one continuation: chains of
points, each from the previous one's final state, through the cache), ``grid`` (a grid over
rpm and configuration fields on those chains), ``bifurcation`` (sweeps of one parameter and
their onsets), ``sweep`` (the grid's executable ``sweep``), ``advisor`` (the rpm advice),
``reproduce/`` (the thesis's chapter IV; executable ``reproduce``).  A new study goes here,
built on ``engine`` and ``grid.Grid``.

May import: ``drillstring_sim`` (not its ``ros/``), ``drillstring_analysis.chaos``,
``.drillstring``, ``.live`` (process helpers), ``.plots`` (inside the functions that draw) and
this folder.

Public names are those of the modules; the package re-exports none (``drillstring_analysis``
re-exports the bifurcation sweep's).
"""
