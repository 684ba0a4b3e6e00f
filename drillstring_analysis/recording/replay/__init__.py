"""``replay``: a recorded run through the analysis node's own :class:`~drillstring_analysis.live.AnalysisCore`.

    replay runs/20261214T101500Z.mcap                      # flag / lambda / regime history
    replay FILE.mcap --json result.json --plot report.png --csv tables/
    replay FILE.mcap --from 120 --to 400 --settings settling_revolutions=100 lyapunov_threshold=0.02
    replay FILE.mcap --publish --rate 2                    # onto DDS, like ros2 bag play
    replay rig.mcap --source measured --topic /rig/accel --field linear_acceleration.x
    replay FILE.mcap --source both --settings window_s=60 update_period_s=10
    replay rig.mcap --source measured --kind speed --topic /rig/joints --field bit_speed

The recorded ``/drillstring/model``, ``/drillstring/modal_state`` and
``/drillstring/lateral_state`` messages are fed, in file order and as fast as the CPU allows,
to the same class the analysis node runs (no DDS, no copy of its logic), with the forecast run
synchronously ("sync"), so the same samples give the live node's lambda and flag transitions.
Times are simulated seconds (header stamps).

``--source measured`` (the analysis node's ``source`` parameter) runs the measured-signal path
instead: the ``--field`` path(s) of every ``--topic`` message go to the node's own
:class:`~drillstring_analysis.live.measured.MeasuredChaosCore`, which gives a verdict every
``update_period_s`` of sample time over the last ``window_s`` (the node's defaults, or
``--settings``). No model or modal state is needed: a rig recording will do. ``--source both``
runs both paths and reports their agreement per segment.  The stick-slip severity and flag the
node published are replayed from the speed it followed (:mod:`.stick_slip`): with source model or
both, the ``bit`` velocity of ``/drillstring/torsional_state`` (when the file has one: a
lateral-only model has none); with ``--source measured --kind speed`` (the node's
``measured_kind``), the first field -- severity, flag and torsional regime per update, and their
agreement with the recorded ``/drillstring/stick_slip_severity`` and ``/drillstring/stick_slip``.
With the model (source model or both) the node's whirl monitor runs over the recorded lateral
states as well (:mod:`.whirl`, the ``whirl_*`` parameters in ``--settings``): the lateral word
(stable, forward or backward whirl, chaotic lateral) at each estimate, and whether the words the
node put on ``/diagnostics`` are the same, in the same order.
Files of a rosbag2 recorder are read as well as our own; a truncated or damaged file is
analysed as far as it can be read (see :func:`drillstring_analysis.recording.mcap.read_messages`).

Exit status: 0 when messages were read (problems are reported), 1 when nothing could be read,
2 for bad arguments.

Modules: ``run`` (:func:`replay`: the file through AnalysisCore), ``measured`` (the measured
path over recorded time), ``stick_slip`` (the speed path and its agreement with the file),
``whirl`` (the lateral path and its agreement with the recorded /diagnostics),
``result`` (:class:`ReplayResult` and its ``--json`` summary),
``settings`` (``--settings``), ``report`` (the printed history), ``tables`` (``--csv``),
``cli`` (the executable); the figure is :mod:`drillstring_analysis.plots.replay`.

May import: ``drillstring_sim.interface``, ``drillstring_analysis.live``, ``.chaos.values``, the
ROS-free ``drillstring_analysis.ros.analysis_parameters``, ``..mcap`` and this folder; ``plots``
and the DDS player :mod:`drillstring_analysis.ros.player` only inside ``main``, when asked to.

Public names: replay, ReplayResult, MeasuredInput, parse_settings, parse_measured, parse_whirl,
print_report, write_csv, header_seconds, main, MODEL, MODAL, LATERAL, ANALYSED.
"""
from .measured import MeasuredInput
from .report import print_report
from .result import ReplayResult
from .run import ANALYSED, LATERAL, MODAL, MODEL, header_seconds, replay
from .settings import parse_measured, parse_settings, parse_whirl
from .tables import write_csv
from .cli import main  # noqa: E402 - after the names it uses

__all__ = ['replay', 'ReplayResult', 'MeasuredInput', 'parse_settings', 'parse_measured', 'parse_whirl', 'print_report',
           'write_csv', 'header_seconds', 'main', 'MODEL', 'MODAL', 'LATERAL', 'ANALYSED']
