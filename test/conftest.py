"""Shared fixtures: every rclpy context a test makes is private and on a domain of its own.

DDS discovery stays on loopback (``ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST``, set here for
this process and every child), with the bring-up tools' Fast DDS profile
(:func:`vsc_bringup.dds.local_environment`). Domain ids are drawn from this process's id and a
counter, so parallel test runs (and parallel tests inside one run) never see each other's
topics.
"""
from __future__ import annotations

import fcntl
import itertools
import os
import tempfile
from pathlib import Path

import pytest

from vsc_bringup.dds import local_environment

os.environ['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'
local_environment(os.environ)       # and Fast DDS's quick announcements (vsc_bringup.dds)

# Fast DDS maps domain d to UDP ports 7400 + 250 d + ...; ids up to 101 are safe on Linux.
# A domain in use is locked (flock on a file per id), so that two test runs at once, or a test
# run beside a demo, never share one; the lock goes with the test (or the process).
_LOCK_DIR = Path(tempfile.gettempdir()) / 'vsc_ros_domains'
_start = itertools.count(os.getpid() % 100)
_held: list = []


def _acquire_domain():
    _LOCK_DIR.mkdir(exist_ok=True)
    first = next(_start)
    for k in range(100):
        domain = 1 + (first + k) % 100
        f = open(_LOCK_DIR / f'{domain}.lock', 'w')  # noqa: SIM115 - held while in use
        try:
            fcntl.flock(f, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError:
            f.close()
            continue
        return domain, f
    raise RuntimeError('no free ROS domain id in 1..100')


def next_domain_id() -> int:
    """A domain id of its own, locked until this process ends (for module fixtures)."""
    domain, f = _acquire_domain()
    _held.append(f)
    return domain


@pytest.fixture
def domain_id():
    """A domain id of its own for one test, released afterwards."""
    domain, f = _acquire_domain()
    try:
        yield domain
    finally:
        f.close()


@pytest.fixture(scope='module')
def module_domain_id() -> int:
    """A domain id for module-scoped fixtures (e.g. one closed-loop run shared by tests)."""
    return next_domain_id()


@pytest.fixture
def ros_context(domain_id):
    """A private, initialised rclpy Context on its own domain; shut down afterwards."""
    rclpy = pytest.importorskip('rclpy')
    ctx = rclpy.context.Context()
    rclpy.init(context=ctx, domain_id=domain_id)
    try:
        yield ctx
    finally:
        rclpy.try_shutdown(context=ctx)


@pytest.fixture
def ros_env(domain_id):
    """Environment for a child process: loopback discovery and this test's domain."""
    env = dict(os.environ)
    env['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'
    env['ROS_DOMAIN_ID'] = str(domain_id)
    return env


@pytest.fixture
def bench_module():
    """Load a script of ``bench/`` as a module: ``bench_module('plant_numpy')``. The tests that
    hold a benchmark to the stack's own results and messages use it."""
    import importlib.util
    bench = Path(__file__).resolve().parents[1] / 'bench'

    def load(name: str):
        spec = importlib.util.spec_from_file_location(f'bench_{name}', bench / f'{name}.py')
        module = importlib.util.module_from_spec(spec)
        spec.loader.exec_module(module)
        return module
    return load
