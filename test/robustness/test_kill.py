"""A node killed mid-run (SIGKILL) in ``--processes`` mode, restarted by hand, rejoins.

One realtime run (10 ms control period, 20 s): the controller is killed and restarted with
the command ``vsc_run`` prints, then the allocator. The bag must show every plant state but
those of the ticks the plant reports dropped, the brakes released while the controller is
away (allocator watchdog) and
while the allocator is away (plant ``brake_timeout``), and both streams back afterwards.
"""
from __future__ import annotations

import os
import re
import shlex
import signal
import subprocess
import sys
import threading
import time

import pytest

from vsc_bringup.bag.reader import read_with_mcap
from vsc_plant import interface as itf

pytestmark = pytest.mark.ros

PERIOD = 0.01
DURATION = 20.0
WATCHDOG = 0.05        # allocator watchdog_timeout and plant brake_timeout (defaults)
TRIP = 1.5 * WATCHDOG  # the allocator checks its watchdog every half timeout (node clock):
                       # it trips up to 1.5 timeouts after the last wrench
AWAY = 1.0             # s (wall) between a kill and the restart
MIN_AWAY = 0.5 * AWAY  # s (sim) that such an outage lasts at least (see the real-time test)


class Lines:
    """Collect a child's output lines (one pipe) in a thread; wait for a pattern."""

    def __init__(self, stream) -> None:
        self.lines: list[str] = []
        self._thread = threading.Thread(target=self._read, args=(stream,), daemon=True)
        self._thread.start()

    def _read(self, stream) -> None:
        for line in stream:
            self.lines.append(line.rstrip('\n'))

    def text(self, timeout: float = 10.0) -> str:
        """Everything the pipe gave, once it has closed (the child has ended)."""
        self._thread.join(timeout)
        return '\n'.join(self.lines)

    def wait(self, needle: str, timeout: float = 60.0, after: int = -1) -> int:
        """Index of the first line after line ``after`` that contains ``needle``."""
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            for i, line in enumerate(self.lines[after + 1:], start=after + 1):
                if needle in line:
                    return i
            time.sleep(0.02)
        raise AssertionError(f'{needle!r} not seen; stderr:\n' + '\n'.join(self.lines[-40:]))


def _stamp(msg) -> float:
    return msg.header.stamp.sec + 1e-9 * msg.header.stamp.nanosec


def _gaps(stamps: list[float], longer_than: float) -> list[tuple[float, float]]:
    return [(a, b) for a, b in zip(stamps, stamps[1:]) if b - a > longer_than]


def _wait_states(lines: Lines, n: float) -> None:
    """Until vsc_run's progress line counts ``n`` recorded states."""
    i = lines.wait('states recorded')
    while int(lines.lines[i].split()[0]) < n:
        i = lines.wait('states recorded', after=i)


def _ended(proc: subprocess.Popen, stdout: Lines, timeout: float) -> str:
    """Wait for vsc_run to end; its standard output. Not ``communicate()``: that reads the
    standard error too, the pipe the test's Lines thread reads (two readers of one pipe, and
    the file closed under the thread)."""
    proc.wait(timeout=timeout)
    return stdout.text()


def _stop(proc: subprocess.Popen, restarted: list[subprocess.Popen]) -> None:
    """End vsc_run (if still running) and the nodes restarted by hand."""
    if proc.poll() is None:
        proc.kill()
    for p in restarted:
        p.send_signal(signal.SIGINT)
    for p in restarted:
        try:
            p.wait(timeout=10)
        except subprocess.TimeoutExpired:
            p.kill()


def _wrenches(progress: str) -> int:
    """The wrench count of a vsc_run progress line."""
    return int(progress.split(' wrenches')[0].split()[-1])


def _kill_and_restart(name: str, lines: Lines, pid: int, env: dict[str, str],
                      away: float, back: str) -> subprocess.Popen:
    """SIGKILL, wait ``away`` seconds, restart with the printed command, wait for ``back``."""
    os.kill(pid, signal.SIGKILL)
    i = lines.wait(f'vsc_run: {name} exited (signal 9)', 10.0)
    command = lines.lines[lines.wait('ROS_DOMAIN_ID=', 10.0, after=i)].strip()  # printed by vsc_run
    words = shlex.split(command)
    child_env = dict(env)
    while '=' in words[0] and not words[0].startswith('-'):
        key, value = words.pop(0).split('=', 1)
        child_env[key] = value
    assert child_env['ROS_DOMAIN_ID'] == env['ROS_DOMAIN_ID']
    time.sleep(away)
    proc = subprocess.Popen(words, env=child_env, stdout=subprocess.DEVNULL,
                            stderr=subprocess.DEVNULL)
    lines.wait(back, 30.0, after=i)
    return proc


def test_killed_nodes_rejoin_and_the_bag_has_no_gap(tmp_path, ros_env):
    bag = tmp_path / 'killed'
    proc = subprocess.Popen(
        [sys.executable, '-m', 'vsc_bringup.run', '--processes', '--mode', 'realtime',
         '--control-period', str(PERIOD), '--duration', str(DURATION), '--bag', str(bag),
         '--progress', '0.5', '--domain-id', ros_env['ROS_DOMAIN_ID']],
        env=ros_env, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    lines, stdout = Lines(proc.stderr), Lines(proc.stdout)
    restarted: list[subprocess.Popen] = []
    try:
        pids = {}
        for name in ('controller', 'allocator', 'plant'):
            line = lines.lines[lines.wait(f'started {name} (pid')]
            pids[name] = int(line.split('(pid ')[1].rstrip(')'))
        _wait_states(lines, 1.5 / PERIOD)        # the loop runs
        restarted.append(_kill_and_restart('controller', lines, pids['controller'], ros_env,
                                           away=AWAY, back='[allocator]: wrench stream resumed'))
        time.sleep(1.0)
        restarted.append(_kill_and_restart('allocator', lines, pids['allocator'], ros_env,
                                           away=AWAY, back='[plant]: brake torque resumed'))
        out = _ended(proc, stdout, timeout=120)
    finally:
        _stop(proc, restarted)
    log = out + '\n'.join(lines.lines)
    assert proc.returncode == 1, log            # completed, but with nodes that died
    assert 'run completed' in out and 'bag closed' in out
    assert 'node controller exited during the run with status -9' in out
    assert 'node allocator exited during the run with status -9' in out

    msgs = read_with_mcap(bag)
    # The plant's topics: every state but those of the ticks its timer dropped when the
    # machine stalled (starting a process loads it): the plant integrated their periods and
    # published the newest, and says how many in its last line
    skipped, lost = map(int, re.search(r'(\d+) skipped ticks, (\d+) lost periods',
                                       log).groups())
    for topic in (itf.ODOM, itf.IMU, itf.JOINT_STATES):
        stamps = [_stamp(m) for _, m in msgs[topic]]
        assert len(stamps) == round(DURATION / PERIOD) + 1 - skipped + lost, topic
        assert stamps[-1] == pytest.approx(DURATION), topic
        missing = sum(round((b - a) / PERIOD) - 1 for a, b in zip(stamps, stamps[1:]))
        assert missing == skipped - lost, topic

    # Outages are measured in simulation time, which in real-time mode keeps to the wall
    # clock, and on a loaded machine falls behind it by the plant's lost periods (ticks more
    # than max_catch_up late): a node away for AWAY of wall time (and its start-up) shows as
    # at least MIN_AWAY of simulation time.
    # The controller's outage: one gap in the recorded wrench stream, and the stream back.
    wrench = [_stamp(m) for _, m in msgs[itf.WRENCH]]
    assert wrench[0] < 0.1, log
    (w0, w1), = _gaps(wrench, 0.5)
    assert w1 - w0 > MIN_AWAY and wrench[-1] > DURATION - 0.5
    # The brakes while the controller was away: from the allocator's watchdog on, every state
    # answered (the tripped allocator answers each with zero) and released, until the
    # restarted controller commands a brake again.
    brakes = {_stamp(m): list(m.effort) for _, m in msgs[itf.BRAKE_TORQUE]}
    states = [_stamp(m) for _, m in msgs[itf.ODOM]]
    after_trip = [t for t in states if t > w0 + TRIP + 2 * PERIOD]
    zeros = next((i for i, t in enumerate(after_trip) if brakes.get(t) != [0.0] * 4),
                 len(after_trip))
    assert zeros >= MIN_AWAY / PERIOD, (f'{zeros} states answered with zero', log[-3000:])
    back = after_trip[min(zeros, len(after_trip) - 1)]         # the controller acts again
    # The allocator's outage, after that: the only gap in the brake stream, and the stream back.
    (b0, b1), = _gaps(sorted(brakes), 0.5)
    assert b0 > back and b1 - b0 > MIN_AWAY and max(brakes) > DURATION - 0.5
    # Meanwhile the plant applied zero torque from its brake_timeout until the restart.
    names = list(msgs[itf.JOINT_STATES][0][1].name)
    wheels = [names.index(w) for w in itf.WHEELS]
    applied = [[m.effort[i] for i in wheels] for _, m in msgs[itf.JOINT_STATES]
               if _stamp(m) > b0 + WATCHDOG + 2 * PERIOD]
    released = next((i for i, a in enumerate(applied) if a != [0.0] * 4), len(applied))
    assert released >= MIN_AWAY / PERIOD, f'{released} states with zero torque applied'


def test_lockstep_loop_goes_on_without_its_controller_and_resumes(tmp_path, ros_env):
    """Lockstep, the default mode: with the controller killed, the plant waits
    ``lockstep_timeout`` per step until the allocator's watchdog trips (sim time), then the
    allocator answers every state with zero torque and the loop runs on; the restarted
    controller rejoins and lockstep answers resume."""
    bag = tmp_path / 'lockstep'
    proc = subprocess.Popen(
        [sys.executable, '-m', 'vsc_bringup.run', '--processes', '--control-period',
         str(PERIOD), '--duration', '0', '--bag', str(bag), '--progress', '0.5',
         '--domain-id', ros_env['ROS_DOMAIN_ID'], '--ros-args', '-p', 'lockstep_timeout:=0.02'],
        env=ros_env, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    lines, stdout = Lines(proc.stderr), Lines(proc.stdout)
    restarted: list[subprocess.Popen] = []
    try:
        pid = int(lines.lines[lines.wait('started controller (pid')].split('(pid ')[1].rstrip(')'))
        _wait_states(lines, 1.0 / PERIOD)
        restarted.append(_kill_and_restart('controller', lines, pid, ros_env, away=AWAY,
                                           back='[allocator]: wrench stream resumed'))
        # run on until the recorder has a second of the restarted controller's wrenches
        i = lines.wait('states recorded', after=len(lines.lines) - 1)
        first = _wrenches(lines.lines[i])
        while _wrenches(lines.lines[i]) < first + 1.0 / PERIOD:
            i = lines.wait('states recorded', after=i)
        proc.send_signal(signal.SIGINT)
        out = _ended(proc, stdout, timeout=60)
    finally:
        _stop(proc, restarted)
    log = out + '\n'.join(lines.lines)
    assert 'bag closed' in out, log
    msgs = read_with_mcap(bag)
    states = [_stamp(m) for _, m in msgs[itf.ODOM]]
    assert not _gaps(states, 1.5 * PERIOD), log                 # lockstep: every state
    wrench = [_stamp(m) for _, m in msgs[itf.WRENCH]]
    outages = _gaps(wrench, 0.5)
    assert outages, ('no gap of over 0.5 s in the wrench stamps', wrench[:3], len(wrench),
                     log[-6000:])
    w0 = outages[0][0]                           # the last wrench before the kill
    brakes = {_stamp(m): list(m.effort) for _, m in msgs[itf.BRAKE_TORQUE]}
    # While the controller is away, once the allocator's watchdog has tripped, every state
    # is answered (the plant does not wait), with zero torque until the restarted controller
    # commands a brake again.
    outage = [t for t in states if t > w0 + TRIP + 2 * PERIOD]
    other = next((i for i, t in enumerate(outage) if brakes.get(t) != [0.0] * 4), len(outage))
    # the controller was away for more than AWAY of wall time, the loop ran >= 1x real time
    assert other >= AWAY / PERIOD, (f'only {other} states answered with zero after the trip',
                                    log[-3000:])
    # After the restart the controller answers the states again: the last second before the
    # end has a wrench for every state.
    wrenched = set(wrench)
    last = [t for t in states if wrench[-1] - 1.0 < t <= wrench[-1]]
    assert wrench[-1] > w0 + AWAY + 1.0 and all(t in wrenched for t in last), log[-3000:]
