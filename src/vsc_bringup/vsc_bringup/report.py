"""``vsc_report``: figures and tables from bags only (never from a node's memory).

Two reports, chosen by each bag's stored manoeuvre (``steer.maneuver``):

**The paper** (Tamaddoni & Taheri, DETC2008-49304), for every bag that is not an FMVSS 126
manoeuvre (e.g. the ``paper_step`` scenario): PNG figures matching the paper's

- Fig. 4 ``fig4_yaw_rate.png``: yaw rate and desired yaw rate, all bags on one axis;
- Fig. 5 ``fig5_estimates.png``: the axle cornering-stiffness estimates with the true values;
- Fig. 6 ``fig6_control.png``: the control force Uv and moment Ur;
- Fig. 7 ``fig7_sideslip.png``: lateral velocity and sideslip, controlled against uncontrolled;

plus ``brake_torques.png``, ``wheel_slip.png`` and ``lyapunov.png`` (V and dV/dt), and a
summary table (stdout and ``report.md``) with the paper's reported values beside ours.

**FMVSS No. 126** (49 CFR 571.126) for sine-with-dwell and slowly-increasing-steer bags:
:func:`evaluate_fmvss` -> :func:`write_fmvss_report` (``fmvss.md``, ``fmvss_yaw_rate_ratio.png``,
``fmvss_lateral_displacement.png``, ``fmvss_yaw_rate_<vehicle>_<controller>.png``), verdicts
per run and per vehicle + controller. :func:`fmvss_table` gives the Markdown tables alone.

Usage::

    vsc_report BAG [BAG ...] [--out DIR] [--truth-cf 120000 --truth-cr 84000] [--A DEG]

Python::

    from vsc_bringup.report import evaluate_fmvss, write_fmvss_report
    results = evaluate_fmvss(bag_dirs)            # A from the slowly-increasing-steer bags
    write_fmvss_report(results, 'out/')
"""
from __future__ import annotations

import argparse
import math
import sys
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Iterable, Mapping, Sequence

import numpy as np

from . import metrics as mt
from .signals import FMVSS_TOPICS, WHEELS, RunSignals, load_run, load_scenario

__all__ = ['TRUTH_CF', 'TRUTH_CR', 'PAPER_REPORTED', 'PaperMetrics', 'paper_metrics',
           'paper_table', 'write_paper_report', 'FMVSS_MANEUVERS', 'FmvssRun', 'FmvssGroup',
           'evaluate_fmvss', 'fmvss_groups', 'fmvss_table', 'write_fmvss_report',
           'fmvss_section', 'plot_yaw_rate_ratio', 'plot_lateral_displacement', 'plot_swd_series',
           'main']

#: True axle cornering stiffnesses of the paper's car [N/rad] (paper Fig. 5; sedan preset).
TRUTH_CF = 120_000.0
TRUTH_CR = 84_000.0
#: What the paper reports (read off its figures, as restated in the reading notes).
PAPER_REPORTED = {
    'beta_uncontrolled_deg': -2.5,     # Fig. 7
    'beta_controlled_deg': 1.5,        # Fig. 7
    'cf_hat': 120_000.0,               # Fig. 5
    'cr_hat': 84_000.0,                # Fig. 5
}
FMVSS_MANEUVERS = ('sine_with_dwell', 'slow_increase')
_DEG = 180.0 / math.pi
_WHEEL_TITLES = ('front left', 'front right', 'rear left', 'rear right')


# ============================================================================ formatting

def _fmt(value: Any, digits: int = 2, *, thousands: bool = False) -> str:
    if value is None:
        return '—'
    if isinstance(value, bool):
        return 'yes' if value else 'no'
    try:
        v = float(value)
    except (TypeError, ValueError):
        return str(value)
    if not math.isfinite(v):
        return '—'
    text = f'{v:,.0f}' if thousands else f'{v:.{digits}f}'
    if text.lstrip('-').strip('0.,') == '':      # no "-0.0"
        text = text.lstrip('-')
    return text


def _markdown_table(header: Sequence[str], rows: Iterable[Sequence[str]],
                    align: Sequence[str] | None = None) -> str:
    rows = [list(map(str, r)) for r in rows]
    align = align or ['l'] + ['r'] * (len(header) - 1)
    sep = ['---:' if a == 'r' else ':---:' if a == 'c' else ':---' for a in align]
    lines = ['| ' + ' | '.join(header) + ' |', '| ' + ' | '.join(sep) + ' |']
    lines += ['| ' + ' | '.join(r) + ' |' for r in rows]
    return '\n'.join(lines)


def _figure(rows: int, cols: int, *, width: float = 10.0, height: float = 3.2,
            sharex: bool = True):
    """A matplotlib Figure with its axes (object API: no pyplot state, no display needed)."""
    from matplotlib.figure import Figure

    fig = Figure(figsize=(width, height * rows), layout='constrained')
    axes = fig.subplots(rows, cols, sharex=sharex, squeeze=False)
    return fig, axes


def _grid(ax) -> None:
    ax.grid(True, alpha=0.3)


def _thousands(ax) -> None:
    """y tick labels with thousands separators (no offset or scientific notation)."""
    from matplotlib.ticker import FuncFormatter

    ax.yaxis.set_major_formatter(FuncFormatter(lambda v, _pos: f'{v:,.0f}'))


def _log_scale_if_apart(ax, series: Sequence[np.ndarray | None], spread: float = 100.0
                        ) -> bool:
    """A symmetric-log y axis when the runs' peaks differ more than ``spread`` times (the
    paper gains' 1e9 N m next to the tuned preset's 3e4 made the latter a flat line); linear
    within a tenth of the smallest peak. Returns whether it did."""
    peaks = []
    for y in series:
        if y is None:
            continue
        finite = np.abs(np.asarray(y, float))
        finite = finite[np.isfinite(finite)]
        if finite.size and finite.max() > 0.0:
            peaks.append(float(finite.max()))
    if len(peaks) < 2 or max(peaks) < spread * min(peaks):
        return False
    ax.set_yscale('symlog', linthresh=0.1 * min(peaks))
    ax.text(0.01, 0.03, f'symmetric log scale (linear within ±{0.1 * min(peaks):.3g}): the '
            f'runs peak from {min(peaks):.3g} to {max(peaks):.3g}', transform=ax.transAxes,
            fontsize=7, color='C3')
    return True


# ============================================================================ paper metrics

@dataclass
class PaperMetrics:
    """The paper's quantities for one bag (angles in deg, rates in deg/s, SI otherwise)."""

    name: str
    label: str
    controlled: bool | None
    t_steer: float
    beta_peak_deg: float
    t_beta_peak: float
    beta_final_deg: float
    v_final: float
    r_final_deg_s: float
    track_rms_deg_s: float | None
    track_max_deg_s: float | None
    cf_final: float | None
    cr_final: float | None
    cf_settle_s: float | None          # after the start of steer; NaN: not within at the end
    cr_settle_s: float | None
    uv_peak: float | None
    ur_peak: float | None
    brake_applied_peak: tuple[float, ...]
    brake_cmd_peak: tuple[float, ...] | None
    slip_min: tuple[float, ...]        # most negative wheel slip (braking) per wheel
    lyapunov: mt.LyapunovSummary | None
    tol: float = 0.10
    final_window: float = 0.5


def _is_controlled(run: RunSignals) -> bool | None:
    c = run.scenario.controlled
    if c is not None:
        return c
    if run.Ur is None:
        return False
    return bool(np.nanmax(np.abs(run.Ur)) > 0.0) if np.isfinite(run.Ur).any() else False


def _is_adaptive(run: RunSignals) -> bool:
    """The run's controller estimates the stiffnesses and reports V (the Lyapunov law); the
    estimate topic of the others carries zeros by definition, not data. A bag that does not
    say which controller ran counts as adaptive (its topics are shown as they are)."""
    ctype = run.scenario.controller_type
    return ctype is None or ctype.lower() == 'lyapunov'


def paper_metrics(run: RunSignals, *, truth_cf: float = TRUTH_CF, truth_cr: float = TRUTH_CR,
                  tol: float = 0.10, final_window: float = 0.5) -> PaperMetrics:
    """Peak and final sideslip, yaw-rate tracking error after the start of steer, final
    estimates and their settling time into +-``tol`` of the truth (counted from the start of
    steer), peak control effort and brake torques, the Lyapunov summary, for one run.
    "Final" is the mean over the last ``final_window`` seconds (the estimates: last sample).
    A controller that does not adapt has no estimates and no V: '—', not its zeros."""
    t = run.t
    adaptive = _is_adaptive(run)
    t0 = run.steer_start
    beta_peak, t_bp = mt.peak_abs(t, run.beta, t_from=t0)
    track = None
    if run.r_d is not None:
        track = mt.tracking_error(t, run.r, run.r_d, t_from=t0)

    def last(a: np.ndarray | None) -> float | None:
        return None if a is None or not adaptive else mt.final_value(t, a, 0.0)

    def settle(a: np.ndarray | None, truth: float) -> float | None:
        if a is None or not adaptive:
            return None
        ts = mt.time_to_within(t, a, truth, tol=tol, t_from=t0)
        return ts - t0 if math.isfinite(ts) else math.nan

    def peak(a: np.ndarray | None) -> float | None:
        return None if a is None else mt.peak_abs(t, a)[0]

    def col_max(a: np.ndarray) -> tuple[float, ...]:
        out = []
        for i in range(a.shape[1]):
            c = a[:, i]
            out.append(float(np.nanmax(c)) if np.isfinite(c).any() else math.nan)
        return tuple(out)

    kappa = run.kappa
    slip_min = tuple(float(np.nanmin(kappa[:, i])) if np.isfinite(kappa[:, i]).any()
                     else math.nan for i in range(4))
    lyap = None
    if adaptive and run.lyapunov_V is not None and np.isfinite(run.lyapunov_V).sum() > 1:
        lyap = mt.lyapunov_summary(t, run.lyapunov_V)
    return PaperMetrics(
        name=run.name, label=run.label, controlled=_is_controlled(run), t_steer=t0,
        beta_peak_deg=beta_peak * _DEG, t_beta_peak=t_bp,
        beta_final_deg=mt.final_value(t, run.beta, final_window) * _DEG,
        v_final=mt.final_value(t, run.v, final_window),
        r_final_deg_s=mt.final_value(t, run.r, final_window) * _DEG,
        track_rms_deg_s=None if track is None else track.rms * _DEG,
        track_max_deg_s=None if track is None else track.max_abs * _DEG,
        cf_final=last(run.cf_hat), cr_final=last(run.cr_hat),
        cf_settle_s=settle(run.cf_hat, truth_cf), cr_settle_s=settle(run.cr_hat, truth_cr),
        uv_peak=peak(run.Uv), ur_peak=peak(run.Ur),
        brake_applied_peak=col_max(run.brake_applied),
        brake_cmd_peak=None if run.brake_cmd is None else col_max(run.brake_cmd),
        slip_min=slip_min, lyapunov=lyap, tol=tol, final_window=final_window)


def paper_table(results: Sequence[PaperMetrics], *, truth_cf: float = TRUTH_CF,
                truth_cr: float = TRUTH_CR) -> str:
    """Markdown: one row per quantity, one column per bag, and a last column with the value
    the paper reports (where it reports one)."""
    if not results:
        return '_no bags_'
    tol = results[0].tol
    win = results[0].final_window
    ref = PAPER_REPORTED
    paper_beta = (f"{ref['beta_uncontrolled_deg']:+.1f} uncontrolled, "
                  f"{ref['beta_controlled_deg']:+.1f} controlled (Fig. 7)")
    rows: list[list[str]] = []

    def row(name: str, values: list[str], paper: str = '—') -> None:
        rows.append([name, *values, paper])

    row('controller', [r.label for r in results])
    row('start of steer [s]', [_fmt(r.t_steer, 2) for r in results])
    row('peak sideslip [deg] (at t [s])',
        [f'{_fmt(r.beta_peak_deg, 2)} ({_fmt(r.t_beta_peak, 2)})' for r in results])
    row(f'final sideslip [deg] (mean of last {win:g} s)',
        [_fmt(r.beta_final_deg, 2) for r in results], paper_beta)
    row('final lateral velocity [m/s]', [_fmt(r.v_final, 3) for r in results])
    row('final yaw rate [deg/s]', [_fmt(r.r_final_deg_s, 2) for r in results])
    row('yaw-rate error r - r_d after steer, RMS [deg/s]',
        [_fmt(r.track_rms_deg_s, 2) for r in results], '"follows" (Fig. 4)')
    row('yaw-rate error r - r_d after steer, max [deg/s]',
        [_fmt(r.track_max_deg_s, 2) for r in results])
    row('final Cf^ [N/rad]', [_fmt(r.cf_final, thousands=True) for r in results],
        f"≈ {ref['cf_hat']:,.0f} (Fig. 5)")
    row(f'Cf^ within {tol:.0%} of {truth_cf:,.0f} from [s after steer]',
        [_settle_text(r.cf_settle_s) for r in results])
    row('final Cr^ [N/rad]', [_fmt(r.cr_final, thousands=True) for r in results],
        f"≈ {ref['cr_hat']:,.0f} (Fig. 5)")
    row(f'Cr^ within {tol:.0%} of {truth_cr:,.0f} from [s after steer]',
        [_settle_text(r.cr_settle_s) for r in results])
    row('peak Uv [N]', [_fmt(r.uv_peak, thousands=True) for r in results], 'Fig. 6')
    row('peak Ur [N m]', [_fmt(r.ur_peak, thousands=True) for r in results], 'Fig. 6')
    for i, w in enumerate(_WHEEL_TITLES):
        row(f'peak brake torque applied, {w} [N m]',
            [_fmt(r.brake_applied_peak[i], thousands=True) for r in results])
    for i, w in enumerate(_WHEEL_TITLES):
        row(f'most negative wheel slip, {w} [-]', [_fmt(r.slip_min[i], 3) for r in results])
    row('Lyapunov V: max / final',
        [('—' if r.lyapunov is None else
          f'{r.lyapunov.v_max:.3g} / {r.lyapunov.v_final:.3g}') for r in results])
    row('Lyapunov dV/dt: max (share of samples > 0)',
        [('—' if r.lyapunov is None else
          f'{r.lyapunov.vdot_max:.3g} ({r.lyapunov.increasing_fraction:.1%})')
         for r in results], 'V_dot <= 0 (eq. 23)')
    header = ['quantity', *[f'`{r.name}`' for r in results], 'paper reports']
    return _markdown_table(header, rows, ['l'] + ['r'] * len(results) + ['l'])


def _settle_text(value: float | None) -> str:
    if value is None:
        return '—'
    if not math.isfinite(value):
        return 'not within at end'
    return f'{value:.2f}'


# ============================================================================ paper figures

def _color(i: int) -> str:
    return f'C{i % 10}'


def _mark_steer(ax, runs: Sequence[RunSignals]) -> None:
    starts = {round(r.steer_start, 3) for r in runs if math.isfinite(r.steer_start)}
    for s in starts:
        ax.axvline(s, color='0.6', lw=0.8, ls=':')


def plot_yaw_rate(runs: Sequence[RunSignals], path: Path) -> Path:
    """Paper Fig. 4: yaw rate (solid) and desired yaw rate (dashed) of every bag."""
    fig, axes = _figure(1, 1, height=4.2)
    ax = axes[0, 0]
    for i, run in enumerate(runs):
        ax.plot(run.t, run.r * _DEG, color=_color(i), lw=1.6, label=f'r: {run.label}')
        if run.r_d is not None:
            ax.plot(run.t, run.r_d * _DEG, color=_color(i), lw=1.2, ls='--',
                    label=f'desired r_d: {run.label}')
    _mark_steer(ax, runs)
    ax.set_xlabel('time t [s]')
    ax.set_ylabel('yaw rate [deg/s]')
    ax.set_title('Yaw rate and desired yaw rate (cf. paper Fig. 4)')
    _grid(ax)
    ax.legend(loc='best', fontsize=8)
    fig.savefig(path, dpi=130)
    return path


def plot_estimates(runs: Sequence[RunSignals], path: Path, *, truth_cf: float = TRUTH_CF,
                   truth_cr: float = TRUTH_CR, tol: float = 0.10) -> Path:
    """Paper Fig. 5: Cf^ and Cr^ (dashed, as the paper draws its estimates) with the true axle
    values (solid) and the +-tol band; runs of controllers that do not adapt are left out."""
    from matplotlib.ticker import FuncFormatter

    fig, axes = _figure(2, 1)
    fmt = FuncFormatter(lambda v, _pos: f'{v:,.0f}')
    for ax, attr, truth, title in ((axes[0, 0], 'cf_hat', truth_cf, 'front axle Cf^'),
                                   (axes[1, 0], 'cr_hat', truth_cr, 'rear axle Cr^')):
        top = 2.0 * truth
        bottom = -0.25 * truth
        off_scale = []
        for i, run in enumerate(runs):
            est = getattr(run, attr)
            if est is None or not _is_adaptive(run):
                continue
            ax.plot(run.t, est, color=_color(i), lw=1.6, ls='--',
                    label=f'{title}: {run.label}')
            finite = est[np.isfinite(est)]
            if finite.size and (finite.max() > top or finite.min() < bottom):
                off_scale.append(f'{run.label}: {finite.min():,.3g} .. {finite.max():,.3g}')
        ax.axhline(truth, color='k', ls='-', lw=1.2, label=f'true value {truth:,.0f} N/rad')
        ax.axhspan((1 - tol) * truth, (1 + tol) * truth, color='k', alpha=0.07,
                   label=f'±{tol:.0%}')
        ax.set_ylim(bottom, top)
        if off_scale:
            ax.text(0.01, 0.97, 'off scale: ' + '; '.join(off_scale), transform=ax.transAxes,
                    va='top', fontsize=7, color='C3')
        ax.yaxis.set_major_formatter(fmt)
        ax.set_ylabel(f'{title} [N/rad]')
        ax.set_title(f'Cornering-stiffness estimate, {title} (cf. paper Fig. 5)')
        _mark_steer(ax, runs)
        _grid(ax)
        ax.legend(loc='lower right', fontsize=8)
    axes[1, 0].set_xlabel('time t [s]')
    fig.savefig(path, dpi=130)
    return path


def plot_control(runs: Sequence[RunSignals], path: Path) -> Path:
    """Paper Fig. 6: the control force Uv and yaw moment Ur (allocator achieved Ur dashed)."""
    fig, axes = _figure(2, 1)
    for i, run in enumerate(runs):
        if run.Uv is not None:
            axes[0, 0].plot(run.t, run.Uv, color=_color(i), lw=1.5, label=run.label)
        if run.Ur is not None:
            axes[1, 0].plot(run.t, run.Ur, color=_color(i), lw=1.5, label=f'Ur: {run.label}')
        if run.yaw_achieved is not None:
            axes[1, 0].plot(run.t, run.yaw_achieved, color=_color(i), lw=1.0, ls='--',
                            label=f'achieved by the brakes: {run.label}')
    for ax, attr in ((axes[0, 0], 'Uv'), (axes[1, 0], 'Ur')):
        if not _log_scale_if_apart(ax, [getattr(r, attr) for r in runs]):
            _thousands(ax)
    axes[0, 0].set_ylabel('Uv [N]')
    axes[0, 0].set_title('Control lateral force Uv (cf. paper Fig. 6)')
    axes[1, 0].set_ylabel('Ur [N m]')
    axes[1, 0].set_title('Control yaw moment Ur (cf. paper Fig. 6)')
    axes[1, 0].set_xlabel('time t [s]')
    for ax in axes[:, 0]:
        _mark_steer(ax, runs)
        _grid(ax)
        if ax.get_legend_handles_labels()[0]:
            ax.legend(loc='best', fontsize=8)
    fig.savefig(path, dpi=130)
    return path


def plot_sideslip(runs: Sequence[RunSignals], path: Path) -> Path:
    """Paper Fig. 7: lateral velocity v and sideslip beta, with the paper's reported steady
    sideslip values as dotted lines."""
    fig, axes = _figure(2, 1)
    for i, run in enumerate(runs):
        axes[0, 0].plot(run.t, run.v, color=_color(i), lw=1.5, label=run.label)
        axes[1, 0].plot(run.t, run.beta * _DEG, color=_color(i), lw=1.5, label=run.label)
    ref = PAPER_REPORTED
    axes[1, 0].axhline(ref['beta_uncontrolled_deg'], color='0.3', ls=':', lw=1.2,
                       label=f"paper, uncontrolled: {ref['beta_uncontrolled_deg']:+.1f} deg")
    axes[1, 0].axhline(ref['beta_controlled_deg'], color='0.3', ls='-.', lw=1.2,
                       label=f"paper, controlled: {ref['beta_controlled_deg']:+.1f} deg")
    axes[0, 0].set_ylabel('lateral velocity v [m/s]')
    axes[0, 0].set_title('Lateral velocity (cf. paper Fig. 7)')
    axes[1, 0].set_ylabel('sideslip β = atan2(v, u) [deg]')
    axes[1, 0].set_title('Vehicle sideslip, controlled against uncontrolled (cf. paper Fig. 7)')
    axes[1, 0].set_xlabel('time t [s]')
    for ax in axes[:, 0]:
        _mark_steer(ax, runs)
        _grid(ax)
        ax.legend(loc='best', fontsize=8)
    fig.savefig(path, dpi=130)
    return path


def plot_brakes(runs: Sequence[RunSignals], path: Path) -> Path:
    """The four brake torques: applied by the plant (solid), commanded by the allocator
    (dashed)."""
    fig, axes = _figure(2, 2, width=11.0, height=3.0)
    for k in range(4):
        ax = axes[k // 2, k % 2]
        for i, run in enumerate(runs):
            ax.plot(run.t, run.brake_applied[:, k], color=_color(i), lw=1.5,
                    label=f'applied: {run.label}')
            if run.brake_cmd is not None:
                ax.plot(run.t, run.brake_cmd[:, k], color=_color(i), lw=1.0, ls='--',
                        label=f'commanded: {run.label}')
        ax.set_title(f'Brake torque, {_WHEEL_TITLES[k]} ({WHEELS[k]})')
        ax.set_ylabel('brake torque [N m]')
        _thousands(ax)
        _mark_steer(ax, runs)
        _grid(ax)
    for ax in axes[1]:
        ax.set_xlabel('time t [s]')
    axes[0, 0].legend(loc='best', fontsize=7)
    fig.savefig(path, dpi=130)
    return path


def plot_wheel_slip(runs: Sequence[RunSignals], path: Path) -> Path:
    """Longitudinal slip of each wheel, (omega r_e - v_x) / max(|v_x|, 3 m/s)."""
    fig, axes = _figure(2, 2, width=11.0, height=3.0)
    for k in range(4):
        ax = axes[k // 2, k % 2]
        for i, run in enumerate(runs):
            ax.plot(run.t, run.kappa[:, k], color=_color(i), lw=1.4, label=run.label)
        ax.set_title(f'Wheel slip, {_WHEEL_TITLES[k]} ({WHEELS[k]})')
        ax.set_ylabel('slip κ [-] (< 0 braking)')
        _mark_steer(ax, runs)
        _grid(ax)
    for ax in axes[1]:
        ax.set_xlabel('time t [s]')
    axes[0, 0].legend(loc='best', fontsize=7)
    fig.savefig(path, dpi=130)
    return path


def plot_lyapunov(runs: Sequence[RunSignals], path: Path) -> Path | None:
    """The Lyapunov function V (from the estimate topic) and its derivative dV/dt."""
    have = [(i, r) for i, r in enumerate(runs)
            if _is_adaptive(r) and r.lyapunov_V is not None
            and np.isfinite(r.lyapunov_V).sum() > 1]
    if not have:
        return None
    fig, axes = _figure(2, 1)
    for i, run in have:
        ok = np.isfinite(run.lyapunov_V)
        axes[0, 0].plot(run.t[ok], run.lyapunov_V[ok], color=_color(i), lw=1.5, label=run.label)
        axes[1, 0].plot(run.t[ok], np.gradient(run.lyapunov_V[ok], run.t[ok]), color=_color(i),
                        lw=1.2, label=run.label)
    axes[1, 0].axhline(0.0, color='k', lw=0.8)
    _log_scale_if_apart(axes[0, 0], [r.lyapunov_V for _, r in have])
    _log_scale_if_apart(axes[1, 0], [np.gradient(r.lyapunov_V[np.isfinite(r.lyapunov_V)],
                                                 r.t[np.isfinite(r.lyapunov_V)])
                                     for _, r in have])
    axes[0, 0].set_ylabel('V (units of the controller)')
    axes[0, 0].set_title('Lyapunov function V (eq. 10 without its integral term), from the '
                         'estimate topic')
    axes[1, 0].set_ylabel('dV/dt [V per s]')
    axes[1, 0].set_title('dV/dt (eq. 23: never positive for the design model)')
    axes[1, 0].set_xlabel('time t [s]')
    for ax in axes[:, 0]:
        _mark_steer(ax, runs)
        _grid(ax)
        ax.legend(loc='best', fontsize=8)
    fig.savefig(path, dpi=130)
    return path


def write_paper_report(runs: Sequence[RunSignals], out_dir: Path | str, *,
                       truth_cf: float = TRUTH_CF, truth_cr: float = TRUTH_CR,
                       tol: float = 0.10) -> tuple[str, list[Path]]:
    """Write the paper's figures into ``out_dir``; return (Markdown section, figure paths)."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    figs = [plot_yaw_rate(runs, out / 'fig4_yaw_rate.png')]
    if any(r.cf_hat is not None for r in runs):
        figs.append(plot_estimates(runs, out / 'fig5_estimates.png', truth_cf=truth_cf,
                                   truth_cr=truth_cr, tol=tol))
    if any(r.Ur is not None or r.Uv is not None for r in runs):
        figs.append(plot_control(runs, out / 'fig6_control.png'))
    figs.append(plot_sideslip(runs, out / 'fig7_sideslip.png'))
    figs.append(plot_brakes(runs, out / 'brake_torques.png'))
    figs.append(plot_wheel_slip(runs, out / 'wheel_slip.png'))
    ly = plot_lyapunov(runs, out / 'lyapunov.png')
    if ly is not None:
        figs.append(ly)
    results = [paper_metrics(r, truth_cf=truth_cf, truth_cr=truth_cr, tol=tol) for r in runs]
    lines = ['## Paper reproduction (Tamaddoni & Taheri, DETC2008-49304)', '',
             'Bags: ' + ', '.join(f'`{r.path}`' for r in runs), '',
             paper_table(results, truth_cf=truth_cf, truth_cr=truth_cr), '',
             'The paper\'s values are read off its figures (reading notes, section 4); it '
             'reports no tracking error or effort numbers. Times are simulation time; '
             'settling times count from the start of steer.', '']
    notes = [f'- `{r.name}`: {n}' for r in runs for n in r.notes]
    if notes:
        lines += ['Notes on the bags:', '', *notes, '']
    lines += [f'![{p.stem}]({p.name})' for p in figs] + ['']
    return '\n'.join(lines), figs


# ============================================================================ FMVSS 126

@dataclass
class FmvssRun:
    """One FMVSS 126 run read from a bag: a sine with dwell (``swd``) or a slowly increasing
    steer (``sis``)."""

    bag: Path
    name: str
    vehicle: str
    controller: str
    maneuver: str
    direction: str                 # 'left' (counterclockwise first) or 'right'
    amplitude_deg: float
    entry_speed_kmh: float
    A_deg: float | None = None     # the A this run is judged against (SWD)
    A_source: str = 'unknown'      # 'given', 'slowly increasing steer bags' or 'unknown'
    swd: mt.SwdResult | None = None
    sis: mt.SisResult | None = None
    t: np.ndarray | None = None
    notes: list[str] = field(default_factory=list)
    #: made under the rule's conditions: False for a sine with dwell entered outside
    #: 80 +- 2 km/h (S7.9.2), which then counts neither as a pass nor as a failure
    valid: bool = True

    @property
    def passed(self) -> bool | None:
        """The run's verdict (:attr:`vsc_bringup.metrics.SwdResult.passed`); None when a
        criterion could not be evaluated or the run is not :attr:`valid`."""
        return None if self.swd is None or not self.valid else self.swd.passed

    @property
    def group(self) -> tuple[str, str]:
        return (self.vehicle, self.controller)


@dataclass
class FmvssGroup:
    """All sine-with-dwell runs of one vehicle + controller, and the verdict."""

    vehicle: str
    controller: str
    A_deg: float | None
    A_source: str
    runs: list[FmvssRun]
    expected: list[float]
    missing: dict[str, list[float]]        # per direction
    verdict: str                           # PASS, FAIL, INCOMPLETE or UNDETERMINED
    failed: list[FmvssRun]


def _direction(sign: float) -> str:
    return 'left' if sign >= 0 else 'right'


def _entry_speed(run: RunSignals, t_ref: float) -> float:
    u = mt.interp_at(run.t, run.u, t_ref) if math.isfinite(t_ref) else math.nan
    return u * 3.6


def _vehicle_name(run: RunSignals) -> str:
    return run.scenario.vehicle_preset or 'unknown vehicle'


def _A_for(A_deg: float | Mapping[str, float] | None, vehicle: str) -> float | None:
    if A_deg is None:
        return None
    if isinstance(A_deg, Mapping):
        v = A_deg.get(vehicle)
        return None if v is None else float(v)
    return float(A_deg)


def evaluate_fmvss(bag_dirs: Iterable[Path | str], *,
                   A_deg: float | Mapping[str, float] | None = None,
                   gvwr_kg: float | Mapping[str, float] | None = None,
                   cutoff_of: str = 'combined',
                   runs: Sequence[RunSignals] | None = None) -> list[FmvssRun]:
    """FMVSS 126 metrics of every sine-with-dwell and slowly-increasing-steer bag.

    A (S7.6.1) is taken from ``A_deg`` (one value, or one per vehicle preset) or else from the
    slowly-increasing-steer bags of the same vehicle among ``bag_dirs`` (the mean of their
    absolute per-run A's, each to 0.1 deg). Without either, the displacement criterion's
    applicability (5A and above, S5.2.3) stays undetermined. ``gvwr_kg`` (one value or per
    vehicle; default: the stored vehicle mass, else light) sets the S5.2.3 threshold. Bags of
    other manoeuvres are skipped. ``runs`` may pass already loaded signals instead of paths.
    """
    loaded = list(runs) if runs is not None else \
        [load_run(b, topics=FMVSS_TOPICS) for b in bag_dirs]
    out: list[FmvssRun] = []
    sis_by_vehicle: dict[str, list[float]] = {}
    swd_runs: list[RunSignals] = []
    for run in loaded:
        man = run.scenario.maneuver
        if man == 'slow_increase':
            res = mt.slowly_increasing_steer_A(run.t, run.steering_wheel, run.ay,
                                               cutoff_of=cutoff_of)
            fr = FmvssRun(bag=run.path, name=run.name, vehicle=_vehicle_name(run),
                          controller=run.scenario.controller_label, maneuver=man,
                          direction=_direction(res.direction),
                          amplitude_deg=float(run.scenario.amplitude_deg or math.nan),
                          entry_speed_kmh=_entry_speed(run, run.steer_start), sis=res,
                          notes=list(res.notes) + list(run.notes))
            out.append(fr)
            if math.isfinite(res.A_deg):
                sis_by_vehicle.setdefault(fr.vehicle, []).append(res.A_deg)
        elif man == 'sine_with_dwell':
            swd_runs.append(run)
    A_from_sis = {v: mt.characteristic_A(vals) for v, vals in sis_by_vehicle.items()}
    for run in swd_runs:
        vehicle = _vehicle_name(run)
        A = _A_for(A_deg, vehicle)
        source = 'given'
        if A is None:
            A = A_from_sis.get(vehicle)
            source = 'slowly increasing steer bags'
        if A is None or not math.isfinite(A):
            A, source = None, 'unknown'
        gv = gvwr_kg.get(vehicle) if isinstance(gvwr_kg, Mapping) else gvwr_kg
        if gv is None:
            gv = run.vehicle.mass
        amp = run.scenario.amplitude_deg
        res = mt.sine_with_dwell_metrics(
            run.t, run.steering_wheel, run.r, run.ay,
            amplitude_deg=None if amp is None else abs(amp), A_deg=A, gvwr_kg=gv,
            x=run.x, y=run.y, psi=run.psi, cutoff_of=cutoff_of)
        notes = list(res.notes) + list(run.notes)
        if A is None:
            notes.append('A unknown: S5.2.3 applicability (5A and above) undetermined')
        speed = _entry_speed(run, res.t_bos)
        valid = not (math.isfinite(speed) and abs(speed - 80.0) > 2.0)
        if not valid:
            notes.append(f'entry speed {speed:.1f} km/h is outside 80 ± 2 km/h (S7.9.2): '
                         'not a valid run, counted neither way')
        if run.scenario.speed.get('mode') not in (None, 'coast'):
            notes.append(f"speed mode {run.scenario.speed.get('mode')!r}: S7.9.2 asks for "
                         'coasting')
        sign = res.direction if res.direction else (1 if (amp or 0) >= 0 else -1)
        out.append(FmvssRun(bag=run.path, name=run.name, vehicle=vehicle,
                            controller=run.scenario.controller_label, maneuver='sine_with_dwell',
                            direction=_direction(sign), amplitude_deg=res.amplitude_deg,
                            entry_speed_kmh=speed, A_deg=A, A_source=source, swd=res,
                            t=run.t, notes=notes, valid=valid))
    return out


def fmvss_groups(results: Sequence[FmvssRun], *, tol_deg: float = 0.5) -> list[FmvssGroup]:
    """Group the sine-with-dwell runs by vehicle + controller and give each group a verdict:

    - FAIL: a run fails S5.2.1, S5.2.2 or (where it applies) S5.2.3;
    - UNDETERMINED: no run fails but some criterion could not be evaluated (e.g. A unknown, a
      record too short) or a run was not made under the rule's conditions (an entry speed
      outside 80 +- 2 km/h);
    - INCOMPLETE: every run passes, but the series of S7.9.3 / S7.9.4 is not complete in both
      directions (the missing amplitudes are listed);
    - PASS: every run of both complete series passes.
    """
    groups: dict[tuple[str, str], list[FmvssRun]] = {}
    for r in results:
        if r.swd is not None:
            groups.setdefault(r.group, []).append(r)
    out: list[FmvssGroup] = []
    for (vehicle, controller), runs in sorted(groups.items()):
        runs = sorted(runs, key=lambda r: (r.direction, r.amplitude_deg))
        As = {r.A_deg for r in runs if r.A_deg is not None}
        A = next(iter(As)) if len(As) == 1 else None
        source = runs[0].A_source if A is not None else 'unknown'
        expected = mt.swd_amplitudes(A) if A else []
        missing: dict[str, list[float]] = {}
        for d in ('left', 'right'):
            have = [r.amplitude_deg for r in runs if r.direction == d]
            miss = [a for a in expected if not any(abs(a - h) <= tol_deg for h in have)]
            if miss or not expected:
                missing[d] = miss
        failed = [r for r in runs if r.passed is False]
        if failed:
            verdict = 'FAIL'
        elif any(r.passed is None for r in runs) or A is None:
            verdict = 'UNDETERMINED'
        elif any(missing.values()):
            verdict = 'INCOMPLETE'
        else:
            verdict = 'PASS'
        out.append(FmvssGroup(vehicle=vehicle, controller=controller, A_deg=A, A_source=source,
                              runs=runs, expected=expected, missing=missing, verdict=verdict,
                              failed=failed))
    return out


def _check(value: bool | None) -> str:
    return '—' if value is None else ('pass' if value else '**FAIL**')


def fmvss_table(bags_or_results: Sequence[FmvssRun] | Sequence[Path | str], **kwargs: Any
                ) -> str:
    """Markdown tables of an FMVSS 126 evaluation: A from the slowly increasing steer, every
    sine-with-dwell run, and the verdict per vehicle + controller. Takes bag folders
    (evaluated with :func:`evaluate_fmvss` and ``kwargs``) or its results."""
    items = list(bags_or_results)
    if items and not isinstance(items[0], FmvssRun):
        results = evaluate_fmvss(items, **kwargs)
    else:
        results = items  # type: ignore[assignment]
    parts: list[str] = []
    sis = [r for r in results if r.sis is not None]
    if sis:
        rows = [[r.vehicle, r.direction, f'`{r.name}`', _fmt(r.entry_speed_kmh, 1),
                 _fmt(r.sis.A_deg, 1), _fmt(r.sis.slope / _DEG, 4), str(r.sis.n_points),
                 '; '.join(r.notes) or '']
                for r in sorted(sis, key=lambda r: (r.vehicle, r.direction, r.name))]
        parts += ['### Slowly increasing steer (S7.6): A per run', '',
                  _markdown_table(['vehicle', 'direction', 'bag', 'speed [km/h]',
                                   'A [deg] (S7.6.1)', 'a_y / SWA [m/s² per deg]',
                                   'points', 'notes'], rows,
                                  ['l', 'l', 'l', 'r', 'r', 'r', 'r', 'l']), '']
        by_v: dict[str, list[float]] = {}
        for r in sis:
            by_v.setdefault(r.vehicle, []).append(r.sis.A_deg)
        parts += [_markdown_table(['vehicle', 'runs',
                                   'A [deg] (mean of the absolute values, S7.6.1)',
                                   'sine-with-dwell amplitudes [deg] (S7.9.3, S7.9.4)'],
                                  [[v, str(len(vals)), _fmt(mt.characteristic_A(vals), 1),
                                    _amplitudes_text(mt.characteristic_A(vals))]
                                   for v, vals in sorted(by_v.items())],
                                  ['l', 'r', 'r', 'l']), '']
    swd = [r for r in results if r.swd is not None]
    if swd:
        rows = []
        for r in sorted(swd, key=lambda r: (r.vehicle, r.controller, r.direction,
                                            r.amplitude_deg)):
            s = r.swd
            rows.append([r.vehicle, r.controller, r.direction, _fmt(r.amplitude_deg, 1),
                         _fmt(s.multiple_of_A, 2), f'`{r.name}`', _fmt(r.entry_speed_kmh, 1),
                         _fmt(s.peak_yaw_rate * _DEG, 1), _fmt(100 * s.ratio_1s, 1),
                         _fmt(100 * s.ratio_175s, 1), _fmt(s.displacement, 2),
                         _fmt(s.displacement_path, 2), _check(s.pass_1s), _check(s.pass_175s),
                         ('n/a (< 5A)' if s.displacement_applies is False
                          else _check(s.pass_displacement)),
                         _check(r.passed), '; '.join(r.notes)])
        parts += ['### Sine with dwell (S7.9), per run', '',
                  'Yaw rate ratio = yaw rate at COS + 1.000 s (1.750 s) over the peak yaw rate '
                  'after the steering reversal (S5.2.1 <= 35 %, S5.2.2 <= 20 %); lateral '
                  'displacement of the CoM at BOS + 1.07 s by double integration of a_y '
                  '(S7.11.9; S5.2.3 >= 1.83 m for GVWR <= 3,500 kg, from 5A up); "path" is '
                  'the same from the recorded CoM position, as a cross-check.', '',
                  _markdown_table(['vehicle', 'controller', 'dir', 'amplitude [deg]', '× A',
                                   'bag', 'entry [km/h]', 'peak r [deg/s]', 'ratio 1.0 s [%]',
                                   'ratio 1.75 s [%]', 'disp. 1.07 s [m]', 'disp. path [m]',
                                   'S5.2.1', 'S5.2.2', 'S5.2.3', 'run', 'notes'], rows,
                                  ['l', 'l', 'l', 'r', 'r', 'l'] + ['r'] * 6 + ['c'] * 4
                                  + ['l']), '']
        groups = fmvss_groups(results)
        rows = []
        for g in groups:
            miss = '; '.join(_missing_text(d, m, g.expected) for d, m in g.missing.items()
                             if m or not g.expected)
            rows.append([g.vehicle, g.controller, _fmt(g.A_deg, 1), g.A_source,
                         str(len(g.runs)), str(len(g.failed)), miss or 'none',
                         f'**{g.verdict}**'])
        parts += ['### Verdict per vehicle and controller', '',
                  _markdown_table(['vehicle', 'controller', 'A [deg]', 'A from', 'runs',
                                   'failed', 'missing amplitudes [deg]', 'verdict'], rows,
                                  ['l', 'l', 'r', 'l', 'r', 'r', 'l', 'c']), '']
    return '\n'.join(parts) if parts else '_no FMVSS 126 bags_'


def _missing_text(direction: str, missing: list[float], expected: list[float]) -> str:
    if not expected:
        return f'{direction}: series unknown (no A)'
    if len(missing) == len(expected):
        return f'{direction}: all {len(expected)} (no run)'
    return f"{direction}: {', '.join(f'{a:g}' for a in missing)}"


def _amplitudes_text(A: float) -> str:
    if not (A and math.isfinite(A)):
        return '—'
    return ', '.join(f'{a:g}' for a in mt.swd_amplitudes(A))


def _group_style(results: Sequence[FmvssRun]) -> dict[tuple[str, str], str]:
    keys = sorted({r.group for r in results if r.swd is not None})
    return {k: _color(i) for i, k in enumerate(keys)}


def plot_yaw_rate_ratio(results: Sequence[FmvssRun], path: Path | str) -> Path | None:
    """Yaw rate ratio at COS + 1.0 s and + 1.75 s against the steering amplitude, one line per
    vehicle + controller + direction, with the S5.2.1 (35 %) and S5.2.2 (20 %) limits; failing
    runs are ringed in red."""
    swd = [r for r in results if r.swd is not None]
    if not swd:
        return None
    path = Path(path)
    fig, axes = _figure(2, 1, height=3.6)
    colors = _group_style(swd)
    lo, hi = -25.0, 125.0
    for ax, attr, limit, when in ((axes[0, 0], 'ratio_1s', mt.YAW_RATIO_LIMIT_1S, '1.000 s'),
                                  (axes[1, 0], 'ratio_175s', mt.YAW_RATIO_LIMIT_175S, '1.750 s')):
        clipped = False
        for (vehicle, controller), color in colors.items():
            for d, marker, ls in (('left', 'o', '-'), ('right', 's', '--')):
                rr = sorted((r for r in swd if r.group == (vehicle, controller)
                             and r.direction == d), key=lambda r: r.amplitude_deg)
                if not rr:
                    continue
                amp = np.array([r.amplitude_deg for r in rr])
                val = np.array([100.0 * getattr(r.swd, attr) for r in rr])
                shown = np.clip(val, lo, hi)
                clipped |= bool(np.any(np.isfinite(val) & (val != shown)))
                ax.plot(amp, shown, color=color, marker=marker, ls=ls, lw=1.3, ms=5,
                        label=f'{vehicle}, {controller}, first steer {d}')
                bad = val > 100.0 * limit
                if bad.any():
                    ax.scatter(amp[bad], shown[bad], s=90, facecolors='none',
                               edgecolors='red', linewidths=1.3, zorder=5)
        ax.axhline(100.0 * limit, color='red', ls='--', lw=1.3,
                   label=f'limit {100 * limit:.0f} %')
        ax.set_ylim(lo, hi)
        ax.set_ylabel(f'yaw rate ratio at COS + {when} [%]')
        ax.set_title(f'Lateral stability, yaw rate {when} after completion of steer '
                     f'(FMVSS 126 S5.2.{1 if attr == "ratio_1s" else 2})')
        if clipped:
            ax.text(0.01, 0.97, f'values outside {lo:g}..{hi:g} % drawn at the edge',
                    transform=ax.transAxes, va='top', fontsize=7)
        _grid(ax)
        ax.legend(loc='center left', bbox_to_anchor=(1.01, 0.5), fontsize=7)
    axes[1, 0].set_xlabel('steering-wheel amplitude [deg]')
    fig.savefig(path, dpi=130)
    return path


def plot_lateral_displacement(results: Sequence[FmvssRun], path: Path | str) -> Path | None:
    """Lateral displacement 1.07 s after BOS against the amplitude, with the S5.2.3 minimum
    and, per group, the 5A amplitude from which it applies (dotted)."""
    swd = [r for r in results if r.swd is not None]
    if not swd:
        return None
    path = Path(path)
    fig, axes = _figure(1, 1, height=4.0)
    ax = axes[0, 0]
    colors = _group_style(swd)
    for (vehicle, controller), color in colors.items():
        grp = [r for r in swd if r.group == (vehicle, controller)]
        for d, marker, ls in (('left', 'o', '-'), ('right', 's', '--')):
            rr = sorted((r for r in grp if r.direction == d), key=lambda r: r.amplitude_deg)
            if rr:
                ax.plot([r.amplitude_deg for r in rr], [r.swd.displacement for r in rr],
                        color=color, marker=marker, ls=ls, lw=1.3, ms=5,
                        label=f'{vehicle}, {controller}, first steer {d}')
    for vehicle in sorted({r.vehicle for r in swd}):
        As = sorted({r.A_deg for r in swd if r.vehicle == vehicle and r.A_deg})
        for A in As:
            ax.axvline(5.0 * A, color='0.4', ls=':', lw=1.2,
                       label=f'5A = {5 * A:.1f} deg ({vehicle}): S5.2.3 applies from here')
    dmin = {r.swd.displacement_min for r in swd}
    for d in sorted(dmin):
        ax.axhline(d, color='red', ls='--', lw=1.3, label=f'minimum {d:.2f} m (S5.2.3)')
    ax.set_xlabel('steering-wheel amplitude [deg]')
    ax.set_ylabel('lateral displacement at BOS + 1.07 s [m]')
    ax.set_title('Responsiveness: lateral displacement of the CoM (FMVSS 126 S5.2.3, S7.11.9)')
    _grid(ax)
    ax.legend(loc='center left', bbox_to_anchor=(1.01, 0.5), fontsize=7)
    fig.savefig(path, dpi=130)
    return path


def _slug(text: str) -> str:
    return ''.join(c if c.isalnum() else '_' for c in text).strip('_').lower() or 'x'


def plot_swd_series(results: Sequence[FmvssRun], out_dir: Path | str) -> list[Path]:
    """Per vehicle + controller: the filtered, zeroed yaw rate against the time after COS for
    every run of the series (first steer left and right side by side), coloured by amplitude;
    failing runs dashed; the two instants of S5.2.1 / S5.2.2 dotted."""
    from matplotlib import colormaps
    from matplotlib.cm import ScalarMappable
    from matplotlib.colors import Normalize
    from matplotlib.lines import Line2D

    out = Path(out_dir)
    paths = []
    cmap = colormaps['viridis']
    for g in fmvss_groups(results):
        fig, axes = _figure(1, 2, width=12.5, height=4.2, sharex=True)
        amps = [r.amplitude_deg for r in g.runs]
        norm = Normalize(min(amps), max(amps) if max(amps) > min(amps) else min(amps) + 1.0)
        for k, d in enumerate(('left', 'right')):
            ax = axes[0, k]
            drawn = 0
            for r in (r for r in g.runs if r.direction == d):
                ch = r.swd.channels
                if ch is None or not math.isfinite(r.swd.t_cos):
                    continue
                ax.plot(ch.t - r.swd.t_cos, ch.yaw_rate * _DEG, color=cmap(norm(r.amplitude_deg)),
                        lw=1.1, ls='--' if r.passed is False else '-')
                drawn += 1
            for x in (1.0, 1.75):
                ax.axvline(x, color='red', ls=':', lw=1.0)
            ax.axvline(0.0, color='k', lw=0.8)
            ax.axhline(0.0, color='k', lw=0.5)
            ax.set_title(f'{g.vehicle}, {g.controller}: first steer {d} ({drawn} runs)')
            ax.set_xlabel('time after completion of steer [s]')
            ax.set_ylabel('yaw rate, filtered and zeroed [deg/s]')
            _grid(ax)
        axes[0, 0].legend(handles=[Line2D([], [], color='0.3', ls='-', label='run passes'),
                                   Line2D([], [], color='0.3', ls='--', label='run fails'),
                                   Line2D([], [], color='red', ls=':',
                                          label='COS + 1.0 s, + 1.75 s')],
                          loc='best', fontsize=7)
        fig.colorbar(ScalarMappable(norm=norm, cmap=cmap), ax=axes[0, :].tolist(),
                     label='steering-wheel amplitude [deg]')
        p = out / f'fmvss_yaw_rate_{_slug(g.vehicle)}_{_slug(g.controller)}.png'
        fig.savefig(p, dpi=130)
        paths.append(p)
    return paths


def write_fmvss_report(results: Sequence[FmvssRun], out_dir: Path | str) -> Path:
    """Write ``fmvss.md`` and the FMVSS figures into ``out_dir``; return the Markdown path."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    text = fmvss_section(results, out)
    path = out / 'fmvss.md'
    path.write_text(text + '\n', encoding='utf-8')
    return path


def fmvss_section(results: Sequence[FmvssRun], out_dir: Path | str) -> str:
    """The FMVSS Markdown section (tables + figure links); writes the figures."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    figs = [p for p in (plot_yaw_rate_ratio(results, out / 'fmvss_yaw_rate_ratio.png'),
                        plot_lateral_displacement(results, out / 'fmvss_lateral_displacement.png'))
            if p is not None]
    figs += plot_swd_series(results, out)
    lines = ['## FMVSS No. 126 (49 CFR 571.126)', '', fmvss_table(results), '',
             'Processing (S7.11): 12-pole phaseless Butterworth filters (10 Hz steering-wheel '
             'angle, 6 Hz yaw rate and lateral acceleration; the -3 dB point of the pair at '
             'the stated cut-off), zeroing over the 1 s before the steering rate first '
             'exceeds 75 deg/s for 200 ms, BOS at 5 deg, COS at the return to zero of the '
             'filtered angle, both interpolated. Choices the rule leaves open: the yaw rate '
             'ratio is signed (a yaw rate that has swung past zero gives a negative ratio, '
             'which passes); A is regressed over 0.1 g <= |a_y| <= 0.375 g of the ramp; the '
             'S5.2.3 threshold uses the GVWR given, else the stored vehicle mass; the entry '
             'speed is u at BOS (S7.9.2: 80 +- 2 km/h, coasting).', '']
    lines += [f'![{p.stem}]({p.name})' for p in figs] + ['']
    return '\n'.join(lines)


# ============================================================================ command line

def main(argv: Sequence[str] | None = None) -> int:
    """``vsc_report``: see the module docstring. Exit status 0, 2 for unusable arguments."""
    parser = argparse.ArgumentParser(prog='vsc_report', description=(
        'Figures and tables from VSC bags: the paper\'s Figs. 4-7 for ordinary runs, the '
        'FMVSS 126 evaluation for sine-with-dwell and slowly-increasing-steer runs.'))
    parser.add_argument('bags', nargs='+', type=Path, metavar='BAG', help='bag folders')
    parser.add_argument('--out', type=Path, default=Path('report'),
                        help='output folder (default: ./report)')
    parser.add_argument('--truth-cf', type=float, default=TRUTH_CF,
                        help='true front axle cornering stiffness [N/rad] (default 120000)')
    parser.add_argument('--truth-cr', type=float, default=TRUTH_CR,
                        help='true rear axle cornering stiffness [N/rad] (default 84000)')
    parser.add_argument('--tol', type=float, default=0.10,
                        help='settling band of the estimates, fraction of the truth (0.10)')
    parser.add_argument('--A', type=float, default=None, dest='A_deg', metavar='DEG',
                        help='FMVSS 126 A [deg] (default: from slowly-increasing-steer bags)')
    parser.add_argument('--gvwr', type=float, default=None, metavar='KG',
                        help='GVWR for the S5.2.3 threshold (default: the stored mass)')
    args = parser.parse_args(argv)
    bad = [b for b in args.bags if not b.exists()]
    if bad:
        print(f"vsc_report: no such bag: {', '.join(map(str, bad))}", file=sys.stderr)
        return 2
    paper_runs: list[RunSignals] = []
    fmvss_runs: list[RunSignals] = []
    for b in args.bags:
        fmvss = load_scenario(b).maneuver in FMVSS_MANEUVERS
        try:
            run = load_run(b, topics=FMVSS_TOPICS if fmvss else None)
        except Exception as err:  # noqa: BLE001 - say which bag cannot be read
            print(f'vsc_report: cannot read {b}: {err}', file=sys.stderr)
            return 2
        (fmvss_runs if fmvss else paper_runs).append(run)
    out = args.out
    out.mkdir(parents=True, exist_ok=True)
    sections = ['# VSC run report', '']
    if paper_runs:
        text, _figs = write_paper_report(paper_runs, out, truth_cf=args.truth_cf,
                                         truth_cr=args.truth_cr, tol=args.tol)
        sections.append(text)
        results = [paper_metrics(r, truth_cf=args.truth_cf, truth_cr=args.truth_cr,
                                 tol=args.tol) for r in paper_runs]
        print(paper_table(results, truth_cf=args.truth_cf, truth_cr=args.truth_cr))
        print()
    if fmvss_runs:
        results_f = evaluate_fmvss([], A_deg=args.A_deg, gvwr_kg=args.gvwr, runs=fmvss_runs)
        text = fmvss_section(results_f, out)
        (out / 'fmvss.md').write_text(text + '\n', encoding='utf-8')
        sections.append(text)
        print(fmvss_table(results_f))
        print()
    report = out / 'report.md'
    report.write_text('\n'.join(sections) + '\n', encoding='utf-8')
    print(f'vsc_report: wrote {report} and the figures beside it')
    return 0


if __name__ == '__main__':  # pragma: no cover
    sys.exit(main())
