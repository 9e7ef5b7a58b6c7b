"""Shared fixtures: every rclpy context a test makes is private and on a domain of its own.

DDS discovery stays on loopback (``ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST``, set here for
this process and every child), with the bring-up tools' Fast DDS profile
(:func:`vsc_bringup.dds.local_environment`). Domain ids are drawn from this process's id and a
counter, so parallel test runs (and parallel tests inside one run) never see each other's
topics.
"""
from __future__ import annotations

import itertools
import os
from pathlib import Path

import pytest

from vsc_bringup import domains
from vsc_bringup.dds import local_environment

os.environ['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'
local_environment(os.environ)       # and Fast DDS's quick announcements (vsc_bringup.dds)

# A domain in use is locked (vsc_bringup.domains), so that two test runs at once, or a test run
# beside a demo or a benchmark, never share one; the lock goes with the test (or the process).
# Each claim starts after the last one, so a test does not reuse the id its predecessor
# released a moment ago (a child process of that test may still be going).
_start = itertools.count(os.getpid() % 100)
_held: list[domains.Domain] = []


def _claim() -> domains.Domain:
    return domains.claim(domains.FIRST + next(_start))     # claim() wraps it into its ids


def next_domain_id() -> int:
    """A domain id of its own, locked until this process ends (for module fixtures)."""
    domain = _claim()
    _held.append(domain)
    return domain.id


@pytest.fixture
def domain_id():
    """A domain id of its own for one test, released afterwards."""
    with _claim() as domain:
        yield domain.id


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
    env['ROS_DOMAIN_ID'] = env[domains.CLAIMED_ENV] = str(domain_id)   # held for them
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
