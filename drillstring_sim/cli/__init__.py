"""The command-line executables of the model (no ROS import).

``common`` (configuration options ``--set``/``--config`` and clean errors, shared by every
executable of the project), ``plotting`` (the one matplotlib set-up of every figure of the
project: Agg backend, how a figure is written), ``modes`` (executable ``modes``), ``simulate`` (executable
``simulate``).

May import: the rest of ``drillstring_sim`` (never ``drillstring_analysis``).
"""
