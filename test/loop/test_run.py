"""The closed loop, launch-free: vsc_run in one process and in several, and the bag it writes.

The paper scenario is shortened (2.5 s: 1 s straight, the step at 1 s, 1.5 s of response) to
keep the suite fast; every property checked here does not depend on the length.
"""
from __future__ import annotations

import math

import pytest

from vsc_bringup.bag.reader import (read_metadata_yaml, read_run_parameters, read_with_mcap,
                                    read_with_rosbags)
from vsc_bringup.run import run_scenario
from vsc_plant import interface as itf

pytestmark = pytest.mark.ros

DURATION = 2.5
LOOP_TOPICS = (itf.CLOCK, itf.ODOM, itf.IMU, itf.JOINT_STATES, itf.WRENCH, itf.REFERENCE,
               itf.ESTIMATE, itf.BRAKE_TORQUE, itf.ALLOCATOR_MOMENT)


def run(tmp_path, name, domain_id, *extra):
    bag = tmp_path / name
    result = run_scenario(['--scenario', 'paper_step', '--duration', str(DURATION),
                           '--bag', str(bag), '--progress', '0', '--domain-id', str(domain_id),
                           *extra])
    return result, bag


def plant_states(bag):
    """The recorded plant state per stamp: (u, v, r, x, y) from /vsc/odom, then roll angle
    and rate (joint body_roll) from /vsc/joint_states."""
    msgs = read_with_mcap(bag)
    roll = {}
    for t, m in msgs[itf.JOINT_STATES]:
        i = list(m.name).index(itf.BODY_ROLL)
        roll[t] = (m.position[i], m.velocity[i])
    out = []
    for t, m in msgs[itf.ODOM]:
        tw, p = m.twist.twist, m.pose.pose.position
        out.append((t, tw.linear.x, tw.linear.y, tw.angular.z, p.x, p.y, *roll[t]))
    return out


@pytest.fixture(scope='module')
def paper_run(tmp_path_factory, module_domain_id):
    tmp = tmp_path_factory.mktemp('loop')
    return run(tmp, 'one_process', module_domain_id)


def test_loop_runs_the_paper_scenario_and_closes_the_bag(paper_run):
    result, bag = paper_run
    assert result.ok, result.summary()
    assert result.misses == 0
    assert result.periods == round(DURATION / 0.001)
    assert (bag / 'metadata.yaml').is_file()


def test_bag_reads_back_with_two_independent_readers(paper_run):
    _, bag = paper_run
    meta = read_metadata_yaml(bag)
    counts = {t['topic_metadata']['name']: t['message_count']
              for t in meta['topics_with_message_count']}
    by_rosbags, by_mcap = read_with_rosbags(bag), read_with_mcap(bag)
    n_states = round(DURATION / 0.001) + 1
    for topic in LOOP_TOPICS:
        assert len(by_rosbags[topic]) == len(by_mcap[topic]) == counts[topic], topic
        assert counts[topic] == n_states, topic     # one message per control period, none lost
        stamps = [t for t, _ in by_mcap[topic]]
        assert all(b > a for a, b in zip(stamps, stamps[1:])), f'{topic}: stamps not increasing'
    assert sum(counts.values()) == meta['message_count']
    # the two readers decode the same values
    a = by_rosbags[itf.WRENCH][-1][1]
    b = by_mcap[itf.WRENCH][-1][1]
    assert a.wrench.torque.z == b.wrench.torque.z


def test_loop_answers_carry_the_state_stamps(paper_run):
    _, bag = paper_run
    msgs = read_with_mcap(bag)
    state = [t for t, _ in msgs[itf.ODOM]]
    for topic in (itf.WRENCH, itf.REFERENCE, itf.ESTIMATE, itf.BRAKE_TORQUE):
        assert [t for t, _ in msgs[topic]] == state, topic


def test_controller_acts_after_the_step(paper_run):
    _, bag = paper_run
    msgs = read_with_mcap(bag)
    ur = [m.wrench.torque.z for t, m in msgs[itf.WRENCH] if t > 1.2e9]
    brakes = [max(m.effort) for t, m in msgs[itf.BRAKE_TORQUE] if t > 1.2e9]
    assert max(abs(x) for x in ur) > 100.0
    assert max(brakes) > 10.0
    assert all(e >= 0.0 and math.isfinite(e) for _, m in msgs[itf.BRAKE_TORQUE] for e in m.effort)


def test_bag_stores_how_it_was_made(paper_run):
    _, bag = paper_run
    params = read_run_parameters(bag)
    assert params['plant']['vehicle.preset'] == 'sedan'
    assert params['controller']['controller.type'] == 'lyapunov'
    assert params['plant']['duration'] == DURATION


def test_lockstep_is_deterministic(paper_run, tmp_path, domain_id):
    _, bag = paper_run
    again, bag2 = run(tmp_path, 'again', domain_id)
    assert again.ok
    assert plant_states(bag2) == plant_states(bag)      # bit-identical


def test_processes_give_the_same_result(paper_run, tmp_path, domain_id, capfd):
    paper, bag = paper_run
    capfd.readouterr()
    result, bag2 = run(tmp_path, 'processes', domain_id, '--processes')
    assert result.ok, result.summary()
    # each node's start-up line once: from its process, not also from vsc_run's check
    err = capfd.readouterr().err
    assert [err.count(f'[{name}]: {line}') for name, line in (
        ('plant', 'sedan: mode lockstep'), ('controller', "controller 'lyapunov'"),
        ('allocator', 'allocator ready'))] == [1, 1, 1], err
    assert plant_states(bag2) == plant_states(bag)
    # the loop's own time leaves out starting the three processes (a second or more)
    assert 0.0 < result.loop_wall_time < result.wall_time
    # simulated time and periods as the one-process run counts them (from the /clock stamps)
    assert (result.sim_time, result.periods) == (pytest.approx(paper.sim_time, abs=1e-9),
                                                 paper.periods)
    stored = read_run_parameters(bag2)         # fetched from the nodes' parameter services
    assert stored['plant']['duration'] == DURATION
    assert stored['controller']['controller.type'] == 'lyapunov'
    assert 'allocator.method' in stored['allocator']


def test_the_loop_is_timed_from_its_first_state_to_its_last(paper_run, tmp_path, domain_id):
    """RunResult.loop_wall_time: lockstep, it lies within the run's wall time; in real time,
    the plant's 1 ms timer publishes 500 periods in 0.5 s of wall time (its ticks are due at
    fixed times, and a late one integrates the periods missed), more only by the periods it
    reports lost, and the figure is wall seconds: not nanoseconds, not ten times the
    duration."""
    result, _ = paper_run
    assert 0.0 < result.loop_wall_time <= result.wall_time
    assert result.real_time_factor == result.sim_time / result.loop_wall_time
    rt, _ = run(tmp_path, 'realtime', domain_id, '--mode', 'realtime', '--duration', '0.5')
    assert rt.ok, rt.summary()
    assert rt.periods == 500
    assert abs(rt.loop_wall_time - 0.5 - 1e-3 * rt.lost_periods) < 0.05, rt.summary()
    assert f'real time: {rt.late_answers} late answers, {rt.skipped_ticks} skipped ticks, ' \
        f'{rt.lost_periods} lost periods' in rt.summary()


@pytest.mark.parametrize('max_catch_up, restarts', [(None, 0), ('0.1', 1)])
def test_a_stall_caught_up_stays_within_the_controller_and_allocator_timeouts(
        tmp_path, domain_id, monkeypatch, max_catch_up, restarts):
    """An 80 ms stall of the plant's tick in real time. The default max_catch_up (0.04 s)
    integrates 40 of its periods and leaves the rest behind, so /clock jumps by less than
    the controller's state_timeout and the allocator's watchdog_timeout (0.05 s): neither
    restarts. Catching up all 80 ms (max_catch_up 0.1) makes /clock jump by 81 ms: the
    controller restarts as after an outage of its input, and the allocator's watchdog may
    trip."""
    import time

    import vsc_bringup.run as run_module
    from vsc_plant.node import PlantNode
    tick, built, stalled = PlantNode._on_realtime_tick, [], []

    def stalling_tick(plant):
        if plant._started and plant.k >= 200 and not stalled:   # (a catch-up may pass 200)
            stalled.append(True)
            time.sleep(0.08)
        tick(plant)

    def keeping_build(context, nodes, **kwargs):
        build(context, nodes, **kwargs)
        built.extend(nodes)
    build = run_module.build_nodes
    monkeypatch.setattr(PlantNode, '_on_realtime_tick', stalling_tick)
    monkeypatch.setattr(run_module, 'build_nodes', keeping_build)
    extra = () if max_catch_up is None else ('--ros-args', '-p', f'max_catch_up:={max_catch_up}')
    result = run_scenario(['--mode', 'realtime', '--duration', '0.6', '--progress', '0',
                           '--domain-id', str(domain_id), '--bag', str(tmp_path / 'bag'), *extra])
    assert result.ok, result.summary()
    _, controller, allocator = built
    assert stalled and result.skipped_ticks >= 79
    if max_catch_up is None:
        assert result.lost_periods >= 79 - 40
    assert controller.counts['gap'] == restarts        # by the stamps: deterministic
    # the allocator's watchdog runs on a timer of node time: whether it fires between the
    # jump of /clock and the next wrench depends on what the executor takes first
    assert allocator.watchdog_trips <= restarts


def test_simulated_time_is_taken_from_the_clock_stamps_not_their_count():
    """--processes: the run's simulated time is the span of the first and last /clock
    recorded, whatever came between (real time publishes only the newest state of a late
    tick's periods)."""
    from rclpy.serialization import serialize_message
    from rosgraph_msgs.msg import Clock
    from vsc_bringup.run import simulated_span

    def clock(sec, nanosec):
        msg = Clock()
        msg.clock.sec, msg.clock.nanosec = sec, nanosec
        return serialize_message(msg)
    assert simulated_span((clock(0, 0), clock(2, 500_000_000)), 0.001) == (2.5, 2500)
    assert simulated_span((clock(1, 0), clock(3, 0)), 0.002) == (2.0, 1000)
    assert simulated_span(None, 0.001) == (0.0, 0)
    assert simulated_span((b'', clock(1, 0)), 0.001) == (0.0, 0)     # not a stamp


def test_the_compiled_plant_step_gives_the_same_run(paper_run, tmp_path, domain_id):
    pytest.importorskip('numba')
    _, bag = paper_run
    result, bag2 = run(tmp_path, 'numba', domain_id, '--backend', 'numba')
    assert result.ok, result.summary()
    assert plant_states(bag2) == plant_states(bag)      # bit-identical to the Python step
    assert read_run_parameters(bag2)['plant']['backend'] == 'numba'


def test_a_used_bag_folder_is_refused_before_the_run(tmp_path, domain_id, capfd):
    """Status 2 and the reason, nothing overwritten, and no node built (none logs)."""
    from vsc_bringup.run import main
    used = tmp_path / 'used'
    used.mkdir()
    (used / 'something.txt').write_text('earlier run')
    assert main(['--duration', '0.1', '--bag', str(used), '--progress', '0',
                 '--domain-id', str(domain_id)]) == 2
    err = capfd.readouterr().err
    assert 'not empty' in err and str(used) in err
    assert '[plant]' not in err and '[controller]' not in err, err
    assert (used / 'something.txt').read_text() == 'earlier run'     # nothing overwritten


@pytest.mark.parametrize('processes', [False, True], ids=['one_process', 'processes'])
def test_a_parameter_name_no_node_declares_is_refused_before_the_run(tmp_path, domain_id,
                                                                     capsys, processes):
    """ROS ignores a value for an undeclared name; vsc_run refuses it (status 2, the name
    said), in both modes, before a bag is made or a node process started. A name that one
    of the nodes declares is fine."""
    from vsc_bringup.run import main
    bag = tmp_path / 'typo'
    mode = ['--processes'] if processes else []
    assert main(['--duration', '0.1', '--bag', str(bag), '--progress', '0', *mode,
                 '--domain-id', str(domain_id),
                 '--ros-args', '-p', 'lyapunov.dr:=2.0e5', '-p', 'lyapunov.d_r:=2.0e5']) == 2
    err = capsys.readouterr().err
    assert 'no node declares the parameter(s) lyapunov.dr (' in err, err
    assert not bag.exists()
    assert main(['--duration', '0.1', '--bag', str(bag), '--progress', '0', *mode,
                 '--domain-id', str(domain_id), '--ros-args', '-p', 'lyapunov.d_r:=2.0e5']) == 0


@pytest.mark.parametrize('sig, group', [('SIGINT', False), ('SIGTERM', False),
                                        ('SIGHUP', False), ('SIGINT', True)])
def test_a_signal_ends_the_run_and_the_bag_is_closed(tmp_path, ros_env, sig, group):
    """vsc_run spins a private context, which rclpy does not stop on a signal by itself.
    ``group``: Ctrl-C in a terminal, which signals the bag writer's child process too."""
    import os
    import signal
    import subprocess
    import sys
    import time
    bag = tmp_path / 'stopped'
    proc = subprocess.Popen([sys.executable, '-m', 'vsc_bringup.run', '--duration', '60',
                             '--bag', str(bag), '--progress', '0'], env=ros_env,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            start_new_session=group)
    deadline = time.monotonic() + 30
    while not (bag / 'stopped_0.mcap').exists() and time.monotonic() < deadline:
        time.sleep(0.1)
    time.sleep(1.0)                                   # the loop is running
    if group:
        os.killpg(proc.pid, getattr(signal, sig))
    else:
        proc.send_signal(getattr(signal, sig))
    out, err = proc.communicate(timeout=30)
    assert proc.returncode == 1, err                  # not completed, but ended cleanly
    assert 'STOPPED EARLY' in out and 'bag closed' in out
    meta = read_metadata_yaml(bag)                    # metadata.yaml written: a complete bag
    counts = {t['topic_metadata']['name']: t['message_count']
              for t in meta['topics_with_message_count']}
    assert 0 < counts[itf.ODOM] < 60_000
    assert len(read_with_mcap(bag)[itf.ODOM]) == counts[itf.ODOM]


def _files(tmp_path, **texts):
    paths = {}
    for key, text in texts.items():
        paths[key] = tmp_path / f'{key}.yaml'
        paths[key].write_text(text)
    return {key: str(path) for key, path in paths.items()}


def _resolution_cases(tmp_path) -> list[list[str]]:
    f = _files(tmp_path,
               all='/**:\n  ros__parameters:\n    mode: all\n    control_period: 0.002\n',
               node='plant:\n  ros__parameters:\n    mode: node\n',
               slash='/plant:\n  ros__parameters:\n    mode: slash\n',
               star='/*:\n  ros__parameters:\n    mode: star\n',
               other='controller:\n  ros__parameters:\n    mode: other\n',
               both='plant:\n  ros__parameters:\n    mode: node\n'
                    '/**:\n  ros__parameters:\n    mode: all\n',
               nested='/**:\n  ros__parameters:\n    speed:\n      mode: nested\n',
               ns='/ns:\n  plant:\n    ros__parameters:\n      mode: ns\n')
    return [
        ['--params-file', f['all']],
        ['--params-file', f['all'], '-p', 'mode:=flag'],
        ['-p', 'mode:=flag', '--params-file', f['all']],       # the file's /** comes later
        ['--params-file', f['all'], '--params-file', f['node']],
        ['--params-file', f['node'], '--params-file', f['all']],   # /plant's table still wins
        ['--params-file', f['node'], '-p', 'mode:=flag'],
        ['--params-file', f['both']],                          # file order: /** last
        ['--params-file', f['slash'], '--params-file', f['star']],
        ['--params-file', f['other']],
        ['--params-file', f['nested']],
        ['--params-file', f['ns']],
        ['-p', 'plant:mode:=named', '-p', 'mode:=flag'],
        ['-p', 'controller:mode:=named'],
        ['-p', 'mode:=0.5'],
    ]


def test_node_parameter_resolution_is_rcls(tmp_path, domain_id):
    """What vsc_run reads of the plant's parameters (the mode, for --cpu auto; the control
    period) is what rcl gives a node named plant for the same arguments."""
    import rclpy
    from vsc_bringup.run import node_parameter
    for args in _resolution_cases(tmp_path):
        ctx = rclpy.context.Context()
        rclpy.init(args=['vsc_run', '--ros-args', *args], context=ctx, domain_id=domain_id)
        try:
            node = rclpy.create_node('plant', context=ctx,
                                     automatically_declare_parameters_from_overrides=True)
            for name in ('mode', 'control_period', 'speed.mode'):
                real = (node.get_parameter(name).value if node.has_parameter(name)
                        else 'unset')
                assert node_parameter(['--ros-args', *args], name, 'unset') == real, \
                    (args, name)
            node.destroy_node()
        finally:
            rclpy.try_shutdown(context=ctx)


def test_node_parameter_resolution_cases(tmp_path):
    """The cases above, spelled out (rcl's rule, node_parameter's docstring): the last write
    to a pattern's table wins in it, -p included; of the tables that match the node, the one
    whose pattern appeared last wins, a /plant section against /** too."""
    from vsc_bringup.run import node_parameter
    expected = ['all', 'flag', 'all', 'node', 'all', 'flag', 'all', 'star', 'unset',
                'unset', 'unset', 'flag', 'unset', 0.5]
    got = [node_parameter(['--ros-args', *args], 'mode', 'unset')
           for args in _resolution_cases(tmp_path)]
    assert got == expected
    args = ['--ros-args', '--params-file', str(tmp_path / 'ns.yaml')]
    assert node_parameter(args, 'mode', 'unset', node='/ns/plant') == 'ns'


def test_cpu_auto_pins_a_run_made_real_time_in_the_plants_section(tmp_path):
    """--cpu auto reads the mode where the plant would: a user's file with a plant section
    after the scenario's /** file (vsc_run's order) makes the run real time."""
    from vsc_bringup import affinity
    from vsc_bringup.run import node_parameter, ros_arguments, scenario_path
    f = _files(tmp_path, rt='plant:\n  ros__parameters:\n    mode: realtime\n')
    args = ros_arguments(scenario_path('paper_step'), [], ['--params-file', f['rt']])
    realtime = node_parameter(args, 'mode', 'lockstep') == 'realtime'
    assert realtime
    assert affinity.choose('auto', realtime=realtime, processes=False,
                           allowed={0, 1}) == 1


@pytest.mark.parametrize('name', ['plant', 'controller', 'allocator'])
def test_a_node_process_ends_cleanly_on_sigint(ros_env, name):
    """``ros2 run``-style node processes: SIGINT ends them between two callbacks, exit 0,
    nothing raised (rclpy's own handler would invalidate the context under a callback)."""
    import signal
    import subprocess
    import time

    from vsc_bringup.run import _executable
    extra = ['--ros-args', '-p', 'duration:=0.0'] if name == 'plant' else []   # until stopped
    cmd = _executable(name) + extra
    proc = subprocess.Popen(cmd, env=ros_env, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                            text=True)
    time.sleep(2.5)                                   # up and running (the plant free-runs)
    proc.send_signal(signal.SIGINT)
    out, err = proc.communicate(timeout=20)
    assert proc.returncode == 0, err
    assert 'Traceback' not in err and 'FATAL' not in err, err


def test_a_bag_that_fails_to_close_is_reported_and_the_clean_up_goes_on(tmp_path):
    """The recorder's writer died (killed, out of memory) before the end: the run is not ok,
    the summary says why, and the recorder is still destroyed."""
    from vsc_bringup.bag.writer import BagWriteError
    from vsc_bringup.run import RunResult, _close_recorder

    class DeadRecorder:
        counts = {'/clock': 7}
        destroyed = False

        def close(self):
            raise BagWriteError('bag x failed and is incomplete: the bag writer process ended '
                                'early (exit code -9)')

        def source_time_span(self, topic):
            return None

        def destroy_node(self):
            self.destroyed = True

    result, rec = RunResult(bag=tmp_path, completed=True), DeadRecorder()
    _close_recorder(rec, result)
    assert rec.destroyed and not result.bag_closed and not result.ok
    assert result.counts == {'/clock': 7}
    assert 'NOT CLOSED' in result.summary() and 'ended early' in result.summary()


def test_a_node_program_says_why_it_ended(ros_env, monkeypatch, domain_id, capsys):
    """main_for, the body of every node's program: 1 when the node ended with an error (its
    done Future False, as the plant's after a non-finite state; it exited 0), and 2 with the
    parameter named when rclpy itself refuses one (it raised a traceback, status 1)."""
    import subprocess

    import rclpy
    from rclpy.node import Node
    from rclpy.task import Future

    from vsc_bringup.run import _executable
    from vsc_plant.ros_common import main_for

    class Failed(Node):
        def __init__(self):
            super().__init__('failed_node')
            self.done = Future()
            self.done.set_result(False)

    monkeypatch.setenv('ROS_DOMAIN_ID', str(domain_id))
    monkeypatch.setenv('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')
    assert main_for(Failed, args=['failed_node']) == 1
    assert not rclpy.ok()
    proc = subprocess.run(_executable('controller') + ['--ros-args', '-p', 'use_sim_time:=1'],
                          env=ros_env, capture_output=True, text=True, timeout=60)
    assert proc.returncode == 2, proc.stderr
    assert 'use_sim_time' in proc.stderr and 'Traceback' not in proc.stderr
