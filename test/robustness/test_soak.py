"""A short soak (the fault injector of ``make soak``): the loop survives hostile messages on
its own topics, every fault is caught where it lands, and nothing non-finite is integrated."""
from __future__ import annotations

import pytest

from vsc_bringup.soak import soak

pytestmark = pytest.mark.ros


def test_short_soak_with_faults_passes(tmp_path, domain_id, capfd):
    assert soak(3.0, 0.05, seed=7, bag=tmp_path / 'bag', domain_id=domain_id,
                loss_rate=0.002) == 0
    out = capfd.readouterr().out
    assert 'soak: PASS' in out
    injected = int(out.split('(total ')[1].split(')')[0])
    assert injected > 50
    lost = int(out.split('lost in transit:')[1].split('(total ')[1].split(',')[0])
    assert lost > 10
    # a lost or late message in lockstep costs a counted miss, not the run
    misses = int(out.split('plant: missed lockstep answers ')[1].split(',')[0])
    assert 0 < misses <= lost
