"""The benchmark suite (issue 7): ``make bench``. Never part of ``make test``.

Prints a table (figure, target, measured, pass/fail) and writes it as JSON to
``bench/results/<git commit>.json`` for comparison across commits. Every figure is measured
in this one run; ratios (loop against the messaging ceiling) cancel the machine's speed,
which on these shared 2-core machines varies by tens of percent from run to run. Timed
lockstep figures and the messaging ceilings are the best of three runs (noise only slows a
run); the instruction counts (bench/instructions.py) do not depend on the machine's load.
A loop's speed is simulated time over the wall time from its first state to its last
(``RunResult.real_time_factor``), so that starting three processes does not count as loop
time; the three-process run's whole wall time is reported beside it.

    .venv/bin/python bench/run_bench.py [--quick] [--realtime-seconds S] [--memory-seconds S]
                                        [--no-fmvss] [--no-instructions]
"""
from __future__ import annotations

import argparse
import json
import os
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))

from vsc_bringup.dds import local_environment  # noqa: E402
from vsc_bringup.domains import own_domain_id  # noqa: E402

local_environment(os.environ)
_DOMAIN_GIVEN = bool(os.environ.get('ROS_DOMAIN_ID', '').strip())
own_domain_id()       # ROS_DOMAIN_ID, else a domain claimed for this run (vsc_bringup.domains)


def _domain() -> int:
    return int(os.environ['ROS_DOMAIN_ID'])


def loop(tmp: Path, name: str, duration: float, *extra: str):
    from vsc_bringup.run import run_scenario
    bag = tmp / name
    result = run_scenario(['--scenario', 'paper_step', '--gains', 'tuned', '--duration',
                           str(duration), '--bag', str(bag), '--progress', '0',
                           '--domain-id', str(_domain()), *extra])
    size = sum(p.stat().st_size for p in bag.glob('*.mcap'))
    return result, size


def best_loop(tmp: Path, name: str, duration: float, *extra: str, repeats: int = 3):
    """The fastest of ``repeats`` lockstep runs (the machine's noise only ever slows a run,
    as for the plant step's best of five); returns it, its bag size and every run."""
    runs = [loop(tmp, f'{name}_{i}', duration, *extra) for i in range(repeats)]
    best, size = max(runs, key=lambda rs: rs[0].real_time_factor)
    return best, size, [r for r, _ in runs]


def _rss(pid: int) -> int:
    """Resident set size [bytes] of a process (Linux)."""
    with open(f'/proc/{pid}/status') as f:
        for line in f:
            if line.startswith('VmRSS:'):
                return int(line.split()[1]) * 1024
    return 0


def memory_growth(tmp: Path, seconds: float) -> tuple[int, int]:
    """RSS of a lockstep ``vsc_run`` (1 kHz, recording, until stopped) at one minute (or a
    tenth of the run, if shorter) and at the end of ``seconds`` of wall time."""
    import signal
    proc = subprocess.Popen([sys.executable, '-m', 'vsc_bringup.run', '--duration', '0',
                             '--bag', str(tmp / 'memory'), '--progress', '0',
                             '--domain-id', str(_domain())],
                            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    try:
        start = time.monotonic()
        mark = min(60.0, seconds / 10.0)
        time.sleep(mark)
        first = _rss(proc.pid)
        time.sleep(max(seconds - (time.monotonic() - start), 0.0))
        last = _rss(proc.pid)
    finally:
        proc.send_signal(signal.SIGINT)
        proc.wait(timeout=60)
        shutil.rmtree(tmp / 'memory', ignore_errors=True)
    return first, last


def plant_diagnostics(bag: Path) -> dict[str, str]:
    """The plant's counters in the last /diagnostics message of a bag."""
    from vsc_bringup.bag.reader import read_with_mcap
    last: dict[str, str] = {}
    for _, msg in read_with_mcap(bag).get('/diagnostics', []):
        for status in msg.status:
            if status.name.startswith('plant:'):
                last = {kv.key: kv.value for kv in status.values}
    return last


def percentile(values, q):
    values = sorted(values)
    if not values:
        return float('nan')
    return values[min(len(values) - 1, int(round(q / 100.0 * (len(values) - 1))))]


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    ap.add_argument('--quick', action='store_true', help='shorter runs (less accurate)')
    ap.add_argument('--realtime-seconds', type=float, default=60.0)
    ap.add_argument('--memory-seconds', type=float, default=600.0,
                    help='wall time of the lockstep run whose memory is watched (0: skip)')
    ap.add_argument('--no-fmvss', action='store_true', help='skip the FMVSS 126 series timing')
    ap.add_argument('--no-instructions', action='store_true',
                    help='skip the callgrind instruction counts (about 5 min)')
    args = ap.parse_args()
    scale = 0.3 if args.quick else 1.0
    rows: list[dict] = []

    def row(name, target, measured, unit, ok, note=''):
        rows.append({'figure': name, 'target': target, 'measured': measured, 'unit': unit,
                     'pass': ok, 'note': note})
        verdict = {True: 'pass', False: 'FAIL', None: '-'}[ok]
        print(f'{name:58s} {target:>14s} {measured:>12.4g} {unit:8s} {verdict}', flush=True)

    print(f"{'figure':58s} {'target':>14s} {'measured':>12s} {'unit':8s} result")
    tmp = Path(tempfile.mkdtemp(prefix='vsc_bench_'))
    try:
        # 1. plant step
        from plant_step import measure
        us = measure('linear', 3000, 5)
        us_c = measure('combined', 3000, 5)
        row('1. plant RK4 step, 1 ms, linear Fx (paper model)', '<= 40', us, 'us', us <= 40.0)
        row('1. plant RK4 step, 1 ms, MF94 combined slip', '<= 40', us_c, 'us', us_c <= 40.0)
        us_all = measure('combined', 3000, 5, steer_terms=True)
        row('1. plant RK4 step, combined slip, roll and compliance steer on', '<= 40', us_all,
            'us', us_all <= 40.0, 'the presets have zero gains; bench/plant_step.STEER_TERMS')
        us_nb = measure('combined', 3000, 5, steer_terms=True, backend='numba')
        row('1. the same, backend numba (opt-in; the same bits)', '<= 40', us_nb, 'us',
            us_nb <= 40.0, 'vsc_plant.compiled; the default backend is python')
        from plant_numpy import compare
        numpy_ratio = compare(model='combined', steps=int(2000 * scale) or 200, repeats=5)
        row('1. same model with small numpy arrays / pure Python', 'info',
            numpy_ratio['ratio'], 'x', None, f"numpy {numpy_ratio['numpy_us']:.0f} us/step")

        # instruction counts: the figures that do not move with the machine's load
        import instructions
        if not args.no_instructions and instructions.available():
            for model, steer in (('linear', False), ('combined', False), ('combined', True)):
                row(f"1. instructions per plant step, python {model}{', steer on' if steer else ''}",
                    'info', instructions.plant(model, steer), 'instr', None,
                    'callgrind; bench/instructions.py')
            row('2. instructions per 1 kHz loop step (1 process, recording)', 'info',
                instructions.loop(_domain()), 'instr', None,
                'callgrind, the loop process only; bench/instructions.py')

        # 2. lockstep loop in one process, and the messaging ceiling in the same run
        from ceiling import ceiling_steps_per_s
        # best of three each, loops and ceilings alike (see best_loop)
        ceiling = max(ceiling_steps_per_s(int(3000 * scale), _domain(), transport='wire')
                      for _ in range(3))
        typed = max(ceiling_steps_per_s(int(3000 * scale), _domain(), transport='typed')
                    for _ in range(3))
        res, size, runs_1khz = best_loop(tmp, 'loop_1khz', 10.0 * scale)
        rt = res.real_time_factor
        row('2. messaging ceiling, same topics, as the nodes send them', 'info', ceiling,
            'steps/s', None, 'serialised publish, raw subscriptions (vsc_plant.wire)')
        row('2. messaging ceiling, same topics, typed messages', 'info', typed, 'steps/s', None,
            'what the nodes avoid')
        row('2. lockstep loop, 1 kHz, 1 process, recording', '>= 2', rt, 'x RT', rt >= 2.0)
        from vsc_bringup.affinity import allowed_cpus
        pin = str(max(allowed_cpus()))
        res_pin, _, _ = best_loop(tmp, 'loop_1khz_pinned', 10.0 * scale, '--cpu', pin)
        row('2. the same, the loop pinned to one CPU (--cpu N)', 'info',
            res_pin.real_time_factor, 'x RT', None, f'CPU {pin}, the bag writer off it')
        row('2. loop / messaging ceiling (same transport)', '>= 0.70', rt * 1000.0 / ceiling, '',
            rt * 1000.0 / ceiling >= 0.7)
        row('2. loop / typed messaging ceiling', 'info', rt * 1000.0 / typed, '', None)
        res10, _, _ = best_loop(tmp, 'loop_100hz', 20.0 * scale, '--control-period', '0.01')
        rt10 = res10.real_time_factor
        row('2. lockstep loop, 10 ms control period, 1 process', '>= 10', rt10, 'x RT', rt10 >= 10)
        res10n, _, _ = best_loop(tmp, 'loop_100hz_numba', 20.0 * scale, '--control-period',
                                 '0.01', '--backend', 'numba')
        rt10n = res10n.real_time_factor
        row('2. the same, backend numba', 'info', rt10n, 'x RT', None)

        # 5. recorder
        # in any of the three runs; /diagnostics (1 Hz) and /parameter_events (on a change)
        # are not published per step
        from vsc_plant import interface
        events = (interface.DIAGNOSTICS, interface.PARAMETER_EVENTS)
        lost = max(sum(1 for topic, n in r.counts.items()
                       if topic not in events and n != r.periods + 1)
                   for r in runs_1khz)
        row('5. recorder: topics with a lost message at 1 kHz', '0', lost, 'topics', lost == 0)
        row('5. bag bytes per simulated second (1 kHz, uncompressed)', 'info',
            size / res.sim_time, 'B/s', None)
        import recorder_saturation
        row('5. recorder intake at saturation (take, read stamp, hand to the writer)', 'info',
            recorder_saturation.intake(_domain()), 'msg/s', None,
            'bench/recorder_saturation.py; a 1 kHz loop needs 9,000')
        row('5. bag writer child at saturation (MCAP written, bag closed)', 'info',
            recorder_saturation.writer(), 'msg/s', None, 'bench/recorder_saturation.py')

        # 3. one process per node
        resp, _, _ = best_loop(tmp, 'loop_proc', 5.0 * scale, '--processes', '--control-period',
                               '0.002')
        rtp = resp.real_time_factor
        row('3. lockstep loop, 3 processes, 2 ms control period', '>= 1', rtp, 'x RT', rtp >= 1.0)
        row('3. the same over the whole run, starting the processes included', 'info',
            resp.sim_time / resp.wall_time, 'x RT', None, f'{resp.wall_time:.1f} s wall in all')

        # 4. real time at 1 kHz
        seconds = args.realtime_seconds * scale
        rr, _ = loop(tmp, 'realtime', seconds, '--mode', 'realtime')
        lat = [x * 1e3 for x in rr.latencies]
        p99 = percentile(lat, 99)
        row(f'4. realtime 1 kHz {seconds:.0f} s: states without answer in time', '0',
            rr.late_answers, 'steps', rr.late_answers == 0)
        # a late tick makes rcl's timer drop the ticks due meanwhile: the plant integrates
        # their periods but does not publish their states (max_catch_up), so these states are
        # lost to the controller; periods beyond max_catch_up are lost to the simulation too
        row('4. realtime 1 kHz: ticks dropped, their states not published', '0',
            rr.skipped_ticks, 'ticks', rr.skipped_ticks == 0)
        row('4. realtime 1 kHz: simulation time behind the wall clock at the end', '0',
            rr.lost_periods * 1e-3, 's', rr.lost_periods == 0,
            f'{rr.lost_periods} periods not integrated')
        row('4. realtime 1 kHz: loop latency p50', 'info', percentile(lat, 50), 'ms', None)
        row('4. realtime 1 kHz: loop latency p99', '< 1', p99, 'ms', p99 < 1.0)
        # the same 60 s with the stub nodes of the messaging ceiling on the same CPU: what this
        # machine and rclpy allow these topics in real time with no physics, control or bag
        from ceiling import realtime_ceiling
        from vsc_bringup import affinity
        rc = realtime_ceiling(seconds, _domain(),
                              affinity.choose(affinity.AUTO, realtime=True, processes=False))
        row('4. real-time messaging ceiling (the same topics, stubs): late answers', 'info',
            rc['late_answers'], 'steps', None, 'bench/ceiling.py, pinned as vsc_run pins')
        row('4. real-time messaging ceiling: ticks dropped', 'info', rc['dropped_ticks'],
            'ticks', None)
        row('4. real-time messaging ceiling: latency p99', 'info', rc['latency_p99_ms'], 'ms',
            None, f"p50 {rc['latency_p50_ms']:.2f} ms")
        # where a period goes (bench/realtime_budget.py), a shorter run of its own
        from realtime_budget import budget
        bud = budget(10.0 * scale, _domain())
        for name, what in (('tick', "the plant's tick (publishes the prepared state)"),
                           ('chain', 'tick end -> brake callback: DDS, controller, allocator'),
                           ('answer', 'brake callback: next period, its messages, recorder'),
                           ('busy', 'tick start -> end of its answer (> 1 ms: next tick late)')):
            q = bud[name]
            row(f'4. realtime period budget: {name}, p50', 'info', q['p50'], 'ms', None,
                f"{what}; p90 {q['p90']:.3f}, p99 {q['p99']:.3f} ms")
        parts = ', '.join(f"{n} {bud[n]['p50']:.3f}" for n in ('advance', 'state_messages', 'poll'))
        run_b = bud['run']
        that_run = (f"that run: {run_b['late_answers']} late answers, {run_b['dropped_ticks']} "
                    f"dropped ticks in {10.0 * scale:.0f} s")
        print(f"   the answer's parts, p50 [ms]: {parts}; {that_run}", flush=True)
        rows[-1]['note'] += f"; the answer's parts, p50 [ms]: {parts}; {that_run}"
        rn, _ = loop(tmp, 'realtime_numba', seconds, '--mode', 'realtime', '--backend', 'numba')
        lat_n = [x * 1e3 for x in rn.latencies]
        row('4. the same, backend numba: states without answer in time', 'info',
            rn.late_answers, 'steps', None,
            f'{rn.skipped_ticks} ticks dropped; p50 {percentile(lat_n, 50):.2f} ms')
        row('4. backend numba: loop latency p99', 'info', percentile(lat_n, 99), 'ms', None)
        # vsc_run pins a real-time run to one CPU (--cpu auto): the same unpinned
        ru, _ = loop(tmp, 'realtime_unpinned', seconds, '--mode', 'realtime', '--cpu', 'none')
        lat_u = [x * 1e3 for x in ru.latencies]
        row('4. the same unpinned (--cpu none): states without answer in time', 'info',
            ru.late_answers, 'steps', None)
        row('4. unpinned: ticks dropped', 'info', ru.skipped_ticks, 'ticks', None,
            f'{ru.lost_periods} periods not integrated')
        row('4. unpinned: loop latency p99', 'info', percentile(lat_u, 99), 'ms', None,
            f'p50 {percentile(lat_u, 50):.2f} ms')
        rp, _ = loop(tmp, 'realtime_proc', seconds, '--mode', 'realtime', '--processes')
        # the plant runs in its own process: its figures come from its last /diagnostics
        plant = plant_diagnostics(tmp / 'realtime_proc')
        row(f'4. realtime 1 kHz {seconds:.0f} s, 3 processes: states without answer in time',
            'info', float(plant.get('late_answers', 'nan')), 'steps', None)
        row('4. realtime 1 kHz, 3 processes: ticks dropped, their states not published', 'info',
            float(plant.get('skipped_ticks', 'nan')), 'ticks', None,
            f"{plant.get('lost_periods', '?')} periods not integrated")
        row('4. realtime 1 kHz, 3 processes: loop latency p99, last 1000 answers', 'info',
            float(plant.get('latency_p99_ms', 'nan')), 'ms', None,
            f"p50 {plant.get('latency_p50_ms', '?')} ms")

        # 6. the FMVSS 126 series of the evaluation
        if not args.no_fmvss:
            start = time.monotonic()
            # its two workers claim domains of their own, unless the user gave one
            env = dict(os.environ)
            if not _DOMAIN_GIVEN:
                del env['ROS_DOMAIN_ID'], env['VSC_DOMAIN_CLAIMED']
            subprocess.run([sys.executable, '-m', 'vsc_bringup.evaluate', '--no-paper',
                            '--out', str(tmp / 'fmvss')], check=True,
                           stdout=subprocess.DEVNULL, env=env)
            minutes = (time.monotonic() - start) / 60.0
            row('6. FMVSS 126 series (2 cars x 3 controllers, all runs)', '< 5', minutes,
                'min', minutes < 5.0, 'as make demo runs it: backend numba where installed')

        # 7. memory of a long lockstep run
        if args.memory_seconds > 0:
            first, last = memory_growth(tmp, args.memory_seconds * scale)
            growth = 100.0 * (last - first) / first
            row(f'7. resident memory growth after the first minute ({args.memory_seconds * scale:.0f} s run)',
                '< 5', growth, '%', growth < 5.0, f'{first / 2**20:.0f} -> {last / 2**20:.0f} MiB')
    finally:
        shutil.rmtree(tmp, ignore_errors=True)

    try:
        commit = subprocess.run(['git', 'rev-parse', '--short', 'HEAD'], capture_output=True,
                                text=True, cwd=HERE, check=True).stdout.strip()
    except (OSError, subprocess.CalledProcessError):
        commit = 'unknown'
    out = HERE / 'results' / f'{commit}.json'
    out.parent.mkdir(exist_ok=True)
    out.write_text(json.dumps({'commit': commit, 'time': time.strftime('%Y-%m-%dT%H:%M:%S'),
                               'quick': args.quick, 'rows': rows}, indent=2))
    print(f'written {out}')
    return 0


if __name__ == '__main__':
    raise SystemExit(main())
