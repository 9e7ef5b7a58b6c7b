"""Run many ``vsc_run`` scenarios in parallel worker processes, each on a ROS domain of its own.

Independent runs share nothing but the machine: each worker has its own ``ROS_DOMAIN_ID``
(claimed, :mod:`vsc_bringup.domains`, unless you set one) and DDS stays on loopback, so
parallel runs never see each other's topics, nor those of tests or benchmarks beside them.
A worker is one Python process that runs its share of the jobs one after the other in-process
(:func:`vsc_bringup.run.run_scenario`, a fresh rclpy context per run), which saves the
start-up of a process per run. Used by the evaluation job (``vsc_evaluate``).

Worker entry point: ``python -m vsc_bringup.jobs BATCH.json`` (written by :func:`run_jobs`).
"""
from __future__ import annotations

import json
import os
import subprocess
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable, Sequence

from vsc_bringup import domains
from vsc_bringup.dds import local_environment


@dataclass
class Job:
    """One ``vsc_run`` invocation: ``argv`` without ``--bag``, ``--domain-id``, ``--progress``."""

    name: str
    argv: list[str]
    meta: dict = field(default_factory=dict)


@dataclass
class JobResult:
    job: Job
    bag: Path
    ok: bool
    wall_s: float
    summary: str = ''


def given_domain(workers: int) -> int | None:
    """The first worker's domain id if ``ROS_DOMAIN_ID`` is set (the workers take it and the
    ids after it, as given: moved into 1..100 they would share the ids tests claim), else
    None; ValueError naming the variable if it leaves no room for ``workers`` ids."""
    given = os.environ.get('ROS_DOMAIN_ID', '').strip()
    if not given:
        return None
    try:
        return domains.parse_id(given, workers)
    except ValueError as err:
        raise ValueError(f'ROS_DOMAIN_ID for {workers} workers: {err}') from None


def worker_domains(workers: int) -> tuple[list[int], list[domains.Domain]]:
    """Domain ids for ``workers`` workers, and the claims that hold them (release them when
    the workers are done). With ``ROS_DOMAIN_ID`` set: that id and the ones after it, as
    given (not claimed); else ids claimed from :mod:`vsc_bringup.domains`, which no other
    run of this project on the machine uses."""
    base = given_domain(workers)
    if base is not None:
        return list(range(base, base + workers)), []
    claims = []
    try:
        for _ in range(workers):
            claims.append(domains.claim())
    except RuntimeError:
        for c in claims:
            c.release()
        raise
    return [c.id for c in claims], claims


def run_jobs(jobs: Sequence[Job], bag_root: Path, *, workers: int = 2,
             on_done: Callable[[JobResult, int, int], None] | None = None,
             timeout_s: float = 3600.0) -> list[JobResult]:
    """Run every job on ``workers`` worker processes; results in the order of ``jobs``.

    Jobs are dealt out round-robin (neighbouring jobs, e.g. the same amplitude in both
    directions, cost about the same). A job whose run fails is reported, not retried.
    """
    bag_root.mkdir(parents=True, exist_ok=True)
    env = local_environment(dict(os.environ, ROS_AUTOMATIC_DISCOVERY_RANGE='LOCALHOST'))
    ids, claims = worker_domains(workers)
    try:
        return _run_workers(jobs, bag_root, ids, env, bool(claims), on_done, timeout_s)
    finally:
        for c in claims:
            c.release()


def _run_workers(jobs: Sequence[Job], bag_root: Path, ids: list[int], env: dict[str, str],
                 claimed: bool, on_done: Callable[[JobResult, int, int], None] | None,
                 timeout_s: float) -> list[JobResult]:
    workers = len(ids)
    procs = []
    for w, domain in enumerate(ids):
        share = [(i, j) for i, j in enumerate(jobs) if i % workers == w]
        if not share:
            continue
        batch = bag_root / f'.batch_{w}.json'
        batch.write_text(json.dumps({'domain': domain, 'jobs': [
            {'index': i, 'name': j.name, 'argv': j.argv, 'bag': str(bag_root / j.name)}
            for i, j in share]}))
        log = open(bag_root / f'.worker_{w}.log', 'w', encoding='utf-8')  # noqa: SIM115
        procs.append((subprocess.Popen(
            [sys.executable, '-m', 'vsc_bringup.jobs', str(batch)], stdout=subprocess.PIPE,
            stderr=log, text=True, env=dict(env, ROS_DOMAIN_ID=str(domain),
                                            **({domains.CLAIMED_ENV: str(domain)}
                                               if claimed else {}))), log))
    results: dict[int, JobResult] = {}
    deadline = time.monotonic() + timeout_s
    # read the workers' result lines as they come (one JSON object per finished job)
    import selectors
    sel = selectors.DefaultSelector()
    for proc, _ in procs:
        sel.register(proc.stdout, selectors.EVENT_READ)
    open_streams = len(procs)
    finished = False
    try:
        while open_streams and time.monotonic() < deadline:
            for key, _ in sel.select(timeout=1.0):
                line = key.fileobj.readline()
                if not line:
                    sel.unregister(key.fileobj)
                    open_streams -= 1
                    continue
                data = json.loads(line)
                job = jobs[data['index']]
                result = JobResult(job, Path(data['bag']), data['ok'], data['wall_s'],
                                   data.get('summary', ''))
                results[data['index']] = result
                if on_done is not None:
                    on_done(result, len(results), len(jobs))
        finished = not open_streams
    finally:                # also on an interrupt or a signal: no worker outlives the batch
        _end_workers(procs, exiting=finished)
    for i, job in enumerate(jobs):
        if i not in results:
            results[i] = JobResult(job, bag_root / job.name, False, 0.0, 'worker died or timed out')
    return [results[i] for i in range(len(jobs))]


def _end_workers(procs: list, exiting: bool) -> None:
    """Wait for the workers (``exiting``: they closed their output, their batch is done);
    stop those still running (past the deadline, or the parent interrupted) with SIGTERM,
    which ends a worker's run as a signal ends ``vsc_run`` (its bag closed) and then its
    batch; SIGKILL after 15 s."""
    for proc, _ in procs:
        if exiting:
            try:
                proc.wait(timeout=10)
            except subprocess.TimeoutExpired:
                pass
        if proc.poll() is None:
            proc.terminate()
    for proc, log in procs:
        try:
            proc.wait(timeout=15)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait()
        log.close()


def _worker(batch_file: str) -> int:
    from vsc_bringup.run import run_scenario
    batch = json.loads(Path(batch_file).read_text())
    for item in batch['jobs']:
        start = time.monotonic()
        try:
            # workers run side by side: never pinned to one CPU unless a job says so
            result = run_scenario(['--cpu', 'none', *item['argv'], '--bag', item['bag'],
                                   '--progress', '0', '--domain-id', str(batch['domain'])])
            ok, summary = result.ok, result.summary().splitlines()[0]
            stopped = result.stopped
        except Exception as err:  # noqa: BLE001 - report, go on with the next job
            ok, summary, stopped = False, f'{type(err).__name__}: {err}', False
        print(json.dumps({'index': item['index'], 'bag': item['bag'], 'ok': ok,
                          'wall_s': time.monotonic() - start, 'summary': summary}), flush=True)
        if stopped:             # a signal ended the run: it ends the batch too
            return 1
    return 0


if __name__ == '__main__':
    raise SystemExit(_worker(sys.argv[1]))
