"""``vsc_evaluate``: the main job (``make demo``). Reproduce the paper, run the FMVSS 126
test series, and report both from the recorded bags.

1. Paper reproduction: the paper's scenario (sedan, 80 km/h held, 80 deg steering-wheel
   step, 10 s, 1 kHz) uncontrolled, with the Lyapunov law at the paper's gains, at the tuned
   gains, and with the PI baseline.
2. FMVSS 126 (49 CFR 571.126), for each vehicle preset: the slowly increasing steer
   (80 km/h held, 13.5 deg/s, left and right, passive car) gives A, the steering-wheel
   angle of 0.3 g; then the sine-with-dwell series from 1.5 A in steps of 0.5 A up to the
   larger of 6.5 A and 270 deg, left and right, coasting from 80 km/h, for each controller
   (``none``, ``pi``, ``lyapunov`` tuned).
   The FMVSS runs use the production-ESC control period of 10 ms (the plant still
   integrates at 1 ms) so that the whole series finishes in minutes on two cores; at 2 ms
   the metrics of a sine with dwell at 180 deg agree to the third decimal.
3. ``vsc_report``'s functions read the bags (never the nodes' memory) and write
   ``report/report.md`` with the figures beside it; the summary tables are printed.

Independent runs go to parallel worker processes, each on a ROS domain of its own.
"""
from __future__ import annotations

import argparse
import datetime as dt
import importlib.util
import math
import os
import sys
import time
from pathlib import Path
from typing import Sequence

from vsc_bringup.argtypes import at_least
from vsc_bringup.dds import local_environment
from vsc_bringup.jobs import Job, JobResult, given_domain, run_jobs
from vsc_plant.sim import BACKENDS

CONTROLLERS = {'none': ['--controller', 'none'], 'pi': ['--controller', 'pi'],
               'lyapunov': ['--controller', 'lyapunov', '--gains', 'tuned']}
VEHICLES = ('sedan', 'oversteer')
FMVSS_PERIOD = '0.01'
SIS_AMPLITUDE_DEG = 90.0     # beyond the 0.375 g end of the regression window for both cars


def paper_jobs(duration: float) -> list[Job]:
    base = ['--scenario', 'paper_step', '--duration', str(duration)]
    return [Job('paper_none', base + ['--controller', 'none']),
            Job('paper_lyapunov_paper', base + ['--controller', 'lyapunov', '--gains', 'paper']),
            Job('paper_lyapunov_tuned', base + ['--controller', 'lyapunov', '--gains', 'tuned']),
            Job('paper_pi', base + ['--controller', 'pi'])]


def sis_jobs(vehicles: Sequence[str]) -> list[Job]:
    duration = 1.0 + SIS_AMPLITUDE_DEG / 13.5 + 0.5
    return [Job(f'sis_{v}_{side}', ['--scenario', 'slowly_increasing_steer', '--vehicle', v,
                                    '--amplitude-deg', str(sign * SIS_AMPLITUDE_DEG),
                                    '--duration', f'{duration:.2f}',
                                    '--control-period', FMVSS_PERIOD])
            for v in vehicles for side, sign in (('left', 1), ('right', -1))]


def swd_jobs(vehicle: str, amplitudes: Sequence[float], controllers: Sequence[str]) -> list[Job]:
    jobs = []
    for amp in amplitudes:
        for ctrl in controllers:
            for side, sign in (('left', 1), ('right', -1)):
                jobs.append(Job(
                    f'swd_{vehicle}_{ctrl}_{side}_{amp:05.1f}',
                    ['--scenario', 'sine_with_dwell', '--vehicle', vehicle,
                     *CONTROLLERS[ctrl], '--amplitude-deg', f'{sign * amp:.1f}',
                     '--duration', '5.0', '--control-period', FMVSS_PERIOD],
                    meta={'vehicle': vehicle, 'controller': ctrl, 'amplitude': amp}))
    return jobs


def default_backend() -> str:
    """numba if it can be imported (the same results, faster), else python."""
    return 'numba' if importlib.util.find_spec('numba') is not None else 'python'


def _on_backend(jobs: Sequence[Job], backend: str) -> list[Job]:
    return [Job(j.name, [*j.argv, '--backend', backend], j.meta) for j in jobs]


def _load_one(bag: Path):
    from vsc_bringup.signals import FMVSS_TOPICS, load_run
    return load_run(bag, topics=FMVSS_TOPICS)


def _load_parallel(bags: Sequence[Path], workers: int) -> list:
    """The FMVSS signals of many bags, decoded in ``workers`` processes (decoding dominates)."""
    import multiprocessing
    from concurrent.futures import ProcessPoolExecutor
    if workers <= 1 or len(bags) < 4:
        return [_load_one(b) for b in bags]
    with ProcessPoolExecutor(workers, mp_context=multiprocessing.get_context('spawn')) as pool:
        return list(pool.map(_load_one, bags, chunksize=8))


def _excerpt(text: str, start: str, end: str) -> str:
    """The part of a Markdown section from the heading ``start`` up to ``end`` (for stdout)."""
    i = text.find(start)
    if i < 0:
        return ''
    j = text.find(end, i)
    return text[i:j if j >= 0 else None].strip()


def _progress(result: JobResult, done: int, total: int) -> None:
    mark = 'ok ' if result.ok else 'FAILED'
    print(f'  [{done:3d}/{total}] {mark} {result.job.name} ({result.wall_s:.1f} s)',
          file=sys.stderr, flush=True)


def evaluate(out: Path, *, workers: int = 2, vehicles: Sequence[str] = VEHICLES,
             controllers: Sequence[str] = tuple(CONTROLLERS), paper_duration: float = 10.0,
             amplitude_stride: int = 1, paper: bool = True, fmvss: bool = True,
             backend: str | None = None) -> int:
    """Run and report everything; returns the number of failed runs.

    ``backend``: the plant's RK4 step (``vsc_run --backend``); by default numba where it is
    installed, else python. numba gives the Python reference's results bit for bit
    (test/plant/test_compiled.py) in a fraction of the time, which matters at the FMVSS
    runs' 10 ms control period (ten plant steps per period).
    """
    backend = backend or default_backend()
    from vsc_bringup import metrics as mt
    from vsc_bringup.report import (evaluate_fmvss, fmvss_section, load_run, paper_metrics,
                                    paper_table, write_paper_report)

    bags = out / 'bags'
    report_dir = out / 'report'
    failed: list[JobResult] = []
    t0 = time.monotonic()
    first = (paper_jobs(paper_duration) if paper else []) + (sis_jobs(vehicles) if fmvss else [])
    print(f'vsc_evaluate: {len(first)} runs (paper scenario, slowly increasing steer) '
          f'on {workers} workers, plant backend {backend}', file=sys.stderr)
    results = run_jobs(_on_backend(first, backend), bags, workers=workers, on_done=_progress)
    failed += [r for r in results if not r.ok]
    sections = ['# VSC evaluation', '',
                f'Made by `vsc_evaluate` on {dt.datetime.now().isoformat(timespec="seconds")}; '
                f'bags in `{bags}`.', '']
    tables = []
    if paper:
        runs = [load_run(r.bag) for r in results if r.job.name.startswith('paper_') and r.ok]
        section, _ = write_paper_report(runs, report_dir)
        sections.append(section)
        tables.append(paper_table([paper_metrics(r) for r in runs]))
    if fmvss:
        sis_bags = [r.bag for r in results if r.job.name.startswith('sis_') and r.ok]
        sis = [x for x in evaluate_fmvss(sis_bags) if x.sis is not None]
        swd: list[Job] = []
        for v in vehicles:
            values = [x.sis.A_deg for x in sis if x.vehicle == v and math.isfinite(x.sis.A_deg)]
            if len(values) < 2:
                print(f'vsc_evaluate: no A for {v} (slowly increasing steer failed)',
                      file=sys.stderr)
                continue
            A = mt.characteristic_A(values)
            amplitudes = mt.swd_amplitudes(A)[::amplitude_stride]
            print(f'vsc_evaluate: {v}: A = {A:.1f} deg, {len(amplitudes)} amplitudes '
                  f'{amplitudes[0]:.1f} ... {amplitudes[-1]:.1f} deg', file=sys.stderr)
            swd += swd_jobs(v, amplitudes, controllers)
        print(f'vsc_evaluate: {len(swd)} sine-with-dwell runs on {workers} workers',
              file=sys.stderr)
        swd_results = run_jobs(_on_backend(swd, backend), bags, workers=workers,
                               on_done=_progress)
        failed += [r for r in swd_results if not r.ok]
        t_read = time.monotonic()
        loaded = _load_parallel(sis_bags + [r.bag for r in swd_results if r.ok], workers)
        # A from the slowly-increasing-steer bags among them: the same values as above (the
        # same bags and function), and the report names where A came from
        fm = evaluate_fmvss([], runs=loaded)
        print(f'vsc_evaluate: {len(loaded)} bags read and evaluated in '
              f'{time.monotonic() - t_read:.0f} s', file=sys.stderr)
        section = fmvss_section(fm, report_dir)
        sections.append(section)
        tables.append(_excerpt(section, '### Slowly increasing steer', '### Sine with dwell'))
        tables.append(_excerpt(section, '### Verdict', 'Processing (S7.11)'))
    wall = time.monotonic() - t0
    sections.append(f'Wall time of the evaluation: {wall:.0f} s on {workers} workers; '
                    f'{len(failed)} failed runs.')
    report_dir.mkdir(parents=True, exist_ok=True)
    (report_dir / 'report.md').write_text('\n'.join(sections) + '\n', encoding='utf-8')
    for t in tables:
        print(t)
        print()
    for r in failed:
        print(f'FAILED run {r.job.name}: {r.summary}', file=sys.stderr)
    print(f'bags:   {bags}\nreport: {report_dir / "report.md"} (figures beside it)\n'
          f'wall time {wall:.0f} s, {len(failed)} failed runs')
    return len(failed)


def main(argv: Sequence[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog='vsc_evaluate', description=__doc__.split('\n\n')[0])
    ap.add_argument('--out', type=Path, help='output folder (default: bags/runs/evaluation_<time>)')
    ap.add_argument('--workers', type=at_least(1, int),
                    default=max(1, min(os.cpu_count() or 1, 8)))
    ap.add_argument('--vehicles', nargs='+', choices=VEHICLES, default=list(VEHICLES))
    ap.add_argument('--controllers', nargs='+', choices=list(CONTROLLERS),
                    default=list(CONTROLLERS))
    ap.add_argument('--paper-duration', type=at_least(0.0, strict=True), default=10.0,
                    help='simulated time of the paper scenario runs [s] (> 0)')
    ap.add_argument('--amplitude-stride', type=at_least(1, int), default=1,
                    help='run every n-th amplitude of the series only (quick looks)')
    ap.add_argument('--no-paper', action='store_true')
    ap.add_argument('--no-fmvss', action='store_true')
    ap.add_argument('--backend', choices=BACKENDS,
                    help='plant RK4 step of every run (the same results; default: numba '
                         'where installed, it is faster)')
    args = ap.parse_args(argv)
    local_environment(os.environ)
    stamp = dt.datetime.now().strftime('%Y%m%d-%H%M%S')
    out = args.out or Path('bags') / 'runs' / f'evaluation_{stamp}'
    try:
        given_domain(args.workers)      # checked now, before anything runs
    except ValueError as err:
        print(f'vsc_evaluate: {err}', file=sys.stderr)
        return 2
    _exit_on_signals()
    failed = evaluate(out, workers=args.workers, vehicles=args.vehicles,
                      controllers=args.controllers, paper_duration=args.paper_duration,
                      amplitude_stride=args.amplitude_stride, paper=not args.no_paper,
                      fmvss=not args.no_fmvss, backend=args.backend)
    return 0 if failed == 0 else 1


def _exit_on_signals() -> None:
    """SIGTERM and SIGHUP end the evaluation as Ctrl-C does, through its clean-up (the
    workers stopped, their bags closed): by default Python dies at once and leaves the
    workers running, writing bags."""
    import signal

    signals = [s for s in (signal.SIGTERM, getattr(signal, 'SIGHUP', None)) if s is not None]

    def leave(signum, frame) -> None:  # noqa: ANN001
        for sig in (*signals, signal.SIGINT):   # once: the clean-up itself is not cut short
            signal.signal(sig, signal.SIG_IGN)
        raise SystemExit(128 + signum)
    for sig in signals:
        signal.signal(sig, leave)


if __name__ == '__main__':
    raise SystemExit(main())
