"""vsc_run --cpu: which CPU a run's loop is pinned to, the pinning of every thread and its
undoing, the bag writer child placed off the loop's CPU, and the refusals."""
from __future__ import annotations

import os
import threading

import pytest

from vsc_bringup import affinity

linux = pytest.mark.skipif(not hasattr(os, 'sched_setaffinity'), reason='Linux only')
two_cpus = pytest.mark.skipif(len(affinity.allowed_cpus()) < 2, reason='needs two CPUs')


@linux
def test_auto_pins_a_one_process_real_time_run_to_the_highest_cpu_and_nothing_else():
    cpus = {0, 1, 3}
    assert affinity.choose('auto', realtime=True, processes=False, allowed=cpus) == 3
    assert affinity.choose('auto', realtime=False, processes=False, allowed=cpus) is None
    assert affinity.choose('auto', realtime=True, processes=True, allowed=cpus) is None
    assert affinity.choose('auto', realtime=True, processes=False, allowed={2}) is None
    assert affinity.choose('none', realtime=True, processes=False, allowed=cpus) is None
    assert affinity.choose(1, realtime=False, processes=False, allowed=cpus) == 1


@linux
@pytest.mark.parametrize('cpu, processes, why', [
    (2, False, 'not one this process may use'),
    (1, True, 'not to --processes'),
])
def test_a_cpu_number_is_refused_where_it_cannot_apply(cpu, processes, why):
    with pytest.raises(ValueError, match=why):
        affinity.choose(cpu, realtime=True, processes=processes, allowed={0, 1})


def test_where_threads_cannot_be_pinned_auto_pins_nothing_and_a_number_is_refused(monkeypatch):
    monkeypatch.delattr(os, 'sched_setaffinity', raising=False)
    assert affinity.choose('auto', realtime=True, processes=False, allowed={0, 1}) is None
    assert affinity.choose('none', realtime=True, processes=False, allowed={0, 1}) is None
    with pytest.raises(ValueError, match='cannot pin threads'):
        affinity.choose(1, realtime=True, processes=False, allowed={0, 1})


@pytest.mark.parametrize('text, value', [('auto', 'auto'), ('none', 'none'), ('3', 3)])
def test_parse(text, value):
    assert affinity.parse(text) == value


@pytest.mark.parametrize('text', ['-1', 'fast', ''])
def test_parse_refuses(text):
    with pytest.raises(ValueError):
        affinity.parse(text)


def _affinities() -> dict[int, set[int]]:
    out = {}
    for tid in os.listdir('/proc/self/task'):
        try:
            out[int(tid)] = set(os.sched_getaffinity(int(tid)))
        except ProcessLookupError:
            pass
    return out


@linux
@two_cpus
def test_pinned_moves_every_thread_and_restores_them():
    """A thread started before and one started inside both run on the CPU while pinned; after,
    every thread has the CPUs it had (the one started inside: the caller's)."""
    before_all = affinity.allowed_cpus()
    cpu = max(before_all)
    stop = threading.Event()
    early = threading.Thread(target=stop.wait)
    early.start()
    before = _affinities()
    late = None
    try:
        with affinity.pinned(cpu) as others:
            assert others == before_all - {cpu}
            late = threading.Thread(target=stop.wait)
            late.start()
            inside = _affinities()
            assert inside and all(cpus == {cpu} for cpus in inside.values()), inside
            assert late.native_id in inside and early.native_id in inside
        after = _affinities()
        for tid, cpus in before.items():
            assert after.get(tid, cpus) == cpus
        assert after[late.native_id] == before_all
    finally:
        stop.set()
        early.join()
        if late is not None:
            late.join()


@linux
@two_cpus
def test_a_refused_pinning_runs_unpinned_and_changes_nothing(monkeypatch, capsys):
    """The system refuses the second thread: the first one gets its CPUs back, the run is
    told nothing is pinned (None), and it says so."""
    stop = threading.Event()
    other = threading.Thread(target=stop.wait)
    other.start()
    try:
        before = _affinities()
        real, calls = os.sched_setaffinity, []

        def refusing(tid, cpus):
            calls.append(tid)
            if len(calls) == 2:
                raise OSError(22, 'Invalid argument')
            return real(tid, cpus)
        monkeypatch.setattr(os, 'sched_setaffinity', refusing)
        with affinity.pinned(max(affinity.allowed_cpus())) as others:
            assert others is None
            monkeypatch.setattr(os, 'sched_setaffinity', real)
            assert _affinities() == before
        assert 'running unpinned' in capsys.readouterr().err
        assert _affinities() == before
    finally:
        stop.set()
        other.join()


def test_pinned_none_changes_nothing():
    before = affinity.allowed_cpus()
    with affinity.pinned(None) as others:
        assert others is None and affinity.allowed_cpus() == before


@linux
@two_cpus
def test_the_bag_writer_child_runs_on_the_cpus_it_is_given(tmp_path):
    from vsc_bringup.bag.writer_process import BagWriterProcess
    cpu = min(affinity.allowed_cpus())
    with affinity.pinned(max(affinity.allowed_cpus())):      # as vsc_run's loop is
        writer = BagWriterProcess(tmp_path / 'bag', cpus={cpu})
        try:
            assert os.sched_getaffinity(writer._proc.pid) == {cpu}
        finally:
            writer.close()


@linux
@pytest.mark.parametrize('flags, message', [
    (['--cpu', '4096'], 'is not one this process may use'),
    (['--cpu', '0', '--processes'], 'not to --processes'),
])
def test_vsc_run_refuses_a_cpu_it_cannot_use_before_the_run(tmp_path, flags, message):
    from vsc_bringup.run import run_scenario
    from vsc_plant.paramspec import ParameterError
    with pytest.raises(ParameterError, match=message):
        run_scenario(['--duration', '0.1', '--bag', str(tmp_path / 'b'), *flags])
    assert not (tmp_path / 'b').exists()


@linux
@two_cpus
def test_a_real_time_run_is_pinned_while_it_runs_and_not_after(tmp_path, domain_id,
                                                              monkeypatch):
    """``--cpu auto`` in real time: while the run spins, every thread of the process is on the
    highest CPU and the bag writer child on the others; after it, on the CPUs they had."""
    pytest.importorskip('rclpy')
    from vsc_bringup import run
    from vsc_bringup.bag.writer_process import BagWriterProcess
    before = affinity.allowed_cpus()
    seen, writers, children = [], [], []
    spin, init = run.spin_until_done, BagWriterProcess.__init__

    def spying(*args, **kwargs):
        seen.append(_affinities())
        children.extend(set(os.sched_getaffinity(w._proc.pid)) for w in writers)
        return spin(*args, **kwargs)

    def recording(self, *args, **kwargs):
        init(self, *args, **kwargs)
        writers.append(self)
    monkeypatch.setattr(run, 'spin_until_done', spying)
    monkeypatch.setattr(BagWriterProcess, '__init__', recording)
    result = run.run_scenario(['--duration', '0.3', '--mode', 'realtime', '--progress', '0',
                               '--bag', str(tmp_path / 'b'), '--domain-id', str(domain_id)])
    assert result.ok, result.summary()
    assert seen and all(cpus == {max(before)} for cpus in seen[0].values()), seen
    assert len(seen[0]) > 3                     # DDS's threads too, not the caller alone
    assert children == [before - {max(before)}]  # the bag writer child off the loop's CPU
    assert affinity.allowed_cpus() == before
    assert all(cpus == before for cpus in _affinities().values())


def test_vsc_run_says_what_a_cpu_flag_must_be(capsys):
    pytest.importorskip('rclpy')
    from vsc_bringup.run import build_parser
    with pytest.raises(SystemExit) as end:
        build_parser().parse_args(['--cpu', 'fast'])
    assert end.value.code == 2
    assert "'fast' is not auto, none or a CPU number" in capsys.readouterr().err
