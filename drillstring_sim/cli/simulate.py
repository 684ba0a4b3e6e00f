"""``simulate``: time response of the drill-collar model at a constant spindle speed.

    python -m drillstring_sim.cli.simulate                          # 40 rpm, 100 revolutions
    python -m drillstring_sim.cli.simulate --rpm 55 --duration 60 --output run.npz --plot run.png
    python -m drillstring_sim.cli.simulate --sampling revolution --phase 0 --output poincare.csv
    python -m drillstring_sim.cli.simulate --json                   # summary for scripts
    python -m drillstring_sim.cli.simulate --full --revolutions 10  # full physical model (slow)

The reduced modal model is integrated by the compiled Dormand-Prince kernel with contact
event location (:func:`drillstring_sim.integration.stepper.simulate`); ``--full`` integrates every free
DOF of the finite-element model with scipy's implicit solver instead
(:func:`drillstring_sim.integration.stepper.simulate_physical`), for validating the reduction.

Output columns (``--output``, CSV or NPZ by extension), SI units: ``t_s``, then for the
midspan, the upper and the lower stabilizer the x2/x3 displacement [m] and velocity [m/s]
(``midspan_x_m, midspan_y_m, midspan_vx_m_s, midspan_vy_m_s, upper_stabilizer_x_m, ...``).
An NPZ file also holds ``table`` (all columns), ``columns``, ``states`` (modal states
[y, y', theta], or physical [q, q', theta] with ``--full``), ``coordinates`` and
``config_json``.

``--json`` prints ``midspan_amplitude_m`` and ``stabilizer_amplitude_m`` (the largest radial
displacement over the last 20 % of the samples; the stabilizer figure is the larger of the
two), ``contact_fraction`` (the larger of ``contact_fraction_upper`` and
``contact_fraction_lower``: the fraction of simulated time each stabilizer was in contact),
``sim_time_s``, ``wall_time_s``, ``steps``, ``rpm`` and the configuration.
"""
from __future__ import annotations

import argparse
import math
import sys
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Sequence

import numpy as np

from drillstring_sim.dynamics import forces
from drillstring_sim.dynamics.modal_system import ModalSystem
from drillstring_sim.integration import stepper as integrator
from drillstring_sim.model.config import ModelConfig

from . import common, plotting

DEFAULT_RPM = 40.0
DEFAULT_REVOLUTIONS = 100.0
DEFAULT_SAMPLE_RATE_HZ = 100.0
#: Amplitudes are taken over this trailing fraction of the samples (the steady state).
STEADY_FRACTION = 0.2
SAMPLING_CHOICES = ("steps", "rate", "revolution")
OUTPUT_EXTENSIONS = (".csv", ".npz")
PLOT_EXTENSIONS = (".png",)
#: The force points, as named in the integrator's point dictionaries and in the columns.
POINTS = ("midspan", "upper_stabilizer", "lower_stabilizer")
METRES_PER_MILLIMETRE = 1e-3
#: Tick count on the orbit axes (keeps the labels apart).
ORBIT_TICKS = 4


@dataclass
class Run:
    """Samples and statistics of one simulation, modal or full."""

    t: np.ndarray                    # s
    states: np.ndarray               # (samples, state size)
    points: dict[str, np.ndarray]    # "<point>_displacement" [m], "<point>_velocity" [m/s]
    coordinates: str                 # "modal" or "physical"
    sim_time_s: float
    wall_time_s: float
    stats: dict[str, float | None]


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="simulate", description=__doc__.split("\n\n")[0],
                                     formatter_class=argparse.RawDescriptionHelpFormatter,
                                     epilog=__doc__.split("\n\n", 1)[1])
    parser.add_argument("--rpm", type=float, default=DEFAULT_RPM,
                        help=f"spindle speed [rev/min] (default {DEFAULT_RPM:g})")
    span = parser.add_mutually_exclusive_group()
    span.add_argument("--revolutions", type=float, default=None,
                      help=f"simulated span in spindle revolutions (default {DEFAULT_REVOLUTIONS:g})")
    span.add_argument("--duration", type=float, default=None, help="simulated span [s]")
    parser.add_argument("--sampling", choices=SAMPLING_CHOICES, default="rate",
                        help="store every accepted step, samples at --sample-rate (dense output), or "
                             "once per revolution at spindle angle --phase (default rate)")
    parser.add_argument("--sample-rate", type=float, default=DEFAULT_SAMPLE_RATE_HZ,
                        help=f"samples per second for --sampling rate [Hz] (default {DEFAULT_SAMPLE_RATE_HZ:g})")
    parser.add_argument("--phase", type=float, default=0.0,
                        help="spindle angle of the once-per-revolution samples [rad] (default 0)")
    parser.add_argument("--full", action="store_true",
                        help="integrate the full physical-coordinate FE model (implicit solver; slow, "
                             "for validating the modal reduction; --sampling rate only)")
    parser.add_argument("--output", metavar="PATH", help="write the samples to PATH (.csv or .npz)")
    parser.add_argument("--plot", metavar="PATH", help="plot x2(t) at midspan and stabilizers and the "
                                                       "midspan orbit to PATH (.png)")
    parser.add_argument("--json", action="store_true",
                        help="print a JSON summary; amplitudes are the largest radial displacement "
                             f"over the last {STEADY_FRACTION:.0%} of the samples")
    common.add_config_arguments(parser)
    return parser


# --- option checks (before any integration) ---------------------------------------------------
def span_seconds(args: argparse.Namespace, rpm: float) -> float:
    """The simulated span [s] from --duration or --revolutions."""
    if args.duration is not None:
        name, value, seconds = "duration", args.duration, args.duration
    else:
        revolutions = DEFAULT_REVOLUTIONS if args.revolutions is None else args.revolutions
        name, value = "revolutions", revolutions
        seconds = revolutions * 2.0 * math.pi / integrator.rpm_to_rad_s(rpm)
    if not (math.isfinite(value) and value > 0.0):
        raise ValueError(f"{name}: must be a finite positive number, got {value!r}")
    return float(seconds)


def check_path(name: str, path: str | None, extensions: tuple[str, ...]) -> None:
    """Raise ValueError naming ``name`` unless ``path`` has an allowed extension and an existing folder."""
    if path is None:
        return
    if Path(path).suffix.lower() not in extensions:
        raise ValueError(f"{name}: {path!r} must end in {' or '.join(extensions)}")
    folder = Path(path).parent
    if not folder.is_dir():
        raise ValueError(f"{name}: folder {str(folder)!r} does not exist")


def check_options(args: argparse.Namespace) -> None:
    if not (math.isfinite(args.sample_rate) and args.sample_rate > 0.0):
        raise ValueError(f"sample_rate: must be a finite positive number [Hz], got {args.sample_rate!r}")
    if not math.isfinite(args.phase):
        raise ValueError(f"phase: must be finite [rad], got {args.phase!r}")
    if args.full and args.sampling != "rate":
        raise ValueError(f"sampling: --full supports only 'rate', got {args.sampling!r}")
    check_path("output", args.output, OUTPUT_EXTENSIONS)
    check_path("plot", args.plot, PLOT_EXTENSIONS)


# --- the two models ---------------------------------------------------------------------------
def run_modal(cfg: ModelConfig, rpm: float, seconds: float, args: argparse.Namespace) -> Run:
    """The reduced modal model with the compiled adaptive kernel."""
    system = ModalSystem.from_config(cfg)
    result = integrator.simulate(system, rpm, duration_s=seconds, sampling=args.sampling,
                                 sample_rate_hz=args.sample_rate, phase_rad=args.phase)
    return Run(result.t, result.states, result.points, "modal", result.sim_time_s, result.wall_time_s,
               dict(result.stats))


def run_full(cfg: ModelConfig, rpm: float, seconds: float, args: argparse.Namespace) -> Run:
    """The full physical-coordinate model; contact fractions come from the samples."""
    print("warning: --full integrates every free DOF with an implicit solver; this is slow "
          "(tens of seconds per simulated minute or more)", file=sys.stderr)
    wall0 = time.perf_counter()
    t, states, points = integrator.simulate_physical(cfg, rpm, seconds, sample_rate_hz=args.sample_rate)
    wall = time.perf_counter() - wall0
    stats: dict[str, float | None] = {"steps": None, "rejected_steps": None, "contact_events": None,
                                      "rhs_evaluations": None}
    params = forces.force_parameters(cfg)
    for name in ("upper", "lower"):
        ux, uy = points[f"{name}_stabilizer_displacement"].T
        in_contact = forces.contact_gap(ux, uy, params) > 0.0
        stats[f"contact_fraction_{name}"] = float(np.mean(in_contact)) if len(in_contact) else 0.0
    return Run(t, states, points, "physical", seconds, wall, stats)


# --- summary ----------------------------------------------------------------------------------
def steady_amplitude(displacement: np.ndarray) -> float | None:
    """Largest radial displacement [m] over the last STEADY_FRACTION of the samples."""
    return integrator.radial_amplitude(displacement, STEADY_FRACTION)


def summarize(run: Run, rpm: float, cfg: ModelConfig) -> dict:
    amplitudes = {name: steady_amplitude(run.points[f"{name}_displacement"]) for name in POINTS}
    stabilizers = [a for a in (amplitudes["upper_stabilizer"], amplitudes["lower_stabilizer"]) if a is not None]
    upper, lower = run.stats["contact_fraction_upper"], run.stats["contact_fraction_lower"]
    summary = {
        "rpm": rpm,
        "model": run.coordinates,
        "modes": cfg.modes if run.coordinates == "modal" else None,
        "sim_time_s": run.sim_time_s,
        "wall_time_s": run.wall_time_s,
        "real_time_factor": run.sim_time_s / run.wall_time_s if run.wall_time_s > 0 else None,
        "samples": int(len(run.t)),
        "midspan_amplitude_m": amplitudes["midspan"],
        "stabilizer_amplitude_m": max(stabilizers) if stabilizers else None,
        "upper_stabilizer_amplitude_m": amplitudes["upper_stabilizer"],
        "lower_stabilizer_amplitude_m": amplitudes["lower_stabilizer"],
        "amplitude_window": f"last {STEADY_FRACTION:.0%} of the samples",
        "contact_fraction": max(upper, lower),
        "contact_fraction_upper": upper,
        "contact_fraction_lower": lower,
        "contact_fraction_source": "integrator" if run.coordinates == "modal" else "samples",
    }
    for key in ("steps", "rejected_steps", "contact_events", "rhs_evaluations"):
        value = run.stats[key]
        summary[key] = None if value is None else int(value)
    summary["config"] = cfg.to_dict()
    return summary


def format_summary(summary: dict, cfg: ModelConfig) -> str:
    def mm(value):
        return "-" if value is None else f"{value / METRES_PER_MILLIMETRE:.3f} mm"

    factor = summary["real_time_factor"]
    lines = [f"simulate: {summary['model']} model at {summary['rpm']:g} rpm, {summary['sim_time_s']:.6g} s "
             f"simulated in {summary['wall_time_s']:.3g} s wall"
             + (f" ({factor:.0f}x real time)" if factor else ""),
             f"  samples {summary['samples']}"
             + (f", steps {summary['steps']} ({summary['rejected_steps']} rejected), "
                f"contact events {summary['contact_events']}" if summary["steps"] is not None else ""),
             f"  amplitude over the {summary['amplitude_window']}: midspan {mm(summary['midspan_amplitude_m'])}, "
             f"stabilizers {mm(summary['upper_stabilizer_amplitude_m'])} (upper) / "
             f"{mm(summary['lower_stabilizer_amplitude_m'])} (lower), clearance {mm(cfg.clearance)}",
             f"  contact fraction: upper {summary['contact_fraction_upper']:.4f}, "
             f"lower {summary['contact_fraction_lower']:.4f} (from the {summary['contact_fraction_source']})"]
    return "\n".join(lines)


# --- output files -----------------------------------------------------------------------------
def column_names() -> list[str]:
    names = ["t_s"]
    for point in POINTS:
        names += [f"{point}_x_m", f"{point}_y_m", f"{point}_vx_m_s", f"{point}_vy_m_s"]
    return names


def sample_table(run: Run) -> np.ndarray:
    """(samples, 13): t and, per point, x, y displacement and x, y velocity."""
    blocks = [run.t[:, None]]
    for point in POINTS:
        blocks += [run.points[f"{point}_displacement"], run.points[f"{point}_velocity"]]
    return np.hstack(blocks)


def write_output(path: str, run: Run, cfg: ModelConfig) -> None:
    table = sample_table(run)
    columns = column_names()
    if Path(path).suffix.lower() == ".csv":
        np.savetxt(path, table, delimiter=",", header=",".join(columns), comments="", fmt="%.17g")
        return
    np.savez_compressed(path, table=table, columns=np.array(columns), states=run.states,
                        coordinates=np.array(run.coordinates), config_json=np.array(cfg.to_json()),
                        **{name: table[:, i] for i, name in enumerate(columns)})


def write_plot(path: str, run: Run, rpm: float, cfg: ModelConfig) -> None:
    """Thesis Fig. 4.2 style: x2(t) at midspan and at the stabilizers, and the midspan orbit."""
    fig = plotting.pyplot().figure(figsize=(11, 6), constrained_layout=True)
    grid = fig.add_gridspec(2, 2, width_ratios=(2, 1))
    mid = run.points["midspan_displacement"]
    ax = fig.add_subplot(grid[0, 0])
    ax.plot(run.t, mid[:, 0], lw=0.8)
    ax.set(ylabel="midspan x2 [m]", title=f"{run.coordinates} model, {rpm:g} rpm")
    ax = fig.add_subplot(grid[1, 0], sharex=ax)
    for name in ("upper", "lower"):
        ax.plot(run.t, run.points[f"{name}_stabilizer_displacement"][:, 0], lw=0.8, label=f"{name} stabilizer")
    for sign in (1.0, -1.0):
        ax.axhline(sign * cfg.clearance, color="grey", ls=":", lw=0.8)
    ax.set(xlabel="t [s]", ylabel="stabilizer x2 [m]")
    ax.legend(loc="lower right", fontsize="small", ncol=2)
    ax = fig.add_subplot(grid[:, 1])
    ax.plot(mid[:, 0], mid[:, 1], lw=0.6)
    ax.set(xlabel="midspan x2 [m]", ylabel="midspan x3 [m]", title="midspan orbit", aspect="equal")
    ax.locator_params(nbins=ORBIT_TICKS)
    plotting.save_figure(fig, path, dpi=120)


# --- entry point ------------------------------------------------------------------------------
def run_command(args: argparse.Namespace, cfg) -> int:
    rpm = integrator.check_rpm(args.rpm)
    seconds = span_seconds(args, rpm)
    check_options(args)
    run = (run_full if args.full else run_modal)(cfg, rpm, seconds, args)
    if not np.all(np.isfinite(run.states)):
        raise integrator.IntegrationError("the simulated states are not finite")
    summary = summarize(run, rpm, cfg)
    if args.output:
        write_output(args.output, run, cfg)
    if args.plot:
        write_plot(args.plot, run, rpm, cfg)
    if args.json:
        common.print_json(summary)
    else:
        print(format_summary(summary, cfg))
        for label, path in (("samples", args.output), ("plot", args.plot)):
            if path:
                print(f"  wrote {label} to {path}")
    return 0


def main(argv: Sequence[str] | None = None) -> int:
    return common.run_executable(build_parser, run_command, argv)


if __name__ == "__main__":
    raise SystemExit(main())
