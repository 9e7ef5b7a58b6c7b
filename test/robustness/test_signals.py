"""A signal at any moment ends the bring-up tools with nothing left running: vsc_run in
--processes mode during its start-up (SIGTERM) and on a hang-up (SIGHUP), vsc_evaluate
(SIGTERM) with its workers. Before, Python's default handlers ended the tool at once and
left its node processes or workers running (a worker writing a bag of 9 MB/s)."""
from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from test_kill import Lines

pytestmark = pytest.mark.ros


def _gone(pids, timeout: float = 20.0) -> list[int]:
    """The pids among ``pids`` still running after ``timeout`` (zombies count as gone)."""
    deadline = time.monotonic() + timeout
    while True:
        alive = [p for p in pids if _running(p)]
        if not alive or time.monotonic() > deadline:
            return alive
        time.sleep(0.1)


def _running(pid: int) -> bool:
    try:
        state = Path(f'/proc/{pid}/stat').read_text().rsplit(')', 1)[1].split()[0]
    except (FileNotFoundError, ProcessLookupError):
        return False
    return state != 'Z'


def _pid(lines: Lines, name: str) -> int:
    line = lines.lines[lines.wait(f'started {name} (pid', 60.0)]
    return int(line.split('(pid')[1].split(')')[0].strip(' :'))


@pytest.mark.parametrize('sig, when', [('SIGTERM', 'start-up'), ('SIGHUP', 'running')])
def test_vsc_run_processes_leaves_no_node_behind(tmp_path, ros_env, sig, when):
    bag = tmp_path / 'bag'
    proc = subprocess.Popen(
        [sys.executable, '-m', 'vsc_bringup.run', '--processes', '--duration', '40',
         '--bag', str(bag), '--progress', '0.5', '--domain-id', ros_env['ROS_DOMAIN_ID']],
        env=ros_env, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    lines, stdout = Lines(proc.stderr), Lines(proc.stdout)
    try:
        pids = [_pid(lines, 'controller'), _pid(lines, 'allocator')]
        if when == 'running':
            pids.append(_pid(lines, 'plant'))
            lines.wait('states recorded', 60.0)
        proc.send_signal(getattr(signal, sig))
        proc.wait(timeout=60)
        assert _gone(pids) == [], '\n'.join(lines.lines[-30:])
        assert 'bag closed' in stdout.text(), '\n'.join(lines.lines[-30:])
    finally:
        if proc.poll() is None:
            proc.kill()


def _children(pid: int) -> list[int]:
    path = Path(f'/proc/{pid}/task/{pid}/children')
    return [int(p) for p in path.read_text().split()] if path.exists() else []


def test_vsc_evaluate_ends_its_workers_on_sigterm(tmp_path, ros_env):
    if not Path(f'/proc/{os.getpid()}/task/{os.getpid()}/children').exists():
        pytest.skip('no /proc/<pid>/task/<pid>/children on this kernel')
    out = tmp_path / 'evaluation'
    proc = subprocess.Popen(
        [sys.executable, '-m', 'vsc_bringup.evaluate', '--no-fmvss', '--paper-duration', '60',
         '--workers', '1', '--vehicles', 'sedan', '--controllers', 'none', '--out', str(out)],
        env=ros_env, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
    try:
        deadline = time.monotonic() + 60
        workers: list[int] = []
        while not workers and time.monotonic() < deadline:
            workers = _children(proc.pid)
            time.sleep(0.1)
        assert workers, 'no worker started'
        while not list(out.glob('bags/*/*.mcap')) and time.monotonic() < deadline:
            time.sleep(0.1)                         # a run is writing its bag
        family = workers + [c for w in workers for c in _children(w)]   # + bag writers
        proc.send_signal(signal.SIGTERM)
        proc.wait(timeout=60)
        assert _gone(family) == []
        bags = [p.parent for p in out.glob('bags/*/*.mcap')]
        assert bags and all((b / 'metadata.yaml').exists() for b in bags)    # closed
    finally:
        if proc.poll() is None:
            proc.kill()
