"""Domain ids claimed by lock files (vsc_bringup.domains): no two runs of the project share one.

Each test points the lock directory at its own tmp_path, so it neither sees nor disturbs the
claims of the suite it runs in.
"""
from __future__ import annotations

import subprocess
import sys

import pytest

from vsc_bringup import domains, jobs

HOLD = '''
import fcntl, sys, time
f = open(sys.argv[1], 'w')
fcntl.flock(f, fcntl.LOCK_EX)
print('held', flush=True)
time.sleep(60)
'''


@pytest.fixture
def lock_dir(tmp_path, monkeypatch):
    monkeypatch.setattr(domains, 'LOCK_DIR', tmp_path)
    return tmp_path


def test_claims_are_distinct_while_held_and_free_again_once_released(lock_dir):
    a = domains.claim(start=7)
    b = domains.claim(start=7)
    assert (a.id, b.id) == (7, 8)
    a.release()
    with domains.claim(start=7) as c:
        assert c.id == 7
    assert domains.claim(start=7).id == 7          # released by the with block


def test_an_id_another_process_holds_is_skipped_until_that_process_dies(lock_dir):
    holder = subprocess.Popen([sys.executable, '-c', HOLD, str(lock_dir / '42.lock')],
                              stdout=subprocess.PIPE, text=True)
    try:
        assert holder.stdout.readline().strip() == 'held'
        with domains.claim(start=42) as d:
            assert d.id == 43
        holder.kill()                              # the kernel drops a dead process's lock
        holder.wait(timeout=10)
        with domains.claim(start=42) as d:
            assert d.id == 42
    finally:
        holder.kill()
        holder.wait(timeout=10)


def test_claims_wrap_and_say_so_when_every_id_is_taken(lock_dir, monkeypatch):
    monkeypatch.setattr(domains, 'FIRST', 5)
    monkeypatch.setattr(domains, 'LAST', 7)
    held = [domains.claim(start=7) for _ in range(3)]
    assert [d.id for d in held] == [7, 5, 6]       # from 7 on, wrapping after LAST to FIRST
    with pytest.raises(RuntimeError, match=r'no free ROS domain id in 5\.\.7'):
        domains.claim()
    held[1].release()
    assert domains.claim().id == 5


def test_own_domain_id_keeps_a_given_one_and_else_claims_one_for_the_process(lock_dir):
    assert domains.own_domain_id({'ROS_DOMAIN_ID': '17'}) == 17
    assert list(lock_dir.iterdir()) == []           # a given id is not claimed
    env: dict[str, str] = {}
    got = domains.own_domain_id(env)
    assert env['ROS_DOMAIN_ID'] == str(got) and domains.FIRST <= got <= domains.LAST
    with domains.claim(start=got) as other:         # held for the process: the next is another
        assert other.id != got


def test_evaluation_workers_claim_their_domains_unless_one_is_given(lock_dir, monkeypatch):
    monkeypatch.delenv('ROS_DOMAIN_ID', raising=False)
    ids, claims = jobs.worker_domains(3)
    assert len(set(ids)) == 3 and [c.id for c in claims] == ids
    again, more = jobs.worker_domains(3)
    assert not set(again) & set(ids)                # held: a second evaluation gets others
    for c in claims + more:
        c.release()
    monkeypatch.setenv('ROS_DOMAIN_ID', '177')
    assert jobs.worker_domains(3) == ([177, 178, 179], [])  # as given, not moved into 1..100
    monkeypatch.setenv('ROS_DOMAIN_ID', '231')
    with pytest.raises(ValueError, match='ids 231-233 outside 0-232'):
        jobs.worker_domains(3)
    monkeypatch.setenv('ROS_DOMAIN_ID', 'x')
    with pytest.raises(ValueError, match="'x' is not a ROS domain id"):
        jobs.worker_domains(1)


def test_a_given_id_is_held_so_that_claims_skip_it(lock_dir):
    held = domains.hold(42, env={})
    assert held is not None and held.id == 42
    with domains.claim(start=42) as other:          # a test or benchmark keeps off it
        assert other.id == 43
    assert domains.hold(42, env={}).id == 42        # this process holds it: held for it
    held.release()
    with domains.claim(start=42) as d:
        assert d.id == 42


def test_a_given_id_held_by_another_run_or_named_by_the_parent(lock_dir):
    holder = subprocess.Popen([sys.executable, '-c', HOLD, str(lock_dir / '42.lock')],
                              stdout=subprocess.PIPE, text=True)
    try:
        assert holder.stdout.readline().strip() == 'held'
        assert domains.hold(42, env={}) is None                     # another run's
        # the parent that holds it for its children says so: no lock taken, none refused
        for_child = domains.hold(42, env={domains.CLAIMED_ENV: '42'})
        assert for_child is not None and for_child.id == 42
        for_child.release()
        assert domains.hold(42, env={}) is None                     # still the holder's
    finally:
        holder.kill()
        holder.wait(timeout=10)


def test_vsc_run_says_when_its_domain_is_another_runs(lock_dir, capsys, monkeypatch):
    from vsc_bringup import run
    monkeypatch.delenv(domains.CLAIMED_ENV, raising=False)
    holder = subprocess.Popen([sys.executable, '-c', HOLD, str(lock_dir / '42.lock')],
                              stdout=subprocess.PIPE, text=True)
    try:
        assert holder.stdout.readline().strip() == 'held'
        assert run._hold_domain(42) is None
        assert 'ROS domain 42 is in use by another run' in capsys.readouterr().err
        monkeypatch.setenv('ROS_DOMAIN_ID', '43')                   # from the environment
        claim = run._hold_domain(None)
        assert claim.id == 43 and capsys.readouterr().err == ''
        claim.release()
        monkeypatch.setenv('ROS_DOMAIN_ID', '0')                    # DDS's default: no lock
        assert run._hold_domain(None) is None and list(lock_dir.glob('0.lock')) == []
    finally:
        holder.kill()
        holder.wait(timeout=10)
