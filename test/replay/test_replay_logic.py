"""vsc_replay's logic without ROS: QoS mapping, bag loading, timing, type hashes, parameter
layering, signal extraction and the comparison of two sets of time series.

Expected values come from the inputs written here (hand-made profiles, series and bags),
never from running the code under test.
"""
from __future__ import annotations

import math
import os
import signal
from pathlib import Path
from types import SimpleNamespace

import pytest

from vsc_bringup.bag.writer import BagWriter
from vsc_bringup.replay import (QosSpec, ReplayError, compare_series, extract_signals,
                                format_comparison, group_steps, layer_parameters,
                                lateness_summary, load_schedule, map_qos, parameter_changes,
                                parse_override, parse_value, read_params_file, read_topics,
                                release_offsets, select_topics, stop_on_signals,
                                type_hash_warnings, with_depth)

MS = 1_000_000


def profile(**kw):
    """A rosbag2 version-9 offered profile (policy names), defaults as Jazzy records them."""
    base = {'history': 'unknown', 'depth': 0, 'reliability': 'reliable',
            'durability': 'volatile', 'deadline': {'sec': 0, 'nsec': 0},
            'lifespan': {'sec': 0, 'nsec': 0}, 'liveliness': 'automatic',
            'liveliness_lease_duration': {'sec': 0, 'nsec': 0},
            'avoid_ros_namespace_conventions': False}
    base.update(kw)
    return base


# ------------------------------------------------------------------------------------ QoS

def test_unknown_history_with_depth_0_becomes_keep_last_10():
    q = map_qos([profile()])
    assert (q.history, q.depth, q.reliability, q.durability) == \
        ('keep_last', 10, 'reliable', 'volatile')


def test_recorded_reliability_durability_and_depth_are_kept():
    q = map_qos([profile(history='keep_last', depth=5, reliability='best_effort',
                         durability='transient_local')])
    assert (q.history, q.depth, q.reliability, q.durability) == \
        ('keep_last', 5, 'best_effort', 'transient_local')


def test_keep_all_stays_keep_all():
    assert map_qos([profile(history='keep_all')]).history == 'keep_all'


def test_no_profile_gives_the_stack_default():
    assert map_qos(None) == QosSpec() == map_qos([])
    assert (QosSpec().reliability, QosSpec().durability, QosSpec().depth) == \
        ('reliable', 'volatile', 10)


def test_mixed_offers_get_the_offer_that_serves_every_subscriber():
    """As rosbag2's player: publishers that offered differently are replayed with its
    default offer, reliable and volatile. A reliable publisher serves the best-effort
    subscribers of the best-effort original too; a best-effort one would not serve the
    reliable subscribers of the reliable original."""
    q = map_qos([profile(durability='transient_local'),
                 profile(reliability='best_effort', durability='volatile')])
    assert (q.reliability, q.durability) == ('reliable', 'volatile')
    q = map_qos([profile(reliability='best_effort'), profile(reliability='best_effort')])
    assert q.reliability == 'best_effort'
    q = map_qos([profile(durability='transient_local', history='keep_last', depth=3),
                 profile(durability='transient_local', history='keep_last', depth=7)])
    assert (q.durability, q.depth) == ('transient_local', 7)


def test_channel_metadata_text_with_numeric_policies():
    # Older rosbag2 versions wrote the enum numbers: history 3 (unknown), reliability 2
    # (best effort), durability 1 (transient local).
    text = ('- history: 3\n  depth: 0\n  reliability: 2\n  durability: 1\n'
            '  deadline:\n    sec: 2147483647\n    nsec: 4294967295\n'
            '  lifespan:\n    sec: 0\n    nsec: 500000000\n  liveliness: 1\n'
            '  liveliness_lease_duration:\n    sec: 0\n    nsec: 0\n'
            '  avoid_ros_namespace_conventions: false\n')
    q = map_qos(text)
    assert (q.history, q.depth, q.reliability, q.durability) == \
        ('keep_last', 10, 'best_effort', 'transient_local')
    assert q.deadline_ns == 0                  # infinite = not set
    assert q.lifespan_ns == 500_000_000


def test_depth_flag_replaces_the_history():
    recorded = map_qos([profile(reliability='best_effort')])
    assert with_depth(recorded, None) == recorded
    deep = with_depth(recorded, 500)
    assert (deep.history, deep.depth, deep.reliability) == ('keep_last', 500, 'best_effort')
    assert with_depth(recorded, 0).history == 'keep_all'
    with pytest.raises(ReplayError):
        with_depth(recorded, -1)


# ---------------------------------------------------------------------------- the bag

def _handmade_bag(path, hash_override=None):
    """Two topics written with known QoS, log times and bytes (the bytes are opaque here)."""
    with BagWriter(path) as w:
        w.add_topic('/clock', 'rosgraph_msgs/msg/Clock', [profile()])
        w.add_topic('/vsc/odom', 'nav_msgs/msg/Odometry',
                    [profile(reliability='best_effort', durability='transient_local')],
                    type_hash=hash_override)
        w.add_topic('/vsc/imu', 'sensor_msgs/msg/Imu', [profile()])   # stays empty
        for k in range(5):
            w.write('/clock', b'clock%d' % k, k * MS)
            w.write('/vsc/odom', b'odom%d' % k, k * MS)
        # a late message filed with an older log time: it must be played in time order
        w.write('/vsc/odom', b'late', 2 * MS)
    return path


def test_read_topics_gives_types_qos_hashes_and_counts(tmp_path):
    bag = _handmade_bag(tmp_path / 'b', hash_override='RIHS01_' + '0' * 64)
    topics = read_topics(bag)
    assert set(topics) == {'/clock', '/vsc/odom', '/vsc/imu'}
    odom = topics['/vsc/odom']
    assert odom.type == 'nav_msgs/msg/Odometry'
    assert (odom.qos.reliability, odom.qos.durability, odom.qos.depth) == \
        ('best_effort', 'transient_local', 10)
    assert odom.type_hash == 'RIHS01_' + '0' * 64
    assert (odom.message_count, topics['/clock'].message_count,
            topics['/vsc/imu'].message_count) == (6, 5, 0)


def test_schedule_is_in_log_time_order_with_ties_in_recorded_order(tmp_path):
    bag = _handmade_bag(tmp_path / 'b')
    sched = load_schedule(bag)
    assert [m[2] for m in sched.messages[:6]] == [b'clock0', b'odom0', b'clock1', b'odom1',
                                                  b'clock2', b'odom2']
    assert sched.messages[6] == (2 * MS, '/vsc/odom', b'late')
    assert [m[0] for m in sched.messages] == sorted(m[0] for m in sched.messages)
    assert sched.span_s == pytest.approx(0.004)
    assert '/vsc/imu' not in sched.topics       # no messages: no publisher


def test_topic_selection_adds_the_clock_unless_told_not_to(tmp_path):
    topics = read_topics(_handmade_bag(tmp_path / 'b'))
    assert select_topics(topics, ['/vsc/odom']) == ['/clock', '/vsc/odom']
    assert select_topics(topics, ['/vsc/odom'], clock=False) == ['/vsc/odom']
    assert select_topics(topics, None, clock=False) == ['/vsc/odom']
    with pytest.raises(ReplayError, match='/nope'):
        select_topics(topics, ['/nope'])
    sched = load_schedule(tmp_path / 'b', ['/vsc/odom'], clock=False)
    assert {m[1] for m in sched.messages} == {'/vsc/odom'}
    assert len(sched.messages) == 6


def test_a_file_that_is_not_a_bag_is_refused(tmp_path):
    (tmp_path / 'x.mcap').write_bytes(b'not an mcap file')
    with pytest.raises(ReplayError):
        read_topics(tmp_path / 'x.mcap')


# ------------------------------------------------------------------------------ timing

def test_offsets_scale_with_the_rate():
    times = [5 * MS, 6 * MS, 8 * MS, 1005 * MS]
    assert release_offsets(times, 1.0) == pytest.approx([0.0, 0.001, 0.003, 1.0])
    assert release_offsets(times, 2.0) == pytest.approx([0.0, 0.0005, 0.0015, 0.5])
    assert release_offsets(times, 0.0) == [0.0] * 4
    with pytest.raises(ReplayError):
        release_offsets(times, -1.0)


def test_lateness_summary():
    values = [0.001 * i for i in range(1, 101)]          # 1..100 ms
    s = lateness_summary(values)
    assert s['median'] == pytest.approx(0.0505)
    assert s['p99'] == pytest.approx(0.099)
    assert s['max'] == pytest.approx(0.100)
    assert lateness_summary([]) == {}


def test_the_lateness_log_keeps_the_newest_values_and_the_maximum_of_all():
    """--loop runs for hours: the log holds a ring of the newest values (median, p99) and the
    maximum of every value; its memory does not grow with the messages."""
    from vsc_bringup.replay import LatenessLog
    log = LatenessLog(kept=100)
    log.add(5.0)                                         # an early stall
    for i in range(1, 1001):
        log.add(0.001 * (i % 100))
    assert len(log.values) == 100 and log.count == 1001
    s = log.summary()
    assert s['max'] == 5.0
    assert sorted(log.values) == pytest.approx([0.001 * k for k in range(100)])
    assert s['median'] == pytest.approx(0.0495)
    assert LatenessLog().summary() == {}


# ------------------------------------------------------------------------- type hashes

def test_type_hash_mismatch_is_a_warning_naming_the_topic():
    from vsc_bringup.replay import BagTopic
    local = {'a/msg/A': 'RIHS01_aa', 'b/msg/B': 'RIHS01_bb'}

    def lookup(t):
        return local[t]

    topics = [BagTopic('/same', 'a/msg/A', QosSpec(), 'RIHS01_aa', 1),
              BagTopic('/changed', 'b/msg/B', QosSpec(), 'RIHS01_old', 1),
              BagTopic('/nohash', 'b/msg/B', QosSpec(), None, 1),
              BagTopic('/unknown', 'c/msg/C', QosSpec(), 'RIHS01_cc', 1)]
    warnings = type_hash_warnings(topics, lookup)
    assert len(warnings) == 2
    assert warnings[0].startswith('/changed') and 'RIHS01_old' in warnings[0]
    assert warnings[1].startswith('/unknown') and 'cannot check' in warnings[1]


# --------------------------------------------------------------------- steps and signals

def test_steps_group_messages_of_one_stamp():
    msgs = [(0, '/clock', b'c0'), (0, '/vsc/odom', b'o0'), (MS, '/clock', b'c1'),
            (MS, '/vsc/odom', b'o1'), (MS, '/vsc/imu', b'i1')]
    assert group_steps(msgs) == [(0, [('/clock', b'c0'), ('/vsc/odom', b'o0')]),
                                 (MS, [('/clock', b'c1'), ('/vsc/odom', b'o1'),
                                       ('/vsc/imu', b'i1')])]


def _ns(**kw):
    return SimpleNamespace(**kw)


def test_signals_are_read_by_attribute_and_brake_torque_by_wheel_name():
    header = _ns(stamp=_ns(sec=1, nanosec=5))
    wrench = _ns(header=header, wrench=_ns(force=_ns(x=9.0, y=-3.5, z=9.0),
                                           torque=_ns(x=9.0, y=9.0, z=1200.0)))
    assert extract_signals('/vsc/controller/wrench', wrench) == \
        {'wrench.force.y': -3.5, 'wrench.torque.z': 1200.0}
    # names in another order than the stack's: values follow the names
    brake = _ns(header=header, name=['wheel_rr', 'wheel_fl', 'wheel_fr', 'wheel_rl'],
                effort=[4.0, 1.0, 2.0, 3.0])
    assert extract_signals('/vsc/brake_torque', brake) == {
        'brake_torque.wheel_fl': 1.0, 'brake_torque.wheel_fr': 2.0,
        'brake_torque.wheel_rl': 3.0, 'brake_torque.wheel_rr': 4.0}
    partial = _ns(header=header, name=['wheel_fl'], effort=[])
    assert extract_signals('/vsc/brake_torque', partial) == {}
    assert extract_signals('/vsc/odom', wrench) == {}


# ---------------------------------------------------------------------------- comparison

def series(values, t0=0, dt=MS):
    return {t0 + i * dt: float(v) for i, v in enumerate(values)}


def test_identical_series_pass_with_zero_difference():
    rec = {'a': series([1, 2, 3]), 'b': series([0, -1, 5e5])}
    cmp = compare_series(rec, {k: dict(v) for k, v in rec.items()})
    assert cmp.ok and cmp.failed == []
    for row in cmp.signals:
        assert (row.max_abs, row.max_abs_stamp, row.max_rel, row.compared) == (0.0, None, 0.0, 3)


def test_largest_difference_and_its_stamp():
    rec = {'ur': series([100.0, 200.0, -400.0, 50.0])}
    rep = {'ur': series([100.0, 200.5, -401.0, 50.0])}
    row = compare_series(rec, rep, tolerance=1e-9).by_signal()['ur']
    assert not row.ok and row.violations == 2
    assert row.max_abs == pytest.approx(1.0) and row.max_abs_stamp == 2 * MS
    assert row.max_rel == pytest.approx(0.5 / 200.0) and row.max_rel_stamp == 1 * MS
    assert compare_series(rec, rep, tolerance=1.0).ok
    assert not compare_series(rec, rep, tolerance=0.9).ok


def test_per_signal_and_relative_tolerances():
    rec = {'big': series([1e5, 2e5]), 'small': series([1.0, 2.0])}
    rep = {'big': series([1e5 + 1.0, 2e5]), 'small': series([1.0, 2.0 + 1e-6])}
    assert compare_series(rec, rep).failed == ['big', 'small']
    # absolute for one signal only
    assert compare_series(rec, rep, signal_tolerances={'big': 2.0}).failed == ['small']
    # relative: 1 in 1e5 is 1e-5 relative, 1e-6 in 2 is 5e-7
    assert compare_series(rec, rep, tolerance=0.0, rel_tolerance=1e-5).ok
    assert compare_series(rec, rep, tolerance=0.0, rel_tolerance=1e-6).failed == ['big']


def test_unanswered_and_extra_stamps_fail():
    rec = {'x': series([1, 2, 3])}
    row = compare_series(rec, {'x': series([1, 2])}).by_signal()['x']
    assert (row.ok, row.missing, row.compared) == (False, 1, 2)
    row = compare_series(rec, {'x': series([1, 2, 3, 4])}).by_signal()['x']
    assert (row.ok, row.extra) == (False, 1)


def test_nan_matches_nan_only_and_zero_recorded_gives_infinite_relative():
    rec = {'x': {0: math.nan, MS: 0.0}}
    assert compare_series(rec, {'x': {0: math.nan, MS: 0.0}}).ok
    row = compare_series(rec, {'x': {0: 1.0, MS: 0.0}}).by_signal()['x']
    assert not row.ok and math.isinf(row.max_abs) and row.max_abs_stamp == 0
    row = compare_series(rec, {'x': {0: math.nan, MS: 1e-3}}).by_signal()['x']
    assert not row.ok and math.isinf(row.max_rel) and row.max_rel_stamp == MS


def test_a_signal_on_one_side_only_fails():
    cmp = compare_series({'a': series([1]), 'b': series([2])}, {'a': series([1])})
    assert not cmp.ok and cmp.failed == ['b']


def test_report_names_the_signals_that_differ():
    rec = {'wrench.torque.z': series([1.0, 2.0]), 'estimate.x': series([3.0, 4.0])}
    rep = {'wrench.torque.z': series([1.0, 2.5]), 'estimate.x': series([3.0, 4.0])}
    text = format_comparison(compare_series(rec, rep))
    lines = {line.split()[0]: line for line in text.splitlines() if line.strip()}
    assert 'DIFFERS' in lines['wrench.torque.z'] and '0.001' in lines['wrench.torque.z']
    assert lines['estimate.x'].endswith('ok')
    assert 'DIFFERENT: wrench.torque.z' in text
    assert 'REPRODUCED' in format_comparison(compare_series(rec, rec))


# ---------------------------------------------------------------------------- parameters

def test_values_parse_as_ros_reads_them():
    assert parse_value('2e5') == 200000.0 and isinstance(parse_value('2e5'), float)
    assert parse_value('3') == 3 and isinstance(parse_value('3'), int)
    assert parse_value('true') is True and parse_value('False') is False
    assert parse_value('rule') == 'rule' and parse_value('"3"') == '3'
    assert parse_value('[1.0, 2.0]') == [1.0, 2.0]


def test_overrides_name_an_optional_node():
    assert parse_override('lyapunov.d_r:=2e5') == (None, 'lyapunov.d_r', 200000.0)
    assert parse_override('allocator:slip.enabled:=false') == \
        ('allocator', 'slip.enabled', False)
    for bad in ('lyapunov.d_r=2', ':=2', 'plant:mu:=1'):
        with pytest.raises(ReplayError):
            parse_override(bad)


def test_parameter_file_sections(tmp_path):
    path = tmp_path / 'p.yaml'
    path.write_text('/**:\n  ros__parameters:\n    lyapunov:\n      d_r: 3.0e+5\n'
                    '/vsc/controller:\n  ros__parameters:\n    controller:\n      mu: 0.5\n')
    assert read_params_file(path) == {'*': {'lyapunov.d_r': 3e5},
                                      'controller': {'controller.mu': 0.5}}
    (tmp_path / 'bad.yaml').write_text('controller:\n  d_r: 1\n')
    with pytest.raises(ReplayError, match='ros__parameters'):
        read_params_file(tmp_path / 'bad.yaml')


def test_layers_stored_then_files_then_overrides():
    stored = {'controller': {'lyapunov.d_r': 1e5, 'controller.mu': 0.9, 'vehicle.a': 1.0},
              'allocator': {'allocator.mu': 1.0, 'vehicle.a': 1.0}}
    files = {'controller': [{'*': {'lyapunov.d_r': 3e5}, 'controller': {'controller.mu': 0.5}}]}
    overrides = [(None, 'lyapunov.d_r', 200000), (None, 'vehicle.a', 1.2),
                 ('allocator', 'allocator.mu', 0.8)]
    p = layer_parameters(stored, files, overrides)
    assert p['controller'] == {'lyapunov.d_r': 200000.0, 'controller.mu': 0.5, 'vehicle.a': 1.2}
    assert isinstance(p['controller']['lyapunov.d_r'], float)
    # an unprefixed name goes only to the nodes that stored it
    assert p['allocator'] == {'allocator.mu': 0.8, 'vehicle.a': 1.2}
    assert parameter_changes(stored, p) == [
        'controller: controller.mu: 0.9 -> 0.5', 'controller: lyapunov.d_r: 100000.0 -> 200000.0',
        'controller: vehicle.a: 1.0 -> 1.2', 'allocator: allocator.mu: 1.0 -> 0.8',
        'allocator: vehicle.a: 1.0 -> 1.2']
    assert layer_parameters(stored, use_stored=False) == {'controller': {}, 'allocator': {}}
    assert layer_parameters(stored) == stored


# ------------------------------------------------------------------------------ signals

def test_sigterm_and_sigint_set_the_stop_event_and_handlers_come_back():
    before = {sig: signal.getsignal(sig) for sig in (signal.SIGINT, signal.SIGTERM)}
    for sig in (signal.SIGTERM, signal.SIGINT):
        with stop_on_signals() as stop:
            assert not stop.is_set()
            os.kill(os.getpid(), sig)          # delivered before kill() returns to Python
            assert stop.is_set()
        assert {s: signal.getsignal(s) for s in before} == before


def test_a_stamp_answered_twice_with_another_value_is_a_conflict():
    """The plant and the allocator act on the later of two answers to one stamp; the
    comparison keeps the first, so a second one of another value must fail the regression
    (it passed with max_abs 0), while a repeat of the same value is only a duplicate."""
    from vsc_bringup.replay import RegressionResult, add_samples
    header = _ns(stamp=_ns(sec=1, nanosec=0))

    def wrench(ur):
        return _ns(header=header, wrench=_ns(force=_ns(x=0.0, y=0.0, z=0.0),
                                             torque=_ns(x=0.0, y=0.0, z=ur)))
    got = {}
    assert add_samples(got, '/vsc/controller/wrench', wrench(100.0)) == (0, 0)
    assert add_samples(got, '/vsc/controller/wrench', wrench(100.0)) == (2, 0)
    assert add_samples(got, '/vsc/controller/wrench', wrench(-5000.0)) == (2, 1)
    assert got['wrench.torque.z'] == {1_000_000_000: 100.0}
    same = compare_series(got, {k: dict(v) for k, v in got.items()})
    assert same.ok

    def result(conflicts):
        return RegressionResult(bag=Path('b'), comparison=same, steps=1, answered=1,
                                timeouts=0, wall_s=0.0, changes=[],
                                diagnostics={'conflicting duplicate answers': conflicts})
    assert result(0).ok and not result(1).ok and result(1).exit_code == 1


@pytest.mark.parametrize('flag', ['--tolerance', '--rel-tolerance'])
@pytest.mark.parametrize('value', ['nan', 'inf', '-1e-9'])
def test_a_tolerance_that_passes_anything_or_nothing_is_refused(flag, value, capsys):
    """NaN or infinity would pass any difference (d > nan is False), a negative value fail
    identical outputs: refused by the parser, as --signal-tolerance's value is."""
    from vsc_bringup.replay import build_parser
    with pytest.raises(SystemExit):
        build_parser().parse_args(['bag', '--regression', flag, value])
    with pytest.raises(SystemExit):
        build_parser().parse_args(['bag', '--regression', '--signal-tolerance', f'ur={value}'])
    assert 'tolerance' in capsys.readouterr().err
    # and compare_series itself counts a NaN bound as exceeded
    rec = {'x': series([1.0])}
    assert not compare_series(rec, {'x': series([2.0])}, tolerance=math.nan).ok


def test_parameter_events_are_played_only_when_named():
    """Played by default, a bag's /parameter_events would announce changes of /controller
    and /allocator that the live nodes never made."""
    from vsc_bringup.replay import BagTopic
    topics = {name: BagTopic(name, 'x/msg/X', QosSpec(), None, 3)
              for name in ('/clock', '/vsc/odom', '/parameter_events')}
    assert select_topics(topics) == ['/clock', '/vsc/odom']
    assert select_topics(topics, ['/parameter_events'], clock=False) == ['/parameter_events']
