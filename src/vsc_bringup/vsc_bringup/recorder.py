"""The recorder node: every topic of the stack into a rosbag2 MCAP bag, without deserializing.

:class:`Recorder` subscribes to each topic with ``raw=True`` (it takes the CDR bytes) and with
the stack's QoS (:data:`vsc_plant.ros_common.STREAM_QOS`: reliable, volatile; the recorder's
own queue is :data:`RECORDER_DEPTH` deep, so that a briefly late recorder loses nothing), and
hands the bytes to :class:`vsc_bringup.bag.BagWriter`. Nothing is deserialized on the hot path.

Polled, not called back: the subscriptions belong to a second node, ``<name>_tap``, that no
executor spins, so messages wait in the DDS queue until :meth:`Recorder.poll` takes them all
(topic by topic, each in arrival order). The recorder's own steady timer polls every
``poll_period_s`` (10 ms); ``vsc_run`` also polls after each brake answer, so that in a
one-process loop the recording happens while the loop waits for its next tick instead of
between the nodes' callbacks. Taking a waiting message costs about 2 us here against about
5 us for an executor callback (measured on the project's machine with rclpy 7.1.6).

Log time: each message's own header stamp (simulation time), read from the CDR bytes by
:func:`vsc_bringup.bag.header_stamp_ns`: every recorded type starts with a
``std_msgs/Header`` or is ``rosgraph_msgs/Clock``, so the stamp is the int32 ``sec`` and
uint32 ``nanosec`` right after the 4-byte encapsulation header. The bag's time axis is then
the simulation's, the same for a run played at any speed, and a message is filed at the time
it describes rather than when DDS delivered it. When the bytes are too short or the
encapsulation is not recognised, or for a topic whose type does not start with a stamp
(:func:`vsc_bringup.bag.schema.starts_with_stamp`), the stamp of the message recorded last is
used instead (the bag's time axis stays one; its own clock, wall time unless
``use_sim_time``, would put a simulation's bag 56 years long), or before any stamped message
the recorder's own clock (``get_clock()``, read when the message is taken); such messages are
counted in :attr:`Recorder.fallback_counts`. So is a message stamped more than
:data:`AHEAD_OF_CLOCK_NS` (1 s) past the last ``/clock`` recorded: a publisher on another
clock, or a corrupt stamp (one message stamped in 2038 made a bag 68 years long), and a
``/clock`` more than :data:`CLOCK_JUMP_NS` (an hour) past the last one. The
recorder records bytes as they come, decodable or not; the project's readers skip, and
count, those that do not decode (:func:`vsc_bringup.bag.reader.read_with_mcap`).
The publish time stored is the same stamp. (Taking a message also gives its DDS source
timestamp, but that is wall time, and the bag's time axis is the simulation's. The recorder
keeps those of each topic's first and last message: :meth:`Recorder.source_time_span`; and
the two messages themselves: :meth:`Recorder.end_messages`.)

Crash safety: chunks are flushed and fsync-ed about every ``flush_period_s`` (on writes, and
by a steady-clock timer when a stream goes idle); after SIGKILL, ``vsc_bag recover`` gets
every message written before the last flush. SIGINT/SIGTERM (context shutdown) end
:func:`main` normally, and the bag is closed with its summary and ``metadata.yaml``.

The bag also stores how the run was made: metadata record ``vsc_run`` with ``parameters``
(YAML of ``parameters_to_store``, e.g. every node's parameters), ``version``, ``recorder``
(the recorder's own settings), ``started`` and ``command``.

Run alone: ``python -m vsc_bringup.recorder --bag DIR`` records until SIGINT/SIGTERM.
"""
from __future__ import annotations

import argparse
import datetime as _dt
import functools
import importlib
import sys
from pathlib import Path
from typing import Any, Callable, Mapping, Sequence

import rclpy
import yaml
from rclpy.clock import Clock, ClockType
from rclpy.executors import ExternalShutdownException
from rclpy.node import Node
from rclpy.qos import QoSProfile

from vsc_plant import interface
from vsc_plant.ros_common import STREAM_QOS, make_executor, spin_until_done

from .bag.schema import starts_with_stamp
from .bag.writer import (DEFAULT_CHUNK_SIZE, RUN_METADATA_NAME, BagError, BagFolderError,
                         BagWriteError, BagWriter, header_stamp_ns, software_version)
from .bag.writer_process import BagWriterProcess

__all__ = ['DEFAULT_TOPICS', 'Recorder', 'message_class', 'main']

#: A message stamped more than this past the last ``/clock`` recorded is not of the run's
#: time (a publisher on another clock, a corrupt stamp): filed at the last stamp instead.
AHEAD_OF_CLOCK_NS = 1_000_000_000
#: A ``/clock`` more than this past the last one is no clock of the run (a corrupt or foreign
#: one): filed at the last stamp and counted, and the time axis stays where it was.
CLOCK_JUMP_NS = 3600 * 1_000_000_000

#: Every topic of the stack (vsc_plant.interface) and its type.
DEFAULT_TOPICS: dict[str, str] = {
    interface.CLOCK: 'rosgraph_msgs/msg/Clock',
    interface.ODOM: 'nav_msgs/msg/Odometry',
    interface.IMU: 'sensor_msgs/msg/Imu',
    interface.JOINT_STATES: 'sensor_msgs/msg/JointState',
    interface.WRENCH: 'geometry_msgs/msg/WrenchStamped',
    interface.REFERENCE: 'geometry_msgs/msg/TwistStamped',
    interface.ESTIMATE: 'geometry_msgs/msg/Vector3Stamped',
    interface.BRAKE_TORQUE: 'sensor_msgs/msg/JointState',
    interface.ALLOCATOR_MOMENT: 'geometry_msgs/msg/Vector3Stamped',
    interface.DIAGNOSTICS: 'diagnostic_msgs/msg/DiagnosticArray',
    # ROS's own record of every parameter set, run-time changes included (stamped with the
    # node's clock): with it the bag says how the run was made after its start too
    interface.PARAMETER_EVENTS: 'rcl_interfaces/msg/ParameterEvent',
}


#: How a Recorder writes its bag: in its own process, or in a child process.
WRITERS = {'inline': BagWriter, 'process': BagWriterProcess}


def message_class(type_name: str) -> type:
    """The Python message class of ``pkg/msg/Type`` (or ``pkg/Type``)."""
    parts = type_name.split('/')
    if len(parts) == 2:
        parts = [parts[0], 'msg', parts[1]]
    if len(parts) != 3 or not all(parts):
        raise ValueError(f'message type {type_name!r} is not of the form pkg/msg/Type')
    module = importlib.import_module(f'{parts[0]}.{parts[1]}')
    try:
        return getattr(module, parts[2])
    except AttributeError:
        raise ValueError(f'no message type {type_name!r}') from None


def _plain(value: Any) -> Any:
    """Something yaml.safe_dump accepts: numpy scalars and arrays, tuples, paths, ... made plain."""
    if isinstance(value, Mapping):
        return {str(k): _plain(v) for k, v in value.items()}
    if isinstance(value, (list, tuple, set, frozenset)):
        return [_plain(v) for v in value]
    if value is None or isinstance(value, (bool, int, float, str)):
        return value
    if hasattr(value, 'tolist'):          # numpy scalar or array
        return _plain(value.tolist())
    return str(value)


class Recorder(Node):
    """Record topics to a bag folder (see the module docstring).

    :param topics: topic -> ``pkg/msg/Type``; default :data:`DEFAULT_TOPICS`.
    :param bag_dir: the bag folder; must not exist or be empty (refused with
        :class:`~vsc_bringup.bag.BagFolderError` otherwise, before anything is subscribed).
    :param parameters_to_store: stored in the bag (``vsc_run`` / ``parameters``), e.g.
        ``{'plant': {...}, 'controller': {...}}``.
    :param qos: subscription QoS, one for all topics or per topic; default STREAM_QOS.
    :param on_flush: called (in the executor thread) after each fsync with the number of
        messages now on disk.
    :param writer: ``inline`` (the bag is written in this process) or ``process`` (written by
        a child process on another core: :class:`~vsc_bringup.bag.writer_process.BagWriterProcess`;
        what ``vsc_run`` uses).
    :param writer_cpus: the CPUs of the ``process`` writer's child (None: this process's);
        ``vsc_run`` keeps it off the CPU a pinned loop runs on (:mod:`vsc_bringup.affinity`).
    :param poll_period_s: period of the timer that calls :meth:`poll` [s, steady clock].
    """

    def __init__(self, topics: Mapping[str, str] | None = None, *, bag_dir: Path | str,
                 context: rclpy.context.Context | None = None, node_name: str = 'vsc_recorder',
                 parameters_to_store: Mapping[str, Any] | None = None,
                 qos: QoSProfile | Mapping[str, QoSProfile] | None = None,
                 chunk_size: int = DEFAULT_CHUNK_SIZE, flush_period_s: float = 1.0,
                 on_flush: Callable[[int], None] | None = None, compression: str = 'none',
                 writer: str = 'inline', writer_cpus: set[int] | None = None,
                 poll_period_s: float = 0.01, **node_kwargs: Any) -> None:
        super().__init__(node_name, context=context, **node_kwargs)
        self._topics = dict(DEFAULT_TOPICS if topics is None else topics)
        self._qos = {name: self._qos_for(qos, name) for name in self._topics}
        classes = {name: message_class(type_name) for name, type_name in self._topics.items()}
        self.version = software_version()
        if writer not in WRITERS:
            super().destroy_node()
            raise ValueError(f"writer must be one of {', '.join(WRITERS)}, got {writer!r}")
        placed = {'cpus': writer_cpus} if writer == 'process' and writer_cpus else {}
        try:
            self._writer = WRITERS[writer](Path(bag_dir), chunk_size=chunk_size,
                                           flush_period_s=flush_period_s, on_flush=on_flush,
                                           compression=compression,
                                           custom_data={'vsc_version': self.version},
                                           **placed)
        except BaseException:
            super().destroy_node()
            raise
        self.bag_dir = self._writer.path
        self.fallback_counts: dict[str, int] = {name: 0 for name in self._topics}
        self._last_stamp: list[int | None] = [None]
        self._last_clock: list[int | None] = [None]     # the /clock recorded last [ns]
        self._closed = False
        try:
            for name, type_name in self._topics.items():
                self._writer.add_topic(name, type_name, self._qos[name])
            self._settings = {
                'node': self.get_fully_qualified_name(), 'bag_dir': str(self.bag_dir),
                'topics': dict(self._topics), 'chunk_size': chunk_size,
                'flush_period_s': flush_period_s, 'writer': writer,
                'log_time': 'header stamp (CDR), unless more than 1 s past the last '
                            '/clock; else the last stamp recorded, or the recorder clock '
                            'before any'}
            self.store_parameters(parameters_to_store or {})
        except BaseException:
            self._writer.close()
            super().destroy_node()
            raise
        # The subscriptions live on a second node that no executor spins: their messages wait
        # in DDS's queue (RECORDER_DEPTH) until poll() takes them (module docstring).
        self._tap = Node(f'{node_name}_tap', context=context, namespace=self.get_namespace(),
                         start_parameter_services=False, enable_rosout=False)
        self._subscriptions_made = [
            self._tap.create_subscription(classes[name], name, _never_called,
                                          _deep(self._qos[name]), raw=True)
            for name in self._topics]
        # topic -> the first and the last message poll() took: [DDS source timestamp of the
        # first, of the last, the first's bytes, the last's] (None before the first)
        self._ends: dict[str, list] = {name: [None, None, None, None] for name in self._topics}
        self._taps = [(functools.partial(sub.handle.take_message, sub.msg_type, True),
                       self._callback(name), self._ends[name])
                      for sub, name in zip(self._subscriptions_made, self._topics)]
        steady = Clock(clock_type=ClockType.STEADY_TIME)
        self._poll_timer = self.create_timer(poll_period_s, self.poll, clock=steady)
        self._flush_timer = self.create_timer(
            max(flush_period_s, 0.05), self._writer.maybe_flush, clock=steady)
        self.get_logger().info(f'recording {len(self._topics)} topics to {self.bag_dir}')

    @staticmethod
    def _qos_for(qos: QoSProfile | Mapping[str, QoSProfile] | None, name: str) -> QoSProfile:
        if qos is None:
            return STREAM_QOS
        if isinstance(qos, Mapping):
            return qos.get(name, STREAM_QOS)
        return qos

    def _callback(self, topic: str) -> Callable[[bytes], None]:
        write = self._writer.write
        now = self.get_clock().now
        fallbacks = self.fallback_counts
        last = self._last_stamp            # [the stamp recorded last], shared by the topics
        clock = self._last_clock           # [the /clock recorded last]

        def fallback() -> int:
            fallbacks[topic] += 1
            return last[0] if last[0] is not None else max(now().nanoseconds, 0)

        if not starts_with_stamp(self._topics[topic]):
            def on_unstamped(data: bytes) -> None:
                write(topic, data, fallback())
            return on_unstamped

        if topic == interface.PARAMETER_EVENTS:
            # stamped with each node's clock, which before use_sim_time takes effect is the
            # wall clock (a node declaring its parameters as the recording starts): filed at
            # the last stamp recorded, 0 before any; the stamp stays in the message
            def on_event(data: bytes) -> None:
                write(topic, data, last[0] if last[0] is not None else 0)
            return on_event

        if topic == interface.CLOCK:       # the time axis itself: taken as it comes, going back
            def on_clock(data: bytes) -> None:    # (a new run) or on, but not an hour ahead
                stamp = header_stamp_ns(data)
                if stamp is None or (clock[0] is not None and stamp - clock[0] > CLOCK_JUMP_NS):
                    stamp = fallback()
                else:
                    last[0] = clock[0] = stamp
                write(topic, data, stamp)
            return on_clock

        def on_message(data: bytes) -> None:
            stamp = header_stamp_ns(data)
            if stamp is None or (clock[0] is not None and stamp - clock[0] > AHEAD_OF_CLOCK_NS):
                stamp = fallback()
            else:
                last[0] = stamp
            write(topic, data, stamp)

        return on_message

    # --------------------------------------------------------------------------- public

    def poll(self) -> int:
        """Take every message that has arrived on the recorded topics and write it, topic by
        topic in arrival order; returns how many. The recorder's timer calls this every
        ``poll_period_s``; call it more often to record at a moment of your choosing (as
        ``vsc_run`` does after each brake answer). Call it from the executor's thread."""
        if self._closed:
            return 0
        n = 0
        for take, record, ends in self._taps:
            got = take()
            if got is None:
                continue
            if ends[0] is None:
                ends[0], ends[2] = got[1]['source_timestamp'], got[0]
            while got is not None:
                record(got[0])
                n += 1
                last = got
                got = take()
            ends[1], ends[3] = last[1]['source_timestamp'], last[0]
        return n

    def source_time_span(self, topic: str) -> tuple[int, int] | None:
        """DDS source timestamps [ns, the publisher's system clock] of the first and the last
        message recorded on ``topic``, or None before the first (and for a topic it does not
        record). ``vsc_run`` times the loop with those of ``/clock``: from the first state
        published to the last, in whatever process the plant runs, without start-up or
        shutdown."""
        first, last = self._ends.get(topic, (None, None))[:2]
        return None if first is None else (first, last)

    def end_messages(self, topic: str) -> tuple[bytes, bytes] | None:
        """The serialized first and last message recorded on ``topic``, or None before the
        first (and for a topic it does not record). ``vsc_run --processes`` takes the
        simulated time of a run from the stamps of the first and the last ``/clock``."""
        ends = self._ends.get(topic)
        return None if ends is None or ends[2] is None else (ends[2], ends[3])

    @property
    def recorded_subscriptions(self) -> list:
        """The subscriptions of the recorded topics (on the recorder's tap node)."""
        return list(self._subscriptions_made)

    def store_parameters(self, parameters: Mapping[str, Any]) -> None:
        """Write (again) the ``vsc_run`` record; readers take the last one."""
        self._writer.add_metadata(RUN_METADATA_NAME, {
            'parameters': yaml.safe_dump(_plain(parameters), sort_keys=True),
            'version': self.version,
            'recorder': yaml.safe_dump(_plain(self._settings), sort_keys=False),
            'started': _dt.datetime.now(_dt.timezone.utc).isoformat(timespec='seconds'),
            'command': ' '.join(sys.argv),
        })

    @property
    def topics(self) -> dict[str, str]:
        """Recorded topics and their types."""
        return dict(self._topics)

    @property
    def counts(self) -> dict[str, int]:
        """Messages recorded so far, per topic."""
        return self._writer.counts

    @property
    def message_count(self) -> int:
        """Messages recorded so far, all topics."""
        return self._writer.message_count

    @property
    def closed(self) -> bool:
        """True once the bag is closed."""
        return self._closed

    def summary(self) -> str:
        """One line per topic: count (and fallback stamps, if any)."""
        lines = [f'bag {self.bag_dir}: {self.message_count} messages']
        for name, count in self.counts.items():
            extra = (f' ({self.fallback_counts[name]} without a stamp of their own)'
                     if self.fallback_counts.get(name) else '')
            lines.append(f'  {name}: {count}{extra}')
        return '\n'.join(lines)

    def close(self) -> dict[str, int]:
        """Stop recording and finish the bag (summary, metadata.yaml); returns the counts.

        Call it from the executor's thread or after spinning stopped. Idempotent.
        """
        if self._closed:
            return self.counts
        try:
            self.poll()                 # what has arrived is recorded
        finally:
            self._closed = True
            self._taps = []
            for sub in self._subscriptions_made:
                self._tap.destroy_subscription(sub)
            self._subscriptions_made = []
            self.destroy_timer(self._poll_timer)
            self.destroy_timer(self._flush_timer)
            self._writer.close()
        return self.counts

    def destroy_node(self) -> None:
        """Close the bag, then destroy the node (and its tap node)."""
        try:
            self.close()
        finally:
            self._tap.destroy_node()
            super().destroy_node()


#: Queue depth of the recorder's own subscriptions: a second of messages at 1 kHz, so that a
#: recorder that is briefly late (another process on a loaded machine) loses nothing. Depth
#: does not affect QoS matching; the bag stores the publishers' profile (STREAM_QOS).
RECORDER_DEPTH = 1000


def _never_called(data: bytes) -> None:
    """The tap subscriptions' callback: no executor spins the tap node (Recorder.poll)."""
    raise AssertionError('the recorder tap node must not be spun')


def _deep(qos: QoSProfile) -> QoSProfile:
    from rclpy.qos import HistoryPolicy
    if qos.history == HistoryPolicy.KEEP_ALL or qos.depth >= RECORDER_DEPTH:
        return qos
    return QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=RECORDER_DEPTH,
                      reliability=qos.reliability, durability=qos.durability,
                      deadline=qos.deadline, lifespan=qos.lifespan, liveliness=qos.liveliness,
                      liveliness_lease_duration=qos.liveliness_lease_duration)


def _parse_topics(items: Sequence[str] | None) -> dict[str, str] | None:
    if not items:
        return None
    topics: dict[str, str] = {}
    for item in items:
        name, sep, type_name = item.partition(':')
        if not sep:
            if name not in DEFAULT_TOPICS:
                raise SystemExit(f'--topic {item}: give NAME:pkg/msg/Type for a topic '
                                 'outside the stack')
            type_name = DEFAULT_TOPICS[name]
        topics[name] = type_name
    return topics


def main(argv: Sequence[str] | None = None) -> int:
    """Record until SIGINT/SIGTERM, then close the bag. Exit status 0, 1 on a bag error."""
    parser = argparse.ArgumentParser(prog='python -m vsc_bringup.recorder',
                                     description='Record the VSC topics to a rosbag2 MCAP bag.')
    parser.add_argument('--bag', required=True, type=Path, help='new (or empty) bag folder')
    parser.add_argument('--topic', action='append', metavar='NAME[:TYPE]',
                        help='record only these topics (repeat); default: all of the stack')
    parser.add_argument('--store-params', type=Path, metavar='YAML',
                        help='a YAML file of run parameters to store in the bag')
    parser.add_argument('--chunk-size', type=int, default=DEFAULT_CHUNK_SIZE)
    parser.add_argument('--flush-period', type=float, default=1.0, metavar='S')
    parser.add_argument('--executor', choices=('events', 'single'), default='events')
    args, ros_args = parser.parse_known_args(sys.argv[1:] if argv is None else argv)
    params = {}
    if args.store_params is not None:
        params = yaml.safe_load(args.store_params.read_text(encoding='utf-8')) or {}

    rclpy.init(args=[sys.argv[0], *ros_args])
    status = 0
    recorder: Recorder | None = None
    try:
        recorder = Recorder(_parse_topics(args.topic), bag_dir=args.bag,
                            parameters_to_store=params, chunk_size=args.chunk_size,
                            flush_period_s=args.flush_period)
        executor = make_executor(kind=args.executor)
        executor.add_node(recorder)
        spin_until_done(executor)
    except (BagFolderError, BagWriteError) as err:
        print(f'[vsc_recorder] {err}', file=sys.stderr)
        status = 1
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        if recorder is not None:
            try:
                recorder.destroy_node()
                print(recorder.summary(), file=sys.stderr)
            except BagError as err:
                print(f'[vsc_recorder] {err}', file=sys.stderr)
                status = 1
        rclpy.try_shutdown()
    return status


if __name__ == '__main__':
    sys.exit(main())
