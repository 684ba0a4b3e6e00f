"""The ``replay --plot`` figure: lambda vs simulated time with the flag and rpm, Poincaré map,
spectrum and midspan orbit of a :class:`~drillstring_analysis.recording.replay.ReplayResult`;
with ``--kind speed`` a third row: the bit speed and the stick-slip severity with the flag."""
from __future__ import annotations

import math

import numpy as np

from drillstring_sim.cli.plotting import pyplot, save_figure

from drillstring_analysis.chaos import spectrum


def replay_figure(result, path) -> None:
    """λ vs simulated time with the flag and rpm, Poincaré map, spectrum, midspan orbit (and
    the bit speed, the severity and the flag of the stick-slip path)."""
    if result.stick_slip and result.source == 'measured':
        _measured_speed_figure(result, path)
        return
    rows = 3 if result.stick_slip else 2
    fig, axes = pyplot().subplots(rows, 2, figsize=(13, 4.5 * rows))
    _lambda_panel(axes[0, 0], result)
    _measured_lambda(axes[0, 0], result)
    last_start = result.restarts[-1].settle_until if result.restarts else -math.inf
    _poincare_panel(axes[0, 1], [p for p in result.poincare if p.t >= last_start] or result.poincare)
    lateral = [s for s in result.lateral if s[0] >= last_start] or result.lateral
    _spectrum_panel(axes[1, 0], lateral)
    _orbit_panel(axes[1, 1], lateral)
    if result.stick_slip:
        _speed_panel(axes[2, 0], result.stick_slip)
        _severity_panel(axes[2, 1], result.stick_slip)
    save_figure(fig, path, dpi=110)


def _lambda_panel(ax, result) -> None:
    """The running estimate per estimator run, the flag, its transitions and the rpm steps."""
    if result.history:
        t = np.array([h.t for h in result.history])
        for i, seg in enumerate(result.segments()):   # one line per estimator run
            h = [x for x in result.history if seg['t_start'] <= x.t <= seg['t_end']]
            ax.plot([x.t for x in h], [x.max_lyapunov for x in h], lw=1, color='C0',
                    label='λ_max (running estimate)' if i == 0 else None)
        chaotic = np.array([bool(h.chaotic) for h in result.history])
        ax.fill_between(t, 0, 1, where=chaotic, transform=ax.get_xaxis_transform(), color='C3', alpha=0.15,
                        label='chaotic flag set')
        for e in result.transitions:
            ax.axvline(e.t, color='C3' if e.chaotic else 'C2', ls='--', lw=0.8)
        ax.axhline(0, color='k', lw=0.5)
        lo, hi = np.percentile([h.max_lyapunov for h in result.history], [0.5, 97])  # clip the start transients
        ax.set_ylim(min(lo, 0) - 0.1 * (hi - lo + 0.1), max(hi, 0) + 0.3 * (hi - lo + 0.1))
        twin = ax.twinx()
        twin.set_ylim(0, 1.3 * max(r.rpm for r in result.restarts))
        steps = [(r.t, r.rpm) for r in result.restarts] + [(t[-1], result.history[-1].rpm)]
        twin.step([x for x, _ in steps], [y for _, y in steps], where='post', color='C1', lw=1)
        twin.set_ylabel('rotary speed [rpm]', color='C1')
        ax.legend(loc='lower left', fontsize=8)
    ax.set_xlabel('simulated time [s]')
    ax.set_ylabel('max. Lyapunov exponent [1/s]')
    ax.set_title('live estimate, flag and rpm' + (' (measured signal)' if result.source == 'measured' else ''))


def _measured_lambda(ax, result) -> None:
    """The data path's lambda with its range, one point per verdict."""
    measured = [e for e in result.measured_history() if e['max_lyapunov'] is not None]
    if not measured:
        return
    lam = np.array([e['max_lyapunov'] for e in measured])
    bounds = np.array([[lam[i] if b is None else b for b in e['max_lyapunov_range']]
                       for i, e in enumerate(measured)])
    spread = np.array([lam - bounds[:, 0], bounds[:, 1] - lam])
    ax.errorbar([e['t'] for e in measured], lam, yerr=np.maximum(spread, 0), fmt='s', ms=4, color='C4',
                lw=0.8, label='λ_max from the measured signal')
    ax.legend(loc='lower left', fontsize=8)


def _poincare_panel(ax, points) -> None:
    if points:
        ax.plot([p.x * 1e3 for p in points], [p.vx * 1e3 for p in points], '.', ms=2)
    ax.set_xlabel('midspan displacement x [mm]')
    ax.set_ylabel('midspan velocity dx/dt [mm/s]')
    ax.set_title(f'Poincaré map (last segment, {len(points)} points)')


def _spectrum_panel(ax, lateral) -> None:
    if len(lateral) >= 64:
        data = np.array(lateral)
        dt = float(np.median(np.diff(data[:, 0])))
        freqs, amp = spectrum.amplitude_spectrum(data[:, 1], 1.0 / dt)
        ax.semilogy(freqs[1:], np.maximum(amp[1:], 1e-12) * 1e3, lw=0.8)
    ax.set_xlabel('frequency [Hz]')
    ax.set_ylabel('amplitude of midspan x [mm]')
    ax.set_title('spectrum (last segment)')


def _orbit_panel(ax, lateral) -> None:
    if lateral:
        orbit = np.array(lateral[-4000:])
        ax.plot(orbit[:, 1] * 1e3, orbit[:, 2] * 1e3, lw=0.4)
        ax.set_aspect('equal', adjustable='datalim')
    ax.set_xlabel('midspan x [mm]')
    ax.set_ylabel('midspan y [mm]')
    ax.set_title('midspan orbit (last samples)')


def _measured_speed_figure(result, path) -> None:
    """``--source measured --kind speed`` (no model panels): the data path's lambda, the speed,
    the severity and the stick fraction and period."""
    fig, axes = pyplot().subplots(2, 2, figsize=(13, 9))
    _lambda_panel(axes[0, 0], result)
    _measured_lambda(axes[0, 0], result)
    _speed_panel(axes[0, 1], result.stick_slip)
    _severity_panel(axes[1, 0], result.stick_slip)
    _cycle_panel(axes[1, 1], result.stick_slip)
    save_figure(fig, path, dpi=110)


def _cycle_panel(ax, path) -> None:
    """Stick fraction and cycle period per update (the period only where whole cycles were found)."""
    updates = path.updates
    ax.plot([u.t for u in updates], [u.stick_fraction for u in updates], lw=1, color='C0')
    ax.set_ylim(0, 1)
    ax.set_ylabel('stick fraction', color='C0')
    twin = ax.twinx()
    cycles = [u for u in updates if u.period_s is not None]
    twin.plot([u.t for u in cycles], [u.period_s for u in cycles], '.', ms=3, color='C1')
    if cycles:
        twin.set_ylim(0, 1.3 * max(u.period_s for u in cycles))
    twin.set_ylabel('cycle period [s]', color='C1')
    _flag_shading(ax, path)
    ax.set_xlabel('time [s]')
    ax.set_title('stick fraction and period')


def _flag_shading(ax, path) -> None:
    """Where the stick-slip flag is set, from each update to the next."""
    updates = path.updates
    for u, nxt in zip(updates, updates[1:]):
        if u.flag:
            ax.axvspan(u.t, nxt.t, color='C3', alpha=0.15, lw=0)
    for u in path.changes():
        ax.axvline(u.t, color='C3' if u.flag else 'C2', ls='--', lw=0.8)


def _speed_panel(ax, path) -> None:
    if path.samples:
        data = np.array(path.samples)
        ax.plot(data[:, 0], data[:, 1], lw=0.6, color='C0', label=f'{path.speed.field} (as recorded)')
        ax.legend(loc='upper right', fontsize=8)
    _flag_shading(ax, path)
    ax.set_xlabel('time [s]')
    ax.set_ylabel('speed (recorded unit)')
    ax.set_title('measured speed; red: stick-slip flag set')


def _severity_panel(ax, path) -> None:
    """The replayed severity per update, the recorded one where aligned, the thresholds, the flag."""
    settings = path.speed.monitor.settings
    if path.updates:
        t = [u.t for u in path.updates]
        ax.plot(t, [u.severity for u in path.updates], lw=1, color='C0', label='severity (replay)')
        start = path.agreement()['aligned_at']
        recorded = [v for _, v in path.recorded.severities]
        if start is not None:
            n = min(len(recorded), len(t) - start)
            ax.plot(t[start:start + n], recorded[:n], '.', ms=3, color='C1', label='severity (recorded)')
    ax.axhline(settings.on_threshold, color='C3', lw=0.6, ls=':', label=f'on {settings.on_threshold:g}')
    ax.axhline(settings.off_threshold, color='C2', lw=0.6, ls=':', label=f'off {settings.off_threshold:g}')
    _flag_shading(ax, path)
    ax.set_xlabel('time [s]')
    ax.set_ylabel('stick-slip index (w_max - w_min) / (2 w_mean)')
    ax.set_title('stick-slip severity and flag')
    ax.legend(loc='upper right', fontsize=8)
