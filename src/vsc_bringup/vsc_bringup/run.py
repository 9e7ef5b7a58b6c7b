"""``vsc_run``: the closed loop plant -> controller -> allocator -> plant, without launch.

One process, one executor (default): the three nodes and the recorder are built in this
process and spun together until the plant's scenario ends; then the bag is closed and a
one-screen summary printed. With ``--processes`` each node runs in its own OS process (what
``ros2 run`` gives) and only the recorder runs here; in lockstep mode the result is the same.

A scenario is a ROS 2 parameter file for all nodes (``vsc_bringup/config/scenarios/``, or a
path). Flags override single values of it, and anything after ``--ros-args`` is passed to
every node as well (it wins over both). Exit status: 0 only when the scenario ran to its end
and the bag is closed; 1 when the run stopped early (a signal, a dead node); 2 for a refused
parameter or bag folder. In ``--processes`` mode a controller or allocator that dies mid-run is
reported with the command that restarts it (it rejoins the running loop); the run goes on,
and its exit status is 1.

Usable from Python too: ``vsc_bringup.run.run_scenario(...)`` returns a :class:`RunResult`.
"""
from __future__ import annotations

import argparse
import datetime as dt
import os
import re
import shutil
import signal
import subprocess
import sys
import time
from dataclasses import dataclass, field
from importlib import resources
from pathlib import Path
from typing import Any, Callable, Iterator, Sequence

import rclpy
from rclpy.clock import Clock, ClockType
from rclpy.executors import ExternalShutdownException

from vsc_bringup import affinity, argtypes, domains
from vsc_bringup.dds import local_environment
from vsc_plant.paramspec import ParameterError
from vsc_plant.sim import BACKENDS
from vsc_plant.ros_common import (NAMES_CHECKED_ENV, RCLError, StopOnSignals, make_executor,
                                  one_line, spin_until_done, unknown_parameter_names)

EXECUTORS = ('events', 'single')
CONTROLLERS = ('lyapunov', 'pi', 'none')
VEHICLES = ('sedan', 'oversteer')


def scenario_dir() -> Path:
    return Path(str(resources.files('vsc_bringup') / 'config' / 'scenarios'))


def scenarios() -> list[str]:
    """Names of the shipped scenarios."""
    return sorted(p.stem for p in scenario_dir().glob('*.yaml'))


def scenario_path(name: str) -> Path:
    """A shipped scenario by name, or a parameter file by path."""
    path = Path(name)
    if path.suffix in ('.yaml', '.yml') and path.is_file():
        return path.resolve()
    shipped = scenario_dir() / f'{name}.yaml'
    if not shipped.is_file():
        raise ParameterError(f"scenario {name!r} is neither a parameter file nor one of "
                             f"{', '.join(scenarios())}")
    return shipped


@dataclass
class RunResult:
    """What a run did; ``ok`` is the exit criterion (completed and bag closed)."""

    bag: Path
    completed: bool = False
    bag_closed: bool = False
    sim_time: float = 0.0
    #: wall seconds of the whole run: in ``--processes`` mode from starting the nodes to the
    #: plant's exit (process start-up included), else from starting the loop to its end
    wall_time: float = 0.0
    #: wall seconds from the first state published to the last (the DDS source timestamps of
    #: the first and last ``/clock`` recorded): the loop alone, the same in both modes; 0 when
    #: fewer than two states were recorded
    loop_wall_time: float = 0.0
    periods: int = 0
    misses: int = 0
    counts: dict[str, int] = field(default_factory=dict)
    ros_args: list[str] = field(default_factory=list)
    #: plant publish -> brake torque answer, wall seconds (one-process runs only)
    latencies: list[float] = field(default_factory=list)
    late_answers: int = 0
    #: realtime, one process: ticks the plant's timer dropped after a late tick (their
    #: periods integrated, their states not published) and periods not integrated at all
    #: (simulation time behind the wall clock); see the plant's ``max_catch_up``
    skipped_ticks: int = 0
    lost_periods: int = 0
    #: the plant's mode (one process; with ``--processes`` its own log line has the figures)
    mode: str = 'lockstep'
    #: ``--processes``: nodes (controller, allocator) that exited while the plant ran, with
    #: their exit status (negative: the signal that killed them)
    node_exits: dict[str, int] = field(default_factory=dict)
    #: why the bag could not be closed (its writer process died, the disk filled), if so
    bag_error: str = ''
    #: a signal (SIGINT, SIGTERM, SIGHUP) ended the run; with ``duration`` 0 ("until
    #: stopped") that is its end, so it still counts as completed
    stopped: bool = False

    @property
    def ok(self) -> bool:
        return self.completed and self.bag_closed and not self.node_exits

    @property
    def real_time_factor(self) -> float:
        """Simulated over wall time of the loop alone (:attr:`loop_wall_time`; NaN without)."""
        return self.sim_time / self.loop_wall_time if self.loop_wall_time > 0 else float('nan')

    def summary(self) -> str:
        rt = self.sim_time / self.wall_time if self.wall_time > 0 else float('nan')
        lines = [
            f"run {'completed' if self.completed else 'STOPPED EARLY'}: {self.sim_time:.3f} s "
            f'simulated in {self.wall_time:.2f} s wall ({rt:.2f}x real time; the loop alone, '
            f'first to last state: {self.loop_wall_time:.2f} s, {self.real_time_factor:.2f}x), '
            f'{self.periods} control periods, {self.misses} missed lockstep answers',
            f"bag {'closed' if self.bag_closed else 'NOT CLOSED'}: {self.bag}"
            + (f' ({self.bag_error})' if self.bag_error else ''),
        ]
        if self.mode == 'realtime':
            lines.insert(1, f'real time: {self.late_answers} late answers, {self.skipped_ticks} '
                            f'skipped ticks, {self.lost_periods} lost periods')
        lines += [f'  {topic:28s} {n:8d} messages' for topic, n in sorted(self.counts.items())]
        lines += [f'node {name} exited during the run with status {status}'
                  for name, status in self.node_exits.items()]
        return '\n'.join(lines)


#: Lateral peak friction coefficient of the TNO 205/60 R15 set on a road of friction scale
#: 1: the Magic Formula D/Fz = (a1 Fz + a2)/1000 is 0.907 at 2.2 kN and 0.882 at 3.8 kN. The
#: controller's reference cap is a lateral acceleration: ``controller.mu`` is this times mu
#: (its default, 0.9, is that for mu = 1).
TYRE_PEAK_FRICTION = 0.9
#: The longitudinal peak is higher, D/Fz = (b1 Fz + b2)/1000 = 1.08 at 2.2 kN and 1.05 at
#: 3.8 kN: the allocator's force limit mu Fz is a brake force, so ``allocator.mu`` is this
#: times mu (its default, 1.0, is that for mu = 1; slightly below the peak).
TYRE_BRAKE_FRICTION = 1.0

#: The loop's three nodes by their (default) node names, which are also their console scripts.
NODE_NAMES = ('plant', 'controller', 'allocator')


def overrides_from_flags(args: argparse.Namespace) -> list[str]:
    """``-p name:=value`` pairs for the flags given (None = keep the scenario's value).

    ``--mu`` scales the tyres' peak forces in the plant and tells the controller and the
    allocator the friction each assumes, as their defaults do for mu = 1: the controller the
    lateral peak (:data:`TYRE_PEAK_FRICTION` mu), the allocator a brake-force limit
    (:data:`TYRE_BRAKE_FRICTION` mu). So ``--mu 1.0`` is the default run. Override
    ``controller.mu`` / ``allocator.mu`` after ``--ros-args`` to study a wrong estimate.
    ``--controller pi|none`` without ``--gains`` selects the ``tuned`` preset: the ``paper``
    preset belongs to the Lyapunov law, the baselines run on the capped reference.
    """
    table = (('controller', 'controller.type'), ('gains', 'controller.preset'),
             ('vehicle', 'vehicle.preset'), ('speed_kmh', 'speed.target_kmh'),
             ('amplitude_deg', 'steer.amplitude_deg'), ('mu', 'mu'),
             ('duration', 'duration'), ('mode', 'mode'),
             ('control_period', 'control_period'), ('backend', 'backend'))
    out: list[str] = []
    for attr, name in table:
        value = getattr(args, attr, None)
        if value is not None:
            out += ['-p', f'{name}:={value}']
    if getattr(args, 'mu', None) is not None:
        out += ['-p', f'controller.mu:={round(TYRE_PEAK_FRICTION * args.mu, 6)}',
                '-p', f'allocator.mu:={round(TYRE_BRAKE_FRICTION * args.mu, 6)}']
    if getattr(args, 'controller', None) in ('pi', 'none') and getattr(args, 'gains', None) is None:
        out += ['-p', 'controller.preset:=tuned']
    return out


def mu_flag_range() -> tuple[float, float]:
    """The ``--mu`` values whose road scale (the plant's ``mu``) and friction estimates
    (:data:`TYRE_PEAK_FRICTION` mu, :data:`TYRE_BRAKE_FRICTION` mu) are all within the
    parameters' own ranges, read from their specs."""
    from vsc_allocator.allocation import ALLOCATION_SPECS
    from vsc_controller.node import node_specs
    from vsc_plant.sim import SIM_SPECS

    def spec(specs) -> Any:
        return next(s for s in specs if s.name == 'mu')
    scaled = ((spec(SIM_SPECS), 1.0), (spec(node_specs()), TYRE_PEAK_FRICTION),
              (spec(ALLOCATION_SPECS), TYRE_BRAKE_FRICTION))
    return (max(s.lo / k for s, k in scaled), min(s.hi / k for s, k in scaled))


def check_mu_flag(mu: float | None) -> None:
    """Refuse a ``--mu`` outside :func:`mu_flag_range`, naming the flag (the node's message
    named a parameter the user never set)."""
    if mu is None:
        return
    low, high = mu_flag_range()
    if not low <= mu <= high:
        raise ParameterError(f'--mu {mu:g}: must be in [{low:.4g}, {high:g}] (the plant\'s mu '
                             f'range, and the friction {TYRE_PEAK_FRICTION} mu and '
                             f'{TYRE_BRAKE_FRICTION} mu it gives the controller and the '
                             'allocator within theirs)')


def ros_arguments(scenario: Path, overrides: Sequence[str], extra: Sequence[str]) -> list[str]:
    """The rcl arguments every node gets: scenario file, flag overrides, user's --ros-args."""
    return ['--ros-args', '--params-file', str(scenario), *overrides, *extra]


def default_bag_dir(scenario: str, args: argparse.Namespace) -> Path:
    stamp = dt.datetime.now().strftime('%Y%m%d-%H%M%S-%f')[:-3]
    parts = [Path(scenario).stem, args.controller or '', args.vehicle or '']
    return Path('bags') / 'runs' / '_'.join([stamp] + [p for p in parts if p])


def _node_parameters(node: rclpy.node.Node) -> dict[str, Any]:
    return {name: p.value for name, p in sorted(node._parameters.items())}


def _progress(plant, start: float, duration: float) -> None:
    t = plant.sim.t
    wall = time.monotonic() - start
    total = f'/{duration:.1f}' if duration else ''
    print(f'  t = {t:7.2f}{total} s sim, {wall:6.1f} s wall, {t / max(wall, 1e-9):5.2f}x real time',
          file=sys.stderr, flush=True)


def run_in_process(ros_args: list[str], bag: Path, *, executor: str = 'events',
                   progress_s: float = 5.0, domain_id: int | None = None,
                   compression: str = 'none', bag_writer: str = 'process',
                   writer_cpus: set[int] | None = None) -> RunResult:
    """Build plant, controller, allocator and recorder in this process; spin to the end.
    ``writer_cpus``: the CPUs of the bag writer child (None: this process's)."""
    from vsc_bringup.recorder import Recorder

    result = RunResult(bag=bag, ros_args=ros_args)
    context = rclpy.context.Context()
    rclpy.init(args=ros_args, context=context,
               **({'domain_id': domain_id} if domain_id is not None else {}))
    nodes: list[rclpy.node.Node] = []
    recorder = None
    # From here a signal while building or matching ends the run as one while it steps,
    # and the handlers stay until the bag is closed (a second signal must not cut it).
    with StopOnSignals() as stop:
        try:
            build_nodes(context, nodes, expected_subscribers=3)
            plant = nodes[0]
            stop.on_signal = plant.request_stop
            params = {n.get_name(): _node_parameters(n) for n in nodes}
            recorder = Recorder(bag_dir=bag, context=context, parameters_to_store=params,
                                compression=compression, writer=bag_writer,
                                writer_cpus=writer_cpus)
            ex = make_executor(context, executor)
            for n in (*nodes, recorder):
                ex.add_node(n)
            _wait_for_matches(ex, recorder, plant, should_stop=stop)
            # record after each answer, while the loop waits, not inside its latency
            plant.after_answer = recorder.poll
            start = time.monotonic()
            wall = Clock(clock_type=ClockType.STEADY_TIME)
            timer = plant.create_timer(
                progress_s, lambda: _progress(plant, start, plant.duration),
                clock=wall) if progress_s > 0 else None
            if not stop.requested:
                plant.start()
                spin_until_done(ex, plant.done, context, should_stop=stop)
            if stop.requested:
                print('vsc_run: stopped by a signal; closing the bag', file=sys.stderr)
            result.wall_time = time.monotonic() - start
            if timer is not None:
                timer.cancel()
            # let the answers to the last state reach the recorder
            _drain(ex, recorder)
            result.completed = _completed(
                ended=plant.done.done() and plant.reached_duration,
                until_stopped=plant.duration == 0.0, stopped=stop.requested, stepped=plant.k > 0)
            result.sim_time, result.periods, result.misses = plant.sim.t, plant.k, plant.misses
            result.latencies, result.late_answers = list(plant.latencies), plant.late_answers
            result.skipped_ticks, result.lost_periods = plant.skipped_ticks, plant.lost_periods
            result.mode = plant.mode
            ex.shutdown()
        except (KeyboardInterrupt, ExternalShutdownException):
            pass
        finally:
            if recorder is not None:
                _close_recorder(recorder, result)
            for n in nodes:
                n.destroy_node()
            rclpy.try_shutdown(context=context)
    result.stopped = stop.requested
    return result


def _completed(*, ended: bool, until_stopped: bool, stopped: bool, stepped: bool) -> bool:
    """Whether a run went to its end: the plant ended its ``duration`` with no signal, or,
    with ``duration`` 0 ("until stopped"), a signal ended it once it had stepped."""
    return (ended and not stopped) or (until_stopped and stopped and stepped)


def _close_recorder(recorder, result: RunResult) -> None:
    """Close the bag into ``result`` and destroy the recorder. A bag that failed (its writer
    process died, the disk filled) is reported as not closed, with the reason, and the run's
    clean-up goes on."""
    from vsc_bringup.bag.writer import BagError
    try:
        result.counts = recorder.close()
        result.bag_closed = True
    except BagError as err:
        result.counts = dict(recorder.counts)
        result.bag_error = str(err)
    result.loop_wall_time = _loop_wall_time(recorder)
    recorder.destroy_node()


def build_nodes(context, nodes: list, *, expected_subscribers: int | None = None) -> None:
    """Append plant (not started), controller and allocator, built in ``context``, to
    ``nodes`` (so that the caller destroys what was built if one is refused); then raise
    ParameterError for parameter names given to them that none of them declares (ROS itself
    ignores them: a misspelt gain would silently keep its default)."""
    from vsc_allocator.node import AllocatorNode
    from vsc_controller.node import ControllerNode
    from vsc_plant.node import PlantNode

    overrides = [rclpy.parameter.Parameter('autostart', value=False)]
    if expected_subscribers is not None:
        overrides.append(rclpy.parameter.Parameter('expected_subscribers',
                                                   value=expected_subscribers))
    nodes.append(PlantNode(context=context, parameter_overrides=overrides))
    nodes.append(ControllerNode(context=context))
    nodes.append(AllocatorNode(context=context))
    unknown = unknown_parameter_names(nodes)
    if unknown:
        raise ParameterError(
            f"no node declares the parameter(s) {', '.join(unknown)} (misspelt? the names are "
            "those of the README's parameter tables)")


def check_nodes(ros_args: list[str], domain_id: int | None) -> None:
    """Build the three nodes once with ``ros_args`` in a private context and destroy them:
    what ``--processes`` does before it starts any process, so that a refused value or a name
    no node declares ends ``vsc_run`` with status 2 as in one process. Their start-up lines
    are held back (the nodes' own processes log them); warnings and errors still show."""
    from rclpy.logging import LoggingSeverity, get_logger_level, set_logger_level
    context = rclpy.context.Context()
    rclpy.init(args=ros_args, context=context,
               **({'domain_id': domain_id} if domain_id is not None else {}))
    nodes: list[rclpy.node.Node] = []
    levels = {name: get_logger_level(name) for name in NODE_NAMES}
    try:
        for name in NODE_NAMES:
            set_logger_level(name, LoggingSeverity.WARN)
        build_nodes(context, nodes)
    finally:
        for n in nodes:
            n.destroy_node()
        rclpy.try_shutdown(context=context)
        for name, level in levels.items():
            set_logger_level(name, level)


def _loop_wall_time(recorder) -> float:
    """Wall seconds between the first and the last ``/clock`` recorded (their DDS source
    timestamps, taken by the plant's process when it published them)."""
    from vsc_plant import interface as itf
    span = recorder.source_time_span(itf.CLOCK)
    return 0.0 if span is None else max(span[1] - span[0], 0) * 1e-9


def recorder_matched(recorder, *, only: Sequence[str] | None = None,
                     ignore: Sequence[str] = ()) -> bool:
    """Every recorded topic (or those in ``only``) has at least one publisher matched."""
    for sub in recorder.recorded_subscriptions:
        name = sub.topic_name
        if name in ignore or (only is not None and name not in only):
            continue
        if sub.get_publisher_count() == 0:
            return False
    return True


def _wait_for_matches(ex, recorder, plant, timeout: float = 15.0,
                      should_stop: Callable[[], bool] = lambda: False) -> None:
    """Spin until every recorded topic (but /diagnostics) has its publisher matched."""
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if recorder_matched(recorder, ignore=('/diagnostics',)) and plant.peers_ready() \
                or should_stop():
            return
        ex.spin_once(timeout_sec=0.01)
    print('vsc_run: not every topic matched within '
          f'{timeout:.0f} s; starting anyway', file=sys.stderr)


def _drain(ex, recorder, timeout: float = 1.0) -> None:
    """Spin (at most ``timeout``) until the answers to the last published state are recorded."""
    deadline = time.monotonic() + timeout
    from vsc_plant import interface as itf
    answers = (itf.WRENCH, itf.REFERENCE, itf.ESTIMATE, itf.BRAKE_TORQUE, itf.ALLOCATOR_MOMENT)
    never = rclpy.task.Future()
    while True:
        recorder.poll()
        counts = recorder.counts
        states = counts.get(itf.ODOM, 0)
        if states > 0 and all(counts.get(topic, 0) >= states for topic in answers):
            return
        if time.monotonic() >= deadline:
            return
        ex.spin_until_future_complete(never, timeout_sec=0.01)


def _executable(name: str) -> list[str]:
    """The console script ``name`` next to this interpreter, on PATH, or via the module."""
    here = Path(sys.executable).parent / name
    if here.exists():
        return [str(here)]
    found = shutil.which(name)
    if found:
        return [found]
    module = {'plant': 'vsc_plant.node', 'controller': 'vsc_controller.node',
              'allocator': 'vsc_allocator.node'}[name]
    return [sys.executable, '-c', f'import sys; from {module} import main; sys.exit(main())']


def run_processes(ros_args: list[str], bag: Path, *, progress_s: float = 5.0,
                  domain_id: int | None = None, compression: str = 'none',
                  executor: str = 'events', bag_writer: str = 'process') -> RunResult:
    """Each node in its own process, the recorder in this one."""
    from vsc_bringup.bag.reader import read_metadata_yaml  # noqa: F401  (import check)
    from vsc_bringup.recorder import Recorder
    from vsc_plant import interface as itf

    check_nodes(ros_args, domain_id)
    env = local_environment(dict(os.environ))
    env['VSC_EXECUTOR'] = executor
    env[NAMES_CHECKED_ENV] = '1'      # checked above, against all three nodes
    if domain_id is not None:
        env['ROS_DOMAIN_ID'] = str(domain_id)
    result = RunResult(bag=bag, ros_args=ros_args)
    procs: dict[str, subprocess.Popen] = {}
    context = rclpy.context.Context()
    rclpy.init(args=ros_args, context=context,
               **({'domain_id': domain_id} if domain_id is not None else {}))
    recorder = None
    # From here no node outlives a signal, even in start-up, and the handlers stay until the
    # bag is closed (a second signal must not cut it).
    with StopOnSignals() as stop:
        try:
            recorder = Recorder(bag_dir=bag, context=context, compression=compression,
                                writer=bag_writer,
                                parameters_to_store={'ros_args': ros_args, 'processes': True})
            ex = make_executor(context, executor)
            ex.add_node(recorder)
            start = time.monotonic()
            commands = {name: _executable(name) + ros_args for name in ('controller', 'allocator')}
            for name, cmd in commands.items():
                procs[name] = _start(name, cmd, env)
            # start the plant only once the recorder hears the controller and allocator
            deadline = time.monotonic() + 20.0
            while time.monotonic() < deadline and not stop.requested and not recorder_matched(
                    recorder, only=(itf.WRENCH, itf.REFERENCE, itf.ESTIMATE, itf.BRAKE_TORQUE)):
                ex.spin_once(timeout_sec=0.02)
            if stop.requested:
                raise KeyboardInterrupt     # the finally below ends the two nodes started
            procs['plant'] = _start('plant', _executable('plant') + ros_args
                                    + ['-p', 'expected_subscribers:=3'], env)
            # a bag alone says how it was made: every node's parameters, from its services
            stored: dict[str, Any] = {'ros_args': ros_args, 'processes': True}
            for name in NODE_NAMES:
                params = None if stop.requested else fetch_parameters(recorder, ex, name)
                if params is not None:
                    stored[name] = params
                else:
                    print(f'vsc_run: could not read the parameters of {name}', file=sys.stderr)
            recorder.store_parameters(stored)
            last = time.monotonic()
            never = rclpy.task.Future()
            while procs['plant'].poll() is None and context.ok() and not stop.requested:
                # spin in slices (spin_once would handle one message per call and fall behind)
                ex.spin_until_future_complete(never, timeout_sec=0.05)
                for name, cmd in commands.items():
                    status = procs[name].poll()
                    if status is not None and name not in result.node_exits \
                            and not stop.requested:       # (Ctrl-C signals them too)
                        result.node_exits[name] = status
                        _report_exit(name, status, cmd, env)
                if progress_s > 0 and time.monotonic() - last > progress_s:
                    last = time.monotonic()
                    counts = recorder.counts
                    print(f'  {counts.get(itf.CLOCK, 0)} states recorded, '
                          f'{counts.get(itf.WRENCH, 0)} wrenches, '
                          f'{counts.get(itf.BRAKE_TORQUE, 0)} brake answers, '
                          f'{last - start:6.1f} s wall', file=sys.stderr, flush=True)
            result.wall_time = time.monotonic() - start
            # the answers to the last state, from the other processes: at most 5 s (it returns
            # when they are in; on a loaded machine 1 s lost the last answers now and then)
            _drain(ex, recorder, timeout=5.0)
            result.completed = _completed(
                ended=procs['plant'].poll() == 0,
                until_stopped=float(node_parameter(ros_args, 'duration', 10.0)) == 0.0,
                stopped=stop.requested, stepped=recorder.counts.get(itf.CLOCK, 0) > 0)
            ex.shutdown()
        except (KeyboardInterrupt, ExternalShutdownException):
            pass
        finally:
            for p in procs.values():
                if p.poll() is None:
                    p.send_signal(signal.SIGINT)
            for p in procs.values():
                try:
                    p.wait(timeout=10)
                except subprocess.TimeoutExpired:
                    p.kill()
            if recorder is not None:
                _close_recorder(recorder, result)
            rclpy.try_shutdown(context=context)
    result.stopped = stop.requested
    if recorder is not None:
        result.sim_time, result.periods = simulated_span(recorder.end_messages(itf.CLOCK),
                                                         _control_period(ros_args))
    return result


def simulated_span(clocks: tuple[bytes, bytes] | None, control_period: float
                   ) -> tuple[float, int]:
    """Simulated time [s] and control periods from the first to the last recorded
    ``/clock`` (serialized), by their stamps; (0, 0) without. Not from their count: in real
    time a late tick publishes only the newest state of the periods it integrates."""
    from vsc_bringup.bag.writer import header_stamp_ns
    if clocks is None:
        return 0.0, 0
    first, last = (header_stamp_ns(m) for m in clocks)
    if first is None or last is None:
        return 0.0, 0
    sim_time = max(last - first, 0) * 1e-9
    return sim_time, round(sim_time / control_period)


def _start(name: str, cmd: list[str], env: dict[str, str]) -> subprocess.Popen:
    proc = subprocess.Popen(cmd, env=env)
    print(f'vsc_run: started {name} (pid {proc.pid})', file=sys.stderr, flush=True)
    return proc


def _report_exit(name: str, status: int, cmd: list[str], env: dict[str, str]) -> None:
    """Say that a node died mid-run, what the others do, and how to bring it back."""
    import shlex
    how = f'signal {-status}' if status < 0 else f'status {status}'
    safe = {'controller': 'the allocator releases the brakes after its watchdog_timeout',
            'allocator': 'the plant applies zero brake torque (realtime: after brake_timeout; '
                         'lockstep: a miss per step until the publisher is gone)'}[name]
    domain = env.get('ROS_DOMAIN_ID')
    prefix = f'ROS_DOMAIN_ID={domain} ' if domain is not None else ''
    print(f'vsc_run: {name} exited ({how}) while the plant runs; {safe}. The recording goes '
          f'on. To rejoin, restart it by hand:\n  {prefix}'
          f'ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST {shlex.join(cmd)}',
          file=sys.stderr, flush=True)


def fetch_parameters(node: rclpy.node.Node, executor, target: str,
                     timeout: float = 5.0) -> dict[str, Any] | None:
    """Every parameter of node ``target`` (in another process) through its parameter services.

    None if the services do not answer within ``timeout``.
    """
    from rcl_interfaces.srv import GetParameters, ListParameters
    from rclpy.parameter import parameter_value_to_python

    deadline = time.monotonic() + timeout
    idle = rclpy.task.Future()

    def call(srv_type, name, request):
        # spin in slices, not spin_once: the recorder on this executor must keep up meanwhile
        client = node.create_client(srv_type, f'/{target}/{name}')
        try:
            while not client.service_is_ready():
                if time.monotonic() > deadline:
                    return None
                executor.spin_until_future_complete(idle, timeout_sec=0.02)
            future = client.call_async(request)
            while not future.done():
                if time.monotonic() > deadline:
                    return None
                executor.spin_until_future_complete(future, timeout_sec=0.05)
            return future.result()
        finally:
            node.destroy_client(client)

    listed = call(ListParameters, 'list_parameters', ListParameters.Request())
    if listed is None:
        return None
    names = sorted(listed.result.names)
    got = call(GetParameters, 'get_parameters', GetParameters.Request(names=names))
    if got is None:
        return None
    return {n: parameter_value_to_python(v) for n, v in zip(names, got.values)}


def node_parameter(ros_args: Sequence[str], name: str, default: Any, node: str = '/plant'
                   ) -> Any:
    """The value node ``node`` (its full name) gets for parameter ``name`` (dotted if nested)
    from the ``-p`` and ``--params-file`` arguments of ``ros_args``; ``default`` if none sets it.

    This follows rcl's resolution, as rclpy 7.1.6 applies it (held to a real node's by
    ``test_node_parameter_resolution_is_rcls``): rcl keeps one table of values per node-name
    pattern (``/**``, ``/plant``, ...) in the order the patterns first appear, a later ``-p``
    or file entry overwriting the value in its pattern's table; a node takes the value of
    the last table that matches it and has the parameter. So a file's ``plant:`` section
    after the scenario's ``/**`` file sets the plant's mode, and ``-p mode:=x`` (pattern
    ``/**``) then does not change it, whatever the order. Remappings of node names and
    namespaces (``-r __ns:=``) are not followed.
    """
    import yaml
    tables: dict[str, dict[str, Any]] = {}
    args = list(ros_args)
    for flag, value in zip(args, args[1:]):
        if flag in ('-p', '--param') and ':=' in value:
            key, text = value.split(':=', 1)
            pattern, _, param = key.rpartition(':')
            tables.setdefault(_node_pattern(pattern or '/**'), {})[param] = yaml.safe_load(text)
        elif flag == '--params-file':
            try:
                data = yaml.safe_load(Path(value).read_text())
            except (OSError, yaml.YAMLError):
                continue                    # rcl refuses it when the nodes start
            for pattern, params in _file_tables(data):
                tables.setdefault(pattern, {}).update(params)
    for pattern, params in tables.items():
        if name in params and _matches(pattern, node):
            default = params[name]
    return default


def _node_pattern(text: str) -> str:
    return text if text.startswith('/') else '/' + text


def _file_tables(data: Any, prefix: str = '') -> Iterator[tuple[str, dict[str, Any]]]:
    """(node-name pattern, flat parameters) of a parameter file's mapping, in file order;
    namespaces nest (``/ns: {plant: {ros__parameters: ...}}`` is ``/ns/plant``)."""
    from vsc_bringup.signals import flatten_names
    if not isinstance(data, dict):
        return
    for key, value in data.items():
        if not isinstance(value, dict):
            continue
        pattern = prefix + _node_pattern(str(key))
        if isinstance(value.get('ros__parameters'), dict):
            yield pattern, flatten_names(value['ros__parameters'])
        else:
            yield from _file_tables(value, pattern)


def _matches(pattern: str, node: str) -> bool:
    """rcl's node-name wildcards: ``/**`` any number of name tokens, ``/*`` exactly one."""
    regex = ''.join('(/[^/]+)*' if token == '**' else '/[^/]+' if token == '*'
                    else '/' + re.escape(token) for token in pattern.split('/')[1:])
    return re.fullmatch(regex, node) is not None


def _control_period(ros_args: Sequence[str]) -> float:
    """The control period the nodes were given (flag, user args or scenario, else 1 ms)."""
    return float(node_parameter(ros_args, 'control_period', 0.001))


def _cpu_flag(text: str) -> str | int:
    try:
        return affinity.parse(text)
    except ValueError:
        raise argparse.ArgumentTypeError(
            f"{text!r} is not auto, none or a CPU number") from None


def build_parser() -> argparse.ArgumentParser:
    ap = argparse.ArgumentParser(
        prog='vsc_run', description=__doc__.split('\n\n')[0],
        epilog='Anything after --ros-args goes to every node, e.g. --ros-args -p dt:=0.0005')
    ap.add_argument('--scenario', default='paper_step',
                    help=f"scenario name ({', '.join(scenarios())}) or a parameter file")
    ap.add_argument('--controller', choices=CONTROLLERS, help='controller type')
    ap.add_argument('--gains', choices=('paper', 'tuned'), help='Lyapunov gain preset')
    ap.add_argument('--vehicle', choices=VEHICLES, help='vehicle preset')
    ap.add_argument('--speed-kmh', type=float, help='initial and target speed [km/h]')
    ap.add_argument('--amplitude-deg', type=float,
                    help='steering-wheel amplitude [deg]; negative steers right')
    ap.add_argument('--mu', type=float, help='road friction coefficient')
    ap.add_argument('--duration', type=float, help='simulated time [s]')
    ap.add_argument('--mode', choices=('lockstep', 'realtime'), help='plant stepping mode')
    ap.add_argument('--control-period', type=float, help='control period [s] (multiple of dt)')
    ap.add_argument('--backend', choices=BACKENDS,
                    help="plant RK4 step: python (the reference) or numba (compiled, the same "
                         "results)")
    ap.add_argument('--bag', type=Path, help='bag folder (default: a new dated folder under bags/runs/)')
    ap.add_argument('--processes', action='store_true', help='each node in its own process')
    ap.add_argument('--executor', choices=EXECUTORS, default='events',
                    help='executor of every node (default: events, the fastest)')
    ap.add_argument('--progress', type=float, default=5.0, metavar='S',
                    help='print progress every S wall seconds (0: never)')
    ap.add_argument('--domain-id', type=argtypes.domain_id,
                    help=f'ROS domain id, 0-{domains.MAX_ID} (default: ROS_DOMAIN_ID)')
    ap.add_argument('--compression', choices=('none', 'zstd', 'lz4'), default='none',
                    help='MCAP chunk compression of the bag')
    ap.add_argument('--bag-writer', choices=('process', 'inline'), default='process',
                    help='write the bag in a child process (default: another core does the '
                         'MCAP work) or in this one')
    ap.add_argument('--cpu', type=_cpu_flag, default=affinity.AUTO, metavar='auto|none|N',
                    help='pin the one-process loop to a CPU, its bag writer to the others '
                         '(auto, the default: the highest CPU for a real-time run, nothing '
                         'in lockstep; none: never; N: CPU N)')
    return ap


def split_ros_args(argv: Sequence[str]) -> tuple[list[str], list[str]]:
    argv = list(argv)
    if '--ros-args' in argv:
        i = argv.index('--ros-args')
        return argv[:i], argv[i + 1:]
    return argv, []


def run_scenario(argv: Sequence[str]) -> RunResult:
    """Parse ``vsc_run`` arguments and run; raises ParameterError for a refused value."""
    own, extra = split_ros_args(argv)
    args = build_parser().parse_args(own)
    check_mu_flag(args.mu)
    scenario = scenario_path(args.scenario)
    ros_args = ros_arguments(scenario, overrides_from_flags(args), extra)
    bag = args.bag or default_bag_dir(args.scenario, args)
    from vsc_bringup.bag.writer import check_bag_folder
    check_bag_folder(bag)             # refused before any node is built
    writer = args.bag_writer
    realtime = node_parameter(ros_args, 'mode', 'lockstep') == 'realtime'
    try:
        cpu = affinity.choose(args.cpu, realtime=realtime, processes=args.processes)
    except ValueError as err:
        raise ParameterError(f'--cpu {args.cpu}: {err}') from None
    claim = _hold_domain(args.domain_id)
    try:
        if args.processes:
            return run_processes(ros_args, bag, progress_s=args.progress,
                                 domain_id=args.domain_id, compression=args.compression,
                                 executor=args.executor, bag_writer=writer)
        with affinity.pinned(cpu) as helper_cpus:
            if helper_cpus is not None:
                where = (', '.join(map(str, sorted(helper_cpus))) if writer == 'process'
                         else '') or 'the same CPU'
                print(f'vsc_run: the loop runs on CPU {cpu}, its bag writer on {where} '
                      f'(--cpu {args.cpu}; none: not pinned)', file=sys.stderr)
            return run_in_process(ros_args, bag, executor=args.executor,
                                  progress_s=args.progress, domain_id=args.domain_id,
                                  compression=args.compression, bag_writer=writer,
                                  writer_cpus=helper_cpus or None)
    finally:
        if claim is not None:
            claim.release()


def _hold_domain(domain_id: int | None) -> domains.Domain | None:
    """Hold the run's ROS domain (``--domain-id``, else ``ROS_DOMAIN_ID``; none for DDS's
    default, 0) while it runs, so that tests and benchmarks, which claim theirs, keep off it
    (:mod:`vsc_bringup.domains`). If another run of the project holds it, say so: the two
    runs would answer each other's messages."""
    if domain_id is None:
        try:
            domain_id = int(os.environ.get('ROS_DOMAIN_ID', '').strip() or 0)
        except ValueError:
            return None                   # rclpy says what is wrong with it
    if domain_id <= 0:
        return None
    claim = domains.hold(domain_id)
    if claim is None:
        print(f'vsc_run: ROS domain {domain_id} is in use by another run of this project on '
              'this machine (a test, a benchmark, another vsc_run): the two would answer '
              "each other's messages", file=sys.stderr)
    return claim


def main(argv: Sequence[str] | None = None) -> int:
    local_environment(os.environ)
    from vsc_bringup.bag.writer import BagError
    try:
        result = run_scenario(sys.argv[1:] if argv is None else argv)
    except (ParameterError, BagError, OSError, RCLError) as err:
        # a refused parameter, rcl's refusal of the --ros-args (a malformed -p, a params file
        # missing or not YAML), or a bag folder that is not empty, not writable or full:
        # said before anything runs
        print(f'vsc_run: {one_line(err)}', file=sys.stderr)
        return 2
    print(result.summary())
    return 0 if result.ok else 1


if __name__ == '__main__':
    raise SystemExit(main())
