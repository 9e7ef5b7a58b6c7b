"""``vsc_replay``: play a bag back onto ROS topics, or check a controller against a bag.

Two modes.

**Replay** (default): ``vsc_replay BAG [--topics T ...] [--rate R] [--no-clock] [--loop]``
publishes the bag's messages as the serialized bytes that were recorded (nothing is
deserialized), on publishers with the recorded QoS (:func:`map_qos`), at the recorded times
scaled by ``--rate`` (sleep-to-offset on a monotonic clock; ``--rate 0`` publishes as fast as
possible). ``/clock`` from the bag is published too (even when ``--topics`` does not name it;
``--no-clock`` leaves it out), so that nodes with ``use_sim_time`` follow the recorded time.
A keep-last publisher overwrites what a lagging subscriber has not fetched, even when
reliable; ``--depth 0`` (keep all) makes it wait instead, which ``--rate 0`` needs to be
lossless.
Before the first message it waits, at most ``--wait`` seconds, until every published topic
has a subscriber (a message published before the match is lost: volatile durability), then
0.25 s more for the subscribers' side of the match, and otherwise starts anyway, naming the
topics nobody listens to. A topic whose recorded
``topic_type_hash`` differs from the local type's hash is played with a warning (the bytes
may not mean what the local type says). Exit status 0 at the end (and after SIGINT with
``--loop``), 1 when stopped early, 2 for a bad bag or argument.

**Controller regression** (``--regression``): the PLANT's topics of the bag (``/clock``,
``/vsc/odom``, ``/vsc/imu``, ``/vsc/joint_states``) are fed, in lockstep, into a live
``ControllerNode`` and ``AllocatorNode`` built in this process (one executor, a private
context): state k is published only after the five answers to state k-1 (wrench, reference,
estimate, brake torque, achieved yaw moment) have arrived, matched by stamp (bounded wait,
``--step-timeout``). The nodes get the parameters the bag stored for them (``vsc_run``
record, :func:`vsc_bringup.bag.reader.read_run_parameters`), then those of
``--controller-params``/``--allocator-params`` files, then ``-p [NODE:]NAME:=VALUE``
overrides (NODE ``controller`` or ``allocator``; without it, every node whose stored
parameters have the name, or every node when none has it; a name no node declares is
refused). What they publish is compared with what the bag recorded at the same stamps
(:func:`compare_series`); a table gives, per signal, the largest absolute and relative
difference and the stamp where each occurs. Exit status 0 when every signal is within its
tolerance and every recorded stamp was answered, 1 otherwise, 2 for a bad bag, argument or
refused parameter.

Why an unchanged controller must reproduce the bag exactly: in the closed loop the brake
torque reaches the controller only through the plant, and the plant is what is replayed, so
the controller sees the recorded states bit for bit (CDR float64 round-trips exactly), runs
the same code on them in the same order and produces the same float64 outputs; the
allocator likewise gets the same states and (then) the same wrench. The default tolerance
``1e-9`` (absolute, per sample) is therefore only a margin: measured differences for an
unchanged controller are exactly 0 (on the machine and library versions that recorded the
bag; elsewhere a last-bit difference in a math library could appear and be integrated by
the adaptation, for which ``--rel-tolerance`` is the tool). A stored parameter that
selects defaults (``controller.preset``) does not change values the bag stores explicitly;
change those values themselves, or use ``--node-defaults`` to start from the nodes' own
defaults instead of the bag's parameters.

The logic that does not need ROS (bag loading, QoS mapping, timing, signal extraction,
comparison, parameter layering, report text) is in plain functions at the top of this module;
the ROS layer (:func:`play`, :func:`run_regression`, :func:`main`) only wires them to rclpy.
"""
from __future__ import annotations

import argparse
import contextlib
import io
import json
import math
import os
import signal
import statistics
import sys
import threading
import time
from array import array
from collections import Counter, deque
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any, Callable, Iterable, Iterator, Mapping, Sequence

import yaml

from vsc_plant import interface as itf

from . import argtypes
from .bag.reader import mcap_path, read_metadata_yaml, read_run_parameters
from .bag.writer import qos_profiles
from .dds import local_environment
from .run import split_ros_args
from .signals import flatten_names

__all__ = [
    'ReplayError', 'QosSpec', 'BagTopic', 'BagSchedule', 'SignalDiff', 'Comparison',
    'PlayStats', 'RegressionResult', 'DEFAULT_DEPTH', 'PLANT_TOPICS', 'ANSWER_TOPICS',
    'SIGNALS', 'map_qos', 'with_depth', 'read_topics', 'select_topics', 'load_schedule',
    'release_offsets', 'lateness_summary', 'type_hash_warnings', 'group_steps', 'stamp_ns',
    'extract_signals', 'add_samples', 'recorded_series', 'compare_series', 'format_comparison',
    'parse_value', 'parse_override', 'read_params_file', 'layer_parameters', 'parameter_changes',
    'qos_profile', 'stop_on_signals', 'play', 'run_regression', 'recorded_parameter_changes',
    'parameter_value', 'build_parser', 'main',
]

#: Depth given to a recorded history without one (rosbag2 Jazzy records ``unknown``/0).
DEFAULT_DEPTH = 10
#: What the plant publishes: the inputs of a regression, in the plant's publishing order.
PLANT_TOPICS: tuple[str, ...] = (itf.CLOCK, itf.ODOM, itf.IMU, itf.JOINT_STATES)
#: What the controller needs before it answers a stamp.
CONTROLLER_INPUTS: tuple[str, ...] = (itf.ODOM, itf.IMU, itf.JOINT_STATES)
#: The answers of the controller and the allocator to one state.
ANSWER_TOPICS: tuple[str, ...] = (itf.WRENCH, itf.REFERENCE, itf.ESTIMATE, itf.BRAKE_TORQUE,
                                  itf.ALLOCATOR_MOMENT)
NODE_NAMES: tuple[str, ...] = ('controller', 'allocator')
_NS = 1_000_000_000
_INFINITE_SEC = 2_147_483_647        # rmw's "infinite" duration as rosbag2 writes it


class ReplayError(Exception):
    """A bag or an argument that cannot be used (exit status 2)."""


# =================================================================================== QoS

@dataclass(frozen=True)
class QosSpec:
    """The QoS a replay publisher offers, in rmw policy names (no rclpy here).

    Durations in nanoseconds; 0 means "not set" (the rmw default: infinite).
    """

    history: str = 'keep_last'          # keep_last | keep_all
    depth: int = DEFAULT_DEPTH
    reliability: str = 'reliable'       # reliable | best_effort
    durability: str = 'volatile'        # volatile | transient_local
    deadline_ns: int = 0
    lifespan_ns: int = 0
    liveliness: str = 'system_default'  # system_default | automatic | manual_by_topic
    liveliness_lease_ns: int = 0

    def describe(self) -> str:
        """``reliable, volatile, keep_last 10`` (for logs and reports)."""
        hist = f'keep_last {self.depth}' if self.history == 'keep_last' else 'keep_all'
        return f'{self.reliability}, {self.durability}, {hist}'


def with_depth(spec: QosSpec, depth: int | None) -> QosSpec:
    """``spec`` with the history replaced: keep-last ``depth``, keep-all for 0, unchanged
    for None (the ``--depth`` flag)."""
    if depth is None:
        return spec
    if depth < 0:
        raise ReplayError(f'--depth must be >= 0, got {depth}')
    if depth == 0:
        return replace(spec, history='keep_all', depth=max(spec.depth, DEFAULT_DEPTH))
    return replace(spec, history='keep_last', depth=depth)


def _duration_ns(value: Mapping[str, Any] | None) -> int:
    """Nanoseconds of a rosbag2 ``{sec, nsec}``; 0 for unset or infinite."""
    if not value:
        return 0
    sec, nsec = int(value.get('sec', 0)), int(value.get('nsec', 0))
    if sec >= _INFINITE_SEC:
        return 0
    return max(sec * _NS + nsec, 0)


def _agreed(values: Iterable[Any], default: Any) -> Any:
    """The value all offers agree on, else ``default``."""
    found = set(values)
    return found.pop() if len(found) == 1 else default


def map_qos(profiles: Any) -> QosSpec:
    """The QoS to replay a topic with, from the offered profiles the bag recorded.

    ``profiles`` is anything :func:`vsc_bringup.bag.writer.qos_profiles` reads: the channel
    metadata's YAML text, metadata.yaml's list of mappings, or None. Rules, per policy, the
    offer that serves every subscriber of the recorded publishers (rosbag2's player,
    ``Rosbag2QoS::adapt_offer_to_recorded_offers``, takes the recorded offer when all
    publishers offered alike and else its default, reliable and volatile; the two differ only
    for publishers that were all best effort with mixed durability: best effort here,
    reliable there, and either serves their subscribers), plus a real depth:

    - no profile: reliable, volatile, keep-last :data:`DEFAULT_DEPTH`;
    - reliability ``best_effort`` only if every publisher offered it, else ``reliable`` (also
      for ``unknown``/``system_default``/``best_available``): a reliable publisher serves
      reliable and best-effort subscribers alike, a best-effort one only the latter;
    - durability ``transient_local`` only if every publisher offered it, else ``volatile``;
    - history ``keep_all`` only if every publisher offered it; otherwise keep-last with the
      largest recorded depth, or :data:`DEFAULT_DEPTH` when that is 0 (history ``unknown``,
      depth 0 is what Jazzy records, because DDS does not announce a writer's history);
    - deadline, lifespan and liveliness as recorded when all offers agree and the value is
      set (not 0, not infinite), else the rmw default.
    """
    offers = qos_profiles(profiles)
    if not offers:
        return QosSpec()
    reliability = ('best_effort' if all(o['reliability'] == 'best_effort' for o in offers)
                   else 'reliable')
    durability = ('transient_local' if all(o['durability'] == 'transient_local'
                                           for o in offers) else 'volatile')
    if all(o['history'] == 'keep_all' for o in offers):
        history, depth = 'keep_all', max(max(int(o['depth']) for o in offers), DEFAULT_DEPTH)
    else:
        history = 'keep_last'
        depth = max(int(o['depth']) for o in offers) or DEFAULT_DEPTH
    liveliness = _agreed((o['liveliness'] for o in offers), 'system_default')
    if liveliness not in ('automatic', 'manual_by_topic'):
        liveliness = 'system_default'
    return QosSpec(
        history=history, depth=depth, reliability=reliability, durability=durability,
        deadline_ns=_agreed((_duration_ns(o['deadline']) for o in offers), 0),
        lifespan_ns=_agreed((_duration_ns(o['lifespan']) for o in offers), 0),
        liveliness=liveliness,
        liveliness_lease_ns=_agreed(
            (_duration_ns(o['liveliness_lease_duration']) for o in offers), 0))


# ============================================================================== the bag

@dataclass(frozen=True)
class BagTopic:
    """One topic of a bag: type, replay QoS, recorded type hash, message count."""

    name: str
    type: str
    qos: QosSpec
    type_hash: str | None
    message_count: int


#: One message of a schedule: (log time [ns], topic, serialized bytes).
Message = tuple[int, str, bytes]


@dataclass
class BagSchedule:
    """The messages to publish, in log-time order (ties in recording order)."""

    bag: Path
    topics: dict[str, BagTopic]
    messages: list[Message]

    @property
    def start_ns(self) -> int:
        return self.messages[0][0] if self.messages else 0

    @property
    def end_ns(self) -> int:
        return self.messages[-1][0] if self.messages else 0

    @property
    def span_s(self) -> float:
        """Recorded time from the first to the last message [s]."""
        return (self.end_ns - self.start_ns) / _NS

    def counts(self) -> dict[str, int]:
        return dict(Counter(topic for _, topic, _ in self.messages))


def _open_summary(path: Path) -> Any:
    from mcap.reader import make_reader

    with open(path, 'rb') as stream:
        try:
            summary = make_reader(stream).get_summary()
        except Exception as err:  # noqa: BLE001 - any parse failure: say what to do
            summary = None
            reason = str(err)
        else:
            reason = 'no summary section'
    if summary is None:
        raise ReplayError(f'{path}: cannot read the MCAP summary ({reason}); a bag left by a '
                          f'killed recorder can be repaired with `vsc_bag recover {path}`')
    return summary


def _metadata_yaml_topics(bag: Path) -> dict[str, Mapping[str, Any]]:
    """metadata.yaml's topic entries by name ({} when there is no metadata.yaml)."""
    folder = bag if bag.is_dir() else bag.parent
    if not (folder / 'metadata.yaml').is_file():
        return {}
    try:
        info = read_metadata_yaml(folder)
    except (OSError, yaml.YAMLError, KeyError, TypeError):
        return {}
    out: dict[str, Mapping[str, Any]] = {}
    for entry in info.get('topics_with_message_count') or []:
        meta = entry.get('topic_metadata') or {}
        if meta.get('name'):
            out[meta['name']] = meta
    return out


def read_topics(bag: Path | str) -> dict[str, BagTopic]:
    """The topics of a bag (folder or .mcap file), from the MCAP summary.

    QoS and type hash from the channel metadata (``offered_qos_profiles``,
    ``topic_type_hash``), else from metadata.yaml (``offered_qos_profiles``,
    ``type_description_hash``); raises :class:`ReplayError` for a file without a summary.
    """
    bag = Path(bag)
    try:
        path = mcap_path(bag)
    except (OSError, yaml.YAMLError, KeyError) as err:
        raise ReplayError(f'{bag}: not a bag ({err})') from None
    if not path.is_file():
        raise ReplayError(f'{bag}: no such bag file {path}')
    summary = _open_summary(path)
    fallback = _metadata_yaml_topics(bag)
    counts = summary.statistics.channel_message_counts if summary.statistics else {}
    out: dict[str, BagTopic] = {}
    for channel in sorted(summary.channels.values(), key=lambda c: c.id):
        schema = summary.schemas.get(channel.schema_id)
        meta = fallback.get(channel.topic, {})
        type_name = schema.name if schema is not None else str(meta.get('type', ''))
        qos_source = channel.metadata.get('offered_qos_profiles')
        if qos_source is None:
            qos_source = meta.get('offered_qos_profiles')
        try:
            qos = map_qos(qos_source)
        except (yaml.YAMLError, TypeError, ValueError, KeyError) as err:
            raise ReplayError(f'{bag}: unreadable QoS of {channel.topic}: {err}') from None
        digest = channel.metadata.get('topic_type_hash') or meta.get('type_description_hash')
        out[channel.topic] = BagTopic(channel.topic, type_name, qos, digest or None,
                                      int(counts.get(channel.id, 0)))
    return out


def select_topics(available: Mapping[str, BagTopic], requested: Sequence[str] | None = None,
                  clock: bool = True) -> list[str]:
    """The topics to publish: all of the bag's but ``/parameter_events`` (or ``requested``),
    plus ``/clock`` unless ``clock`` is False; topics without messages are left out. Unknown
    names raise."""
    if requested:
        unknown = [t for t in requested if t not in available]
        if unknown:
            raise ReplayError(f"topic(s) not in the bag: {', '.join(unknown)} (the bag has: "
                              f"{', '.join(sorted(available))})")
        chosen = list(dict.fromkeys(requested))
    else:
        # not /parameter_events unless named: played, it would announce parameter changes
        # of /controller and /allocator that the live nodes never made
        chosen = [t for t in available if t != itf.PARAMETER_EVENTS]
    if clock and itf.CLOCK in available and itf.CLOCK not in chosen:
        chosen.insert(0, itf.CLOCK)
    if not clock:
        chosen = [t for t in chosen if t != itf.CLOCK]
    return [t for t in chosen if available[t].message_count > 0]


def load_schedule(bag: Path | str, topics: Sequence[str] | None = None,
                  clock: bool = True) -> BagSchedule:
    """Read the chosen topics' messages (raw CDR bytes) into a :class:`BagSchedule`.

    Messages are read in file order and sorted by log time with a stable sort, so that
    messages with equal log times (all messages of one control step) keep the order they
    were recorded in. The whole selection is held in memory.
    """
    from mcap.reader import make_reader

    available = read_topics(bag)
    chosen = select_topics(available, topics, clock)
    messages: list[Message] = []
    if chosen:
        with open(mcap_path(bag), 'rb') as stream:
            reader = make_reader(stream)
            for _schema, channel, message in reader.iter_messages(topics=chosen,
                                                                  log_time_order=False):
                messages.append((message.log_time, channel.topic, bytes(message.data)))
    messages.sort(key=lambda m: m[0])
    return BagSchedule(Path(bag), {t: available[t] for t in chosen}, messages)


# ================================================================================ timing

def release_offsets(log_times_ns: Sequence[int], rate: float) -> list[float]:
    """Wall-clock offsets [s] from the start at which to publish each message.

    ``(t - t_first) / rate``; ``rate`` 0 means as fast as possible (all offsets 0).
    """
    if rate < 0 or not math.isfinite(rate):
        raise ReplayError(f'--rate must be a finite number >= 0, got {rate}')
    if not log_times_ns:
        return []
    if rate == 0:
        return [0.0] * len(log_times_ns)
    t0 = log_times_ns[0]
    scale = 1.0 / (rate * _NS)
    return [(t - t0) * scale for t in log_times_ns]


def lateness_summary(lateness_s: Sequence[float], largest: float | None = None
                     ) -> dict[str, float]:
    """Median, 99th percentile and maximum of publish lateness [s] (empty: {}); ``largest``,
    when given, is the maximum (of more samples than ``lateness_s`` holds)."""
    if not lateness_s:
        return {}
    ordered = sorted(lateness_s)
    p99 = ordered[min(len(ordered) - 1, math.ceil(0.99 * len(ordered)) - 1)]
    top = ordered[-1] if largest is None else max(largest, ordered[-1])
    return {'median': statistics.median(ordered), 'p99': p99, 'max': top}


class LatenessLog:
    """Publish lateness [s] in bounded memory: the newest ``kept`` values (a ring; 2^20, 8 MiB,
    about two minutes of the stack's bags at 9,000 messages/s) for the median and p99, and the
    maximum of all, so that ``--loop`` can run for hours."""

    def __init__(self, kept: int = 1 << 20) -> None:
        self.kept = kept
        self.values = array('d')
        self.count = 0
        self.largest = -math.inf

    def add(self, late: float) -> None:
        if late > self.largest:
            self.largest = late
        if len(self.values) < self.kept:
            self.values.append(late)
        else:
            self.values[self.count % self.kept] = late
        self.count += 1

    def summary(self) -> dict[str, float]:
        return lateness_summary(self.values, self.largest if self.count else None)


# ============================================================================ type hashes

def type_hash_warnings(topics: Iterable[BagTopic],
                       local_hash: Callable[[str], str]) -> list[str]:
    """One warning per topic whose recorded type hash differs from ``local_hash(type)``.

    A topic without a recorded hash is not checked; a type the local installation cannot
    hash gets a warning that says so.
    """
    out: list[str] = []
    for topic in topics:
        if not topic.type_hash:
            continue
        try:
            local = local_hash(topic.type)
        except Exception as err:  # noqa: BLE001 - any lookup failure is only a warning
            out.append(f'{topic.name}: cannot check the type hash of {topic.type} ({err})')
            continue
        if local != topic.type_hash:
            out.append(f'{topic.name}: the bag\'s {topic.type} has type hash '
                       f'{topic.type_hash}, the local one is {local}: the definitions '
                       'differ, subscribers may misread the messages')
    return out


# ============================================================ regression: steps and signals

#: One regression step: (stamp [ns], [(topic, bytes), ...] in recorded order).
Step = tuple[int, list[tuple[str, bytes]]]


def group_steps(messages: Sequence[Message]) -> list[Step]:
    """Group a schedule's messages by log time (= header stamp: one plant state each)."""
    steps: list[Step] = []
    for t, topic, data in messages:
        if steps and steps[-1][0] == t:
            steps[-1][1].append((topic, data))
        else:
            steps.append((t, [(topic, data)]))
    return steps


def stamp_ns(msg: Any) -> int:
    """The stamp of a message (``header.stamp``, or ``clock`` of a Clock) in ns."""
    stamp = msg.clock if hasattr(msg, 'clock') else msg.header.stamp
    return int(stamp.sec) * _NS + int(stamp.nanosec)


def _effort(wheel: str) -> Callable[[Any], float | None]:
    def get(msg: Any) -> float | None:
        names = list(msg.name)
        if wheel not in names:
            return None
        i = names.index(wheel)
        effort = list(msg.effort)
        return float(effort[i]) if i < len(effort) else None
    return get


#: The compared signals: topic -> ((name, meaning, getter), ...). Getters read attributes
#: only, so they work on rclpy messages and on mcap_ros2's decoded ones alike.
SIGNALS: dict[str, tuple[tuple[str, str, Callable[[Any], float | None]], ...]] = {
    itf.WRENCH: (
        ('wrench.force.y', 'Uv [N]', lambda m: m.wrench.force.y),
        ('wrench.torque.z', 'Ur [N m]', lambda m: m.wrench.torque.z)),
    itf.REFERENCE: (
        ('reference.linear.y', 'v_d [m/s]', lambda m: m.twist.linear.y),
        ('reference.angular.z', 'r_d [rad/s]', lambda m: m.twist.angular.z)),
    itf.ESTIMATE: (
        ('estimate.x', 'Cf^ [N/rad]', lambda m: m.vector.x),
        ('estimate.y', 'Cr^ [N/rad]', lambda m: m.vector.y),
        ('estimate.z', 'V [J]', lambda m: m.vector.z)),
    itf.BRAKE_TORQUE: tuple(
        (f'brake_torque.{w}', f'T_{w[-2:]} [N m]', _effort(w)) for w in itf.WHEELS),
    itf.ALLOCATOR_MOMENT: (
        ('yaw_moment.x', 'achieved [N m]', lambda m: m.vector.x),
        ('yaw_moment.y', 'shortfall [N m]', lambda m: m.vector.y),
        ('yaw_moment.z', 'Uv passed [N]', lambda m: m.vector.z)),
}
SIGNAL_TOPIC: dict[str, str] = {name: topic for topic, sigs in SIGNALS.items()
                                for name, _, _ in sigs}
SIGNAL_MEANING: dict[str, str] = {name: meaning for sigs in SIGNALS.values()
                                  for name, meaning, _ in sigs}

#: A time series: stamp [ns] -> value; a set of them by signal name.
Series = dict[int, float]
SeriesSet = dict[str, Series]


def extract_signals(topic: str, msg: Any) -> dict[str, float]:
    """The compared signals of one answer message (absent ones left out)."""
    out: dict[str, float] = {}
    for name, _, get in SIGNALS.get(topic, ()):
        value = get(msg)
        if value is not None:
            out[name] = float(value)
    return out


def add_samples(series: SeriesSet, topic: str, msg: Any) -> tuple[int, int]:
    """Add one message's signals at its stamp; returns (duplicates, conflicts): signals whose
    stamp already had a value (kept out: the first value of a stamp stays), and those of them
    with another value (NaN equal to NaN), which a regression must not pass over: the plant
    and the allocator act on the later message."""
    t = stamp_ns(msg)
    duplicates = conflicts = 0
    for name, value in extract_signals(topic, msg).items():
        values = series.setdefault(name, {})
        if t in values:
            duplicates += 1
            if _difference(values[t], value) != 0.0:
                conflicts += 1
        else:
            values[t] = value
    return duplicates, conflicts


def recorded_series(bag: Path | str, topics: Sequence[str] = ANSWER_TOPICS) -> SeriesSet:
    """The compared signals as the bag recorded them, decoded by ``mcap_ros2`` (a decoder
    independent of the rclpy one the live side uses). Every signal of a recorded topic
    appears, possibly empty."""
    from mcap.reader import make_reader
    from mcap_ros2.decoder import DecoderFactory

    out: SeriesSet = {}
    present = [t for t, info in read_topics(bag).items() if t in topics]
    for topic in present:
        for name, _, _ in SIGNALS.get(topic, ()):
            out.setdefault(name, {})
    if not present:
        return out
    with open(mcap_path(bag), 'rb') as stream:
        reader = make_reader(stream, decoder_factories=[DecoderFactory()])
        for _s, channel, _m, decoded in reader.iter_decoded_messages(topics=present,
                                                                     log_time_order=False):
            add_samples(out, channel.topic, decoded)
    return out


# ============================================================================ comparison

@dataclass
class SignalDiff:
    """How one replayed signal differs from the recorded one.

    ``max_rel`` is ``|replayed - recorded| / |recorded|`` (inf where the recorded value is 0
    and the replayed one is not). A sample passes when
    ``|replayed - recorded| <= tolerance + rel_tolerance * |recorded|``; NaN equals NaN.
    """

    signal: str
    compared: int
    max_abs: float
    max_abs_stamp: int | None
    max_rel: float
    max_rel_stamp: int | None
    violations: int
    missing: int          # recorded stamps the replay did not answer
    extra: int            # replayed stamps the bag does not have
    tolerance: float
    rel_tolerance: float

    @property
    def ok(self) -> bool:
        return self.violations == 0 and self.missing == 0 and self.extra == 0


@dataclass
class Comparison:
    """Per-signal differences; ``ok`` when all signals pass."""

    signals: list[SignalDiff]
    not_compared: list[str] = field(default_factory=list)  # in only one of the two sets

    @property
    def ok(self) -> bool:
        return all(s.ok for s in self.signals) and not self.not_compared

    @property
    def failed(self) -> list[str]:
        """Names of the signals that differ beyond their tolerance (or lack stamps)."""
        return [s.signal for s in self.signals if not s.ok] + list(self.not_compared)

    def by_signal(self) -> dict[str, SignalDiff]:
        return {s.signal: s for s in self.signals}


def _difference(a: float, b: float) -> float:
    if math.isnan(a) or math.isnan(b):
        return 0.0 if math.isnan(a) and math.isnan(b) else math.inf
    if a == b:               # also equal infinities
        return 0.0
    return abs(a - b)


def compare_series(recorded: Mapping[str, Mapping[int, float]],
                   replayed: Mapping[str, Mapping[int, float]], *,
                   tolerance: float = 1e-9, rel_tolerance: float = 0.0,
                   signal_tolerances: Mapping[str, float] | None = None,
                   signals: Sequence[str] | None = None) -> Comparison:
    """Compare two sets of time series (signal -> {stamp ns: value}) stamp by stamp.

    ``tolerance`` is absolute per sample, replaced per signal by ``signal_tolerances``;
    ``rel_tolerance`` adds a part proportional to the recorded value (see
    :class:`SignalDiff`). ``signals`` limits and orders the comparison (default: the
    recorded signals, then any only replayed). A signal present on one side only is listed
    in :attr:`Comparison.not_compared` and makes the comparison fail.
    """
    per_signal = dict(signal_tolerances or {})
    names = list(signals) if signals is not None else (
        list(recorded) + [n for n in replayed if n not in recorded])
    rows: list[SignalDiff] = []
    not_compared: list[str] = []
    for name in names:
        if name not in recorded or name not in replayed:
            if name in recorded or name in replayed:
                not_compared.append(name)
            continue
        rec, rep = recorded[name], replayed[name]
        atol = float(per_signal.get(name, tolerance))
        max_abs, abs_at, max_rel, rel_at = 0.0, None, 0.0, None
        violations = compared = 0
        for t in sorted(rec):
            if t not in rep:
                continue
            compared += 1
            a, b = rep[t], rec[t]
            d = _difference(a, b)
            if d > max_abs:
                max_abs, abs_at = d, t
            if d == 0.0:
                rel = 0.0
            elif b == 0.0 or not math.isfinite(b):
                rel = math.inf
            else:
                rel = d / abs(b)
            if rel > max_rel:
                max_rel, rel_at = rel, t
            if not d <= atol + rel_tolerance * (abs(b) if math.isfinite(b) else 0.0):
                violations += 1                # also when the bound is NaN
        rows.append(SignalDiff(
            signal=name, compared=compared, max_abs=max_abs, max_abs_stamp=abs_at,
            max_rel=max_rel, max_rel_stamp=rel_at, violations=violations,
            missing=sum(1 for t in rec if t not in rep),
            extra=sum(1 for t in rep if t not in rec),
            tolerance=atol, rel_tolerance=rel_tolerance))
    return Comparison(rows, not_compared)


def _stamp_text(t: int | None) -> str:
    return '-' if t is None else f'{t / _NS:.3f}'


def format_comparison(comparison: Comparison, *, title: str = '') -> str:
    """The comparison as a table: one row per signal, largest absolute and relative
    difference with the stamp [s] of each, the tolerance, and the verdict."""
    head = (f"{'signal':24s} {'meaning':16s} {'n':>6s} {'max |diff|':>11s} {'at t [s]':>9s} "
            f"{'max rel':>10s} {'at t [s]':>9s} {'tolerance':>12s}  result")
    lines = [title] if title else []
    lines += [head, '-' * len(head)]
    for s in comparison.signals:
        tol = f'{s.tolerance:.0e}' + (f'+{s.rel_tolerance:.0e}r' if s.rel_tolerance else '')
        if s.ok:
            verdict = 'ok'
        else:
            parts = []
            if s.violations:
                parts.append(f'{s.violations} beyond')
            if s.missing:
                parts.append(f'{s.missing} unanswered')
            if s.extra:
                parts.append(f'{s.extra} extra')
            verdict = 'DIFFERS (' + ', '.join(parts) + ')'
        lines.append(
            f'{s.signal:24s} {SIGNAL_MEANING.get(s.signal, ""):16s} {s.compared:6d} '
            f'{s.max_abs:11.3e} {_stamp_text(s.max_abs_stamp):>9s} {s.max_rel:10.3e} '
            f'{_stamp_text(s.max_rel_stamp):>9s} {tol:>12s}  {verdict}')
    for name in comparison.not_compared:
        lines.append(f'{name:24s} only on one side (recorded or replayed): not compared')
    failed = comparison.failed
    lines.append('result: ' + ('REPRODUCED: every signal within its tolerance' if not failed
                               else f"DIFFERENT: {', '.join(failed)}"))
    return '\n'.join(lines)


# ============================================================================ parameters

_TRUE = frozenset({'true', 'yes', 'on'})
_FALSE = frozenset({'false', 'no', 'off'})


def parse_value(text: str) -> Any:
    """A ``-p`` value as ROS reads one: bool, integer, float (``2e5`` included), a YAML list,
    or else the string (quotes removed)."""
    s = text.strip()
    if s.lower() in _TRUE:
        return True
    if s.lower() in _FALSE:
        return False
    try:
        return int(s)
    except ValueError:
        pass
    try:
        return float(s)
    except ValueError:
        pass
    if s.startswith('['):
        try:
            value = yaml.safe_load(s)
        except yaml.YAMLError:
            return s
        return [parse_value(str(v)) if isinstance(v, str) else v for v in value]
    if len(s) >= 2 and s[0] == s[-1] and s[0] in '\'"':
        return s[1:-1]
    return s


def parse_override(text: str) -> tuple[str | None, str, Any]:
    """``'[node:]name:=value'`` -> ``(node or None, name, value)``."""
    left, sep, value = text.partition(':=')
    if not sep or not left:
        raise ReplayError(f"-p {text!r}: expected NAME:=VALUE or NODE:NAME:=VALUE")
    node, colon, name = left.rpartition(':')
    if not colon:
        node, name = '', left
    node = node.strip().lstrip('/')
    if node and node not in NODE_NAMES:
        raise ReplayError(f"-p {text!r}: node {node!r} is not one of {', '.join(NODE_NAMES)}")
    if not name:
        raise ReplayError(f'-p {text!r}: empty parameter name')
    return (node or None), name.strip(), parse_value(value)




def read_params_file(path: Path | str) -> dict[str, dict[str, Any]]:
    """A ROS 2 parameter file as ``{node: {name: value}}``, names flattened with dots.

    Node keys: ``/**`` (and ``**``) become ``'*'`` (every node); ``/ns/controller`` becomes
    ``controller`` (the last name).
    """
    path = Path(path)
    try:
        data = yaml.safe_load(path.read_text(encoding='utf-8'))
    except (OSError, yaml.YAMLError) as err:
        raise ReplayError(f'parameter file {path}: {err}') from None
    if not isinstance(data, Mapping):
        raise ReplayError(f'parameter file {path}: not a mapping of node names')
    out: dict[str, dict[str, Any]] = {}
    for key, body in data.items():
        if not isinstance(body, Mapping) or 'ros__parameters' not in body:
            raise ReplayError(f'parameter file {path}: {key!r} has no ros__parameters')
        node = str(key).strip('/')
        node = '*' if node in ('**', '*') else node.rsplit('/', 1)[-1]
        params = body['ros__parameters'] or {}
        out.setdefault(node, {}).update(flatten_names(params))
    return out


def _coerce(old: Any, new: Any) -> Any:
    """An integer where the previous value was a float becomes a float (``-p d_r:=200000``)."""
    if isinstance(old, float) and isinstance(new, int) and not isinstance(new, bool):
        return float(new)
    return new


def layer_parameters(stored: Mapping[str, Mapping[str, Any]],
                     files: Mapping[str, Sequence[Mapping[str, Mapping[str, Any]]]] = {},
                     overrides: Sequence[tuple[str | None, str, Any]] = (),
                     nodes: Sequence[str] = NODE_NAMES,
                     use_stored: bool = True) -> dict[str, dict[str, Any]]:
    """The parameters each node is built with, lowest layer first: the bag's stored ones
    (unless ``use_stored`` is False), the files given for that node (their ``'*'`` and own
    sections), then the ``-p`` overrides: for the node named, or without a node for every
    node whose stored parameters have the name (every node when none has it). ``None``
    values (NOT_SET) are dropped."""
    out: dict[str, dict[str, Any]] = {}
    for node in nodes:
        params = dict(stored.get(node, {})) if use_stored else {}
        for parsed in files.get(node, ()):
            for section in ('*', node):
                for name, value in parsed.get(section, {}).items():
                    params[name] = _coerce(params.get(name), value)
        for target, name, value in overrides:
            if target is None:
                # every node that stored the name; all of them if none did
                owners = [n for n in nodes if use_stored and name in stored.get(n, {})]
                if owners and node not in owners:
                    continue
            elif target != node:
                continue
            params[name] = _coerce(params.get(name), value)
        out[node] = {k: v for k, v in params.items() if v is not None}
    return out


def parameter_changes(stored: Mapping[str, Mapping[str, Any]],
                      effective: Mapping[str, Mapping[str, Any]]) -> list[str]:
    """``node: name: old -> new`` for every value that differs from the bag's."""
    lines = []
    for node, params in effective.items():
        before = stored.get(node, {})
        for name in sorted(params):
            if name not in before:
                lines.append(f'{node}: {name} = {params[name]!r} (not stored in the bag)')
            elif before[name] != params[name]:
                lines.append(f'{node}: {name}: {before[name]!r} -> {params[name]!r}')
    return lines


# ============================================================================= ROS layer

def qos_profile(spec: QosSpec) -> Any:
    """The rclpy ``QoSProfile`` of a :class:`QosSpec`."""
    from rclpy.duration import Duration
    from rclpy.qos import (DurabilityPolicy, HistoryPolicy, LivelinessPolicy, QoSProfile,
                           ReliabilityPolicy)

    kwargs: dict[str, Any] = dict(
        history=(HistoryPolicy.KEEP_ALL if spec.history == 'keep_all'
                 else HistoryPolicy.KEEP_LAST),
        depth=spec.depth,
        reliability=(ReliabilityPolicy.BEST_EFFORT if spec.reliability == 'best_effort'
                     else ReliabilityPolicy.RELIABLE),
        durability=(DurabilityPolicy.TRANSIENT_LOCAL if spec.durability == 'transient_local'
                    else DurabilityPolicy.VOLATILE))
    if spec.deadline_ns:
        kwargs['deadline'] = Duration(nanoseconds=spec.deadline_ns)
    if spec.lifespan_ns:
        kwargs['lifespan'] = Duration(nanoseconds=spec.lifespan_ns)
    if spec.liveliness == 'automatic':
        kwargs['liveliness'] = LivelinessPolicy.AUTOMATIC
    elif spec.liveliness == 'manual_by_topic':
        kwargs['liveliness'] = LivelinessPolicy.MANUAL_BY_TOPIC
    if spec.liveliness_lease_ns:
        kwargs['liveliness_lease_duration'] = Duration(nanoseconds=spec.liveliness_lease_ns)
    return QoSProfile(**kwargs)


def _warn(text: str) -> None:
    print(f'vsc_replay: {text}', file=sys.stderr, flush=True)


def _local_hash(type_name: str) -> str:
    from .bag.schema import type_hash
    return type_hash(type_name)


def _init_context(domain_id: int | None, ros_args: Sequence[str]) -> Any:
    import rclpy

    context = rclpy.context.Context()
    args = ['vsc_replay', '--ros-args', *ros_args] if ros_args else ['vsc_replay']
    rclpy.init(args=args, context=context,
               **({'domain_id': domain_id} if domain_id is not None else {}))
    return context


def _running(context: Any, stop: threading.Event | None) -> Callable[[], bool]:
    """A check: the context is up and no stop was requested."""
    if stop is None:
        return context.ok
    return lambda: context.ok() and not stop.is_set()


@contextlib.contextmanager
def stop_on_signals() -> Iterator[threading.Event]:
    """An event set by SIGINT or SIGTERM while the block runs (main thread only); the
    previous handlers are restored afterwards. rclpy 7.1.6 neither shuts a private context
    down on these signals nor survives SIGTERM, so the CLI handles them itself."""
    stop = threading.Event()
    if threading.current_thread() is not threading.main_thread():
        yield stop
        return
    signals = (signal.SIGINT, signal.SIGTERM)
    previous = {sig: signal.getsignal(sig) for sig in signals}

    def handler(signum: int, _frame: Any) -> None:
        if stop.is_set() and signum == signal.SIGINT:
            raise KeyboardInterrupt          # a second Ctrl-C: stop at once
        stop.set()

    for sig in signals:
        signal.signal(sig, handler)
    try:
        yield stop
    finally:
        for sig, old in previous.items():
            signal.signal(sig, old if old is not None else signal.SIG_DFL)


def _sleep_until(deadline: float, running: Callable[[], bool]) -> bool:
    """Sleep until the monotonic ``deadline`` in slices; False if told to stop."""
    while True:
        if not running():
            return False
        left = deadline - time.monotonic()
        if left <= 0:
            return True
        time.sleep(min(left, 0.1))


@dataclass
class PlayStats:
    """What :func:`play` did."""

    published: dict[str, int]
    passes: int
    wall_s: float
    span_s: float
    rate: float
    lateness: dict[str, float]
    completed: bool
    unmatched: list[str]

    def summary(self) -> str:
        total = sum(self.published.values())
        speed = f'rate {self.rate:g}' if self.rate else 'as fast as possible'
        lines = [f"replay {'completed' if self.completed else 'STOPPED EARLY'}: {total} "
                 f'messages on {len(self.published)} topics in {self.wall_s:.3f} s wall '
                 f'({self.passes} pass(es) of {self.span_s:.3f} s recorded, {speed})']
        if self.lateness:
            lines.append('  publish lateness: median {:.3f} ms, p99 {:.3f} ms, max {:.3f} ms'
                         .format(*(1e3 * self.lateness[k] for k in ('median', 'p99', 'max'))))
        lines += [f'  {t:28s} {n:8d} messages' for t, n in sorted(self.published.items())]
        return '\n'.join(lines)


#: Wait after the publishers see their subscribers. The writer can match a reader before the
#: reader has matched the writer, and a volatile reader loses what arrives in between. That
#: is the likely cause (not proven) of a loss seen once in a full test run: a 1,500-message
#: burst at ``--rate 0`` never reached the subscriber. A bounded grace, not a handshake.
MATCH_SETTLE_S = 0.25


def _wait_for_subscribers(publishers: Mapping[str, Any], wait_s: float,
                          running: Callable[[], bool]) -> list[str]:
    """Wait (bounded) until every publisher has a subscriber, then :data:`MATCH_SETTLE_S`
    more; the topics still without one."""
    deadline = time.monotonic() + max(wait_s, 0.0)
    while True:
        missing = [t for t, p in publishers.items() if p.get_subscription_count() == 0]
        if not missing or time.monotonic() >= deadline or not running():
            break
        time.sleep(0.01)
    if len(missing) < len(publishers):
        settle = time.monotonic() + MATCH_SETTLE_S
        while running() and time.monotonic() < settle:
            time.sleep(0.01)
    return missing


def play(schedule: BagSchedule, context: Any, *, rate: float = 1.0, loop: bool = False,
         wait_s: float = 10.0, depth: int | None = None, ack_timeout_s: float = 10.0,
         stop: threading.Event | None = None) -> PlayStats:
    """Publish a schedule's bytes with their recorded QoS and timing (module docstring).

    ``depth`` replaces every publisher's history (:func:`with_depth`). At the end, reliable
    publishers wait (at most ``ack_timeout_s`` in all) until their subscribers acknowledged
    everything, so that the tail is not lost when the process exits. Setting ``stop`` (or
    shutting the context down) ends the replay early.
    """
    from rclpy.duration import Duration
    from rclpy.node import Node

    from .recorder import message_class

    offsets = release_offsets([m[0] for m in schedule.messages], rate)
    running = _running(context, stop)
    node = Node('vsc_replay', context=context, start_parameter_services=False)
    published: dict[str, int] = {t: 0 for t in schedule.topics}
    lateness = LatenessLog()
    passes, completed, start = 0, False, time.monotonic()
    unmatched: list[str] = []
    try:
        publishers = {
            name: node.create_publisher(message_class(topic.type), name,
                                        qos_profile(with_depth(topic.qos, depth)))
            for name, topic in schedule.topics.items()}
        unmatched = _wait_for_subscribers(publishers, wait_s, running)
        if unmatched:
            _warn(f"no subscriber after {wait_s:g} s on {', '.join(unmatched)}; "
                  'publishing anyway')
        foreign = _foreign_publishers(node, [node], publishers)
        if foreign:
            _warn(f"other nodes also publish {', '.join(foreign)}: subscribers get both")
        messages = schedule.messages
        timed = rate > 0
        start = time.monotonic()
        while running():
            t_pass = time.monotonic()
            for i, (_t, topic, data) in enumerate(messages):
                if timed:
                    due = t_pass + offsets[i]
                    if due > time.monotonic() and not _sleep_until(due, running):
                        break
                    lateness.add(time.monotonic() - due)
                publishers[topic].publish(data)
                published[topic] += 1
            else:
                passes += 1
                if loop and running():
                    if passes == 1 and itf.CLOCK in publishers:
                        _warn('looping: /clock jumps back to the start of the bag')
                    continue
                completed = True
            break
        wall = time.monotonic() - start
        # let reliable subscribers fetch the tail before the publishers go away (a lagging
        # subscriber gets the rest by retransmission, which can take a heartbeat or two)
        deadline = time.monotonic() + ack_timeout_s
        unacked = []
        for name, pub in publishers.items():
            left = deadline - time.monotonic()
            if not context.ok() or (stop is not None and stop.is_set()):
                break
            if schedule.topics[name].qos.reliability == 'reliable' and not (
                    left > 0 and pub.wait_for_all_acked(Duration(nanoseconds=int(left * _NS)))):
                unacked.append(name)
        if unacked:
            _warn(f"not acknowledged by every subscriber within {ack_timeout_s:g} s: "
                  f"{', '.join(unacked)} (a subscriber may miss the last messages)")
    except KeyboardInterrupt:
        wall = time.monotonic() - start
    finally:
        node.destroy_node()
    return PlayStats(published, passes, wall, schedule.span_s, rate,
                     lateness.summary(), completed, unmatched)


# --------------------------------------------------------------------------- regression

def parameter_value(value: Any) -> Any:
    """The Python value of a decoded rcl_interfaces/ParameterValue (any decoder's object
    with its fields as attributes); None for NOT_SET."""
    field_of = {1: 'bool_value', 2: 'integer_value', 3: 'double_value', 4: 'string_value',
                5: 'byte_array_value', 6: 'bool_array_value', 7: 'integer_array_value',
                8: 'double_array_value', 9: 'string_array_value'}
    name = field_of.get(int(value.type))
    if name is None:
        return None
    got = getattr(value, name)
    return list(got) if value.type >= 5 else got


def recorded_parameter_changes(bag: Path | str, nodes: Sequence[str] = NODE_NAMES
                               ) -> list[tuple[int, str, str, Any]]:
    """The run-time parameter changes of ``nodes`` a bag recorded on ``/parameter_events``:
    (time [ns], node, name, value), in time order.

    The time is the event's stamp, the node's clock when the change came: simulation time,
    as the controller and the allocator use by default, and then at or before the event's
    log time (the last stamp recorded when the recorder took it). A stamp past that (a node
    on the wall clock) is not of the run's time: the log time stands in. Only
    ``changed_parameters``: a node declares (``new_parameters``) at start-up, and the values
    it started with are the ones stored in the bag."""
    from .bag.reader import read_with_mcap
    if itf.PARAMETER_EVENTS not in read_topics(bag):
        return []
    events = read_with_mcap(bag, topics=[itf.PARAMETER_EVENTS], undecodable={})
    out = []
    for log_time, event in events.get(itf.PARAMETER_EVENTS, []):
        node = str(event.node).rsplit('/', 1)[-1]
        if node not in nodes:
            continue
        stamp = int(event.stamp.sec) * _NS + int(event.stamp.nanosec)
        when = stamp if stamp <= log_time + _NS else log_time
        out += [(when, node, str(p.name), parameter_value(p.value))
                for p in event.changed_parameters]
    return sorted(out, key=lambda c: c[0])


def _apply_recorded_change(nodes: Mapping[str, Any], stamp: int, node: str, name: str,
                           value: Any) -> str:
    """Set one recorded change on the live node; what was done, for the report. The
    stamp is the node's clock when the change came, between two of its callbacks: in the
    recorded run it took effect from the state of that stamp or, more often (the state had
    been answered), from the next one; here from the next one."""
    from rclpy.parameter import Parameter
    what = f'{node}: {name} = {value!r} at {stamp / _NS:.3f} s'
    result = nodes[node].set_parameters([Parameter(name, value=value)])[0]
    if not result.successful:
        _warn(f'a run-time change recorded in the bag was refused: {what} ({result.reason})')
        return f'{what} (REFUSED: {result.reason})'
    return what

@dataclass
class RegressionResult:
    """What :func:`run_regression` found."""

    bag: Path
    comparison: Comparison
    steps: int
    answered: int
    timeouts: int
    wall_s: float
    changes: list[str]
    diagnostics: dict[str, Any]
    stopped_early: bool = False
    #: run-time parameter changes the bag recorded (``/parameter_events``), as applied here
    run_time_changes: list[str] = field(default_factory=list)

    @property
    def ok(self) -> bool:
        """Every signal within tolerance, the run not stopped early, and no stamp answered
        twice with different values."""
        return (self.comparison.ok and not self.stopped_early
                and not self.diagnostics.get('conflicting duplicate answers'))

    @property
    def exit_code(self) -> int:
        return 0 if self.ok else 1

    def report(self) -> str:
        lines = [f'controller regression on {self.bag}: {self.steps} states replayed in '
                 f'{self.wall_s:.2f} s wall, {self.answered} answered, {self.timeouts} '
                 'timed out' + (' (STOPPED EARLY)' if self.stopped_early else '')]
        if self.changes:
            lines.append('parameters changed from the bag\'s:')
            lines += [f'  {c}' for c in self.changes]
        else:
            lines.append("parameters: the bag's own")
        if self.run_time_changes:
            lines.append('run-time changes recorded in the bag (/parameter_events), applied '
                         'before the first state stamped after each:')
            lines += [f'  {c}' for c in self.run_time_changes]
        diag = ', '.join(f'{k} {v}' for k, v in self.diagnostics.items())
        lines.append(f'nodes: {diag}')
        lines.append(format_comparison(self.comparison))
        return '\n'.join(lines)

    def to_json(self) -> dict[str, Any]:
        def num(x: float) -> float | str:
            return x if math.isfinite(x) else str(x)
        return {
            'bag': str(self.bag), 'ok': self.ok, 'steps': self.steps,
            'answered': self.answered, 'timeouts': self.timeouts, 'changes': self.changes,
            'run_time_changes': self.run_time_changes,
            'failed': self.comparison.failed,
            'signals': [{'signal': s.signal, 'compared': s.compared, 'max_abs': num(s.max_abs),
                         'max_abs_stamp_ns': s.max_abs_stamp, 'max_rel': num(s.max_rel),
                         'max_rel_stamp_ns': s.max_rel_stamp, 'violations': s.violations,
                         'missing': s.missing, 'extra': s.extra, 'tolerance': s.tolerance,
                         'rel_tolerance': s.rel_tolerance, 'ok': s.ok}
                        for s in self.comparison.signals]}


class _Collector:
    """The driver's answer bookkeeping: series by signal, which answers each stamp has."""

    def __init__(self, expected: Sequence[str]) -> None:
        from rclpy.task import Future

        self._future_class = Future
        self.expected = frozenset(expected)
        self.series: SeriesSet = {}
        self.seen: dict[int, set[str]] = {}
        self.duplicates = 0
        self.conflicts = 0
        self._waiting: tuple[int, Any] | None = None

    def expect(self, stamp: int) -> Any:
        future = self._future_class()
        self._waiting = (stamp, future)
        if self.expected <= self.seen.get(stamp, set()):
            future.set_result(True)
        return future

    def callback(self, topic: str) -> Callable[[Any], None]:
        def on_message(msg: Any) -> None:
            duplicates, conflicts = add_samples(self.series, topic, msg)
            self.duplicates += duplicates
            self.conflicts += conflicts
            t = stamp_ns(msg)
            seen = self.seen.setdefault(t, set())
            seen.add(topic)
            waiting = self._waiting
            if waiting is not None and waiting[0] == t and self.expected <= seen \
                    and not waiting[1].done():
                waiting[1].set_result(True)
        return on_message


def _unmatched(nodes: Sequence[Any], topics: Iterable[str]) -> list[str]:
    """Topics on which an endpoint of ``nodes`` does not yet see all its in-process peers."""
    topics = frozenset(topics)
    subs = Counter(s.topic_name for n in nodes for s in n.subscriptions
                   if s.topic_name in topics)
    pubs = Counter(p.topic_name for n in nodes for p in n.publishers if p.topic_name in topics)
    missing: set[str] = set()
    for n in nodes:
        for p in n.publishers:
            if p.topic_name in topics and p.get_subscription_count() < subs[p.topic_name]:
                missing.add(p.topic_name)
        for s in n.subscriptions:
            if s.topic_name in topics and s.get_publisher_count() < pubs[s.topic_name]:
                missing.add(s.topic_name)
    return sorted(missing)


def _foreign_publishers(probe: Any, nodes: Sequence[Any], topics: Iterable[str]) -> list[str]:
    """Topics that have more publishers in the ROS graph than ``nodes`` created."""
    ours = Counter(p.topic_name for n in nodes for p in n.publishers)
    return [t for t in topics if probe.count_publishers(t) > ours[t]]


def _node_diagnostics(controller: Any, allocator: Any) -> dict[str, Any]:
    """The nodes' own counters, where they have them (refused states, lockstep matching)."""
    counts = dict(getattr(controller, 'counts', {}) or {})
    out: dict[str, Any] = {'controller steps': counts.pop('steps', None),
                           'controller refused': {k: v for k, v in counts.items() if v}}
    dropped = getattr(controller, 'dropped', None)
    if isinstance(dropped, Mapping):
        out['controller dropped'] = {k: v for k, v in dropped.items() if v}
    for attr, label in (('answered', 'allocator answered'),
                        ('unmatched', 'allocator unmatched states'),
                        ('watchdog_trips', 'allocator watchdog trips')):
        if hasattr(allocator, attr):
            out[label] = getattr(allocator, attr)
    return out


def _to_parameters(values: Mapping[str, Any]) -> list[Any]:
    from rclpy.parameter import Parameter

    out = []
    for name, value in values.items():
        if isinstance(value, (list, tuple)) and not value:
            continue                               # an empty array has no type to infer
        out.append(Parameter(name, value=list(value) if isinstance(value, tuple) else value))
    return out


def _check_names(node: Any, node_name: str, names: Iterable[str]) -> list[str]:
    return [f'{node_name}:{n}' for n in names if not node.has_parameter(n)]


def run_regression(bag: Path | str, *, overrides: Sequence[str] = (),
                   controller_files: Sequence[Path | str] = (),
                   allocator_files: Sequence[Path | str] = (), use_bag_parameters: bool = True,
                   tolerance: float = 1e-9, rel_tolerance: float = 0.0,
                   signal_tolerances: Mapping[str, float] | None = None,
                   domain_id: int | None = None, step_timeout_s: float = 2.0,
                   wait_s: float = 10.0, executor: str = 'events',
                   ros_args: Sequence[str] = (),
                   stop: threading.Event | None = None) -> RegressionResult:
    """Replay the bag's plant into a live controller and allocator; compare their outputs.

    Raises :class:`ReplayError` for a bag or argument that cannot be used and
    ``vsc_plant.paramspec.ParameterError`` for a parameter a node refuses.
    """
    import rclpy
    from rclpy.executors import ExternalShutdownException
    from rclpy.node import Node

    from vsc_allocator.node import AllocatorNode
    from vsc_controller.node import ControllerNode
    from vsc_plant.ros_common import make_executor

    from .recorder import message_class

    bag = Path(bag)
    for name in (signal_tolerances or {}):
        if name not in SIGNAL_TOPIC:
            raise ReplayError(f"--signal-tolerance: unknown signal {name!r} (signals: "
                              f"{', '.join(SIGNAL_TOPIC)})")
    in_bag = read_topics(bag)
    schedule = load_schedule(bag, [t for t in PLANT_TOPICS if t in in_bag], clock=True)
    missing_inputs = [t for t in CONTROLLER_INPUTS if t not in schedule.topics]
    if missing_inputs:
        raise ReplayError(f"{bag}: no {', '.join(missing_inputs)}: not a bag of the plant")
    for warning in type_hash_warnings(schedule.topics.values(), _local_hash):
        _warn(warning)
    stored_all = read_run_parameters(bag)
    stored = {n: dict(stored_all.get(n) or {}) for n in NODE_NAMES}
    if use_bag_parameters and not all(stored.values()):
        lacking = ', '.join(n for n in NODE_NAMES if not stored[n])
        _warn(f'{bag} stores no parameters for {lacking} (a run with --processes?): they '
              'start from their defaults, the files and the overrides given; the result may '
              'differ for that reason alone')
    parsed_overrides = [parse_override(o) for o in overrides]
    files = {'controller': [read_params_file(f) for f in controller_files],
             'allocator': [read_params_file(f) for f in allocator_files]}
    params = layer_parameters(stored, files, parsed_overrides, use_stored=use_bag_parameters)
    changes = parameter_changes(stored, params) if use_bag_parameters else \
        ['(the nodes\' defaults, not the bag\'s parameters)'] + parameter_changes(stored, params)
    recorded = recorded_series(bag)
    steps = group_steps(schedule.messages)
    # the bag's run-time changes, but of the names the files and -p given here set: theirs
    # is the last layer, as over the stored start-up values
    given_here = layer_parameters({}, files, parsed_overrides, use_stored=False)
    # (and those at or before the first state's time: start-up, such as a node's own
    # use_sim_time, set before its clock runs; their result is in the stored values)
    first = steps[0][0] if steps else 0
    pending = deque(c for c in recorded_parameter_changes(bag)
                    if use_bag_parameters and c[0] > first
                    and c[2] not in given_here.get(c[1], {}))
    run_time_changes: list[str] = []

    context = _init_context(domain_id, ros_args)
    running = _running(context, stop)
    collector = _Collector(ANSWER_TOPICS)
    nodes: list[Any] = []
    answered = timeouts = replayed = 0
    stopped_early = False
    start = time.monotonic()
    try:
        controller = ControllerNode(context=context,
                                    parameter_overrides=_to_parameters(params['controller']))
        nodes.append(controller)
        allocator = AllocatorNode(context=context,
                                  parameter_overrides=_to_parameters(params['allocator']))
        nodes.append(allocator)
        unknown = [f'{node}:{name}' if node else name for node, name, _ in parsed_overrides
                   if not any(n.has_parameter(name) for n, nn in zip(nodes, NODE_NAMES)
                              if node in (None, nn))]
        if unknown:
            raise ReplayError(f"-p: no node declares {', '.join(unknown)}")
        for node_name, node in zip(NODE_NAMES, nodes):
            ignored = _check_names(node, node_name, sorted(
                {k for f in files[node_name] for sec in ('*', node_name)
                 for k in f.get(sec, {})}))
            if ignored:
                _warn(f"parameter file entries no node declares (ignored): {', '.join(ignored)}")
            if use_bag_parameters:
                # a parameter renamed or removed since the bag was recorded: its stored value
                # cannot be applied, so the run is not with "the bag's own" parameters
                lost = _check_names(node, node_name, sorted(stored[node_name]))
                if lost:
                    _warn(f"stored in the bag but declared by no node now (not applied): "
                          f"{', '.join(lost)}")
                    changes += [f'{name} = {stored[node_name][name.split(":", 1)[1]]!r} '
                                'stored, not applied (no such parameter now)' for name in lost]

        driver = Node('vsc_replay', context=context, start_parameter_services=False)
        nodes.append(driver)
        publishers = {name: driver.create_publisher(message_class(topic.type), name,
                                                    qos_profile(topic.qos))
                      for name, topic in schedule.topics.items()}
        for topic in ANSWER_TOPICS:
            cls = message_class(_ANSWER_TYPES[topic])
            driver.create_subscription(cls, topic, collector.callback(topic),
                                       qos_profile(QosSpec(depth=100)))
        try:
            ex = make_executor(context, executor)
        except io.UnsupportedOperation:
            # rclpy's EventsExecutor enables faulthandler, which needs a real stderr file
            _warn('sys.stderr has no file descriptor: using the single-threaded executor')
            ex = make_executor(context, 'single')
        for n in nodes:
            ex.add_node(n)
        interest = (*PLANT_TOPICS, *ANSWER_TOPICS)
        deadline = time.monotonic() + wait_s
        while time.monotonic() < deadline and running() and _unmatched(nodes, interest):
            ex.spin_once(timeout_sec=0.01)
        still = _unmatched(nodes, interest)
        if still:
            _warn(f"not matched after {wait_s:g} s: {', '.join(still)}; replaying anyway")
        foreign = _foreign_publishers(driver, nodes, interest)
        if foreign:
            _warn(f"other processes publish {', '.join(foreign)} on this ROS domain: their "
                  'messages mix with the replay; use a domain of its own (--domain-id)')

        start = time.monotonic()
        consecutive = 0
        by_name = dict(zip(NODE_NAMES, nodes))
        for stamp, msgs in steps:
            if not running():
                stopped_early = True
                break
            while pending and pending[0][0] < stamp:
                run_time_changes.append(_apply_recorded_change(by_name, *pending.popleft()))
            answers_expected = all(any(t == need for t, _ in msgs) for need in CONTROLLER_INPUTS)
            future = collector.expect(stamp) if answers_expected else None
            for topic, data in msgs:
                publishers[topic].publish(data)
            replayed += 1
            if future is None:
                ex.spin_once(timeout_sec=0.0)
                continue
            step_deadline = time.monotonic() + step_timeout_s
            while not future.done() and running():
                left = step_deadline - time.monotonic()
                if left <= 0:
                    break
                ex.spin_until_future_complete(future, timeout_sec=min(left, 0.25))
            if future.done():
                answered += 1
                consecutive = 0
            else:
                timeouts += 1
                consecutive += 1
                if timeouts == 1:
                    _warn(f'no complete answer to the state at t = {stamp / _NS:.3f} s within '
                          f'{step_timeout_s:g} s; continuing')
                if consecutive >= 10:
                    _warn('10 states in a row unanswered: giving up')
                    stopped_early = True
                    break
        wall = time.monotonic() - start
        # pick up anything still in flight (a late duplicate shows as 'extra')
        settle = time.monotonic() + 0.1
        while time.monotonic() < settle and running():
            ex.spin_once(timeout_sec=0.01)
        diagnostics = _node_diagnostics(controller, allocator)
        diagnostics['duplicate answers'] = collector.duplicates
        diagnostics['conflicting duplicate answers'] = collector.conflicts
        ex.shutdown()
    except (KeyboardInterrupt, ExternalShutdownException):
        stopped_early = True
        wall = time.monotonic() - start
        diagnostics = {}
    finally:
        for n in reversed(nodes):
            n.destroy_node()
        rclpy.try_shutdown(context=context)

    replayed_stamps = {stamp for stamp, _ in steps}
    if stopped_early:           # compare what was replayed; the verdict is 1 anyway
        replayed_stamps = set(collector.seen)
    rec = {name: {t: v for t, v in series.items() if t in replayed_stamps}
           for name, series in recorded.items()}
    comparison = compare_series(rec, collector.series, tolerance=tolerance,
                                rel_tolerance=rel_tolerance,
                                signal_tolerances=signal_tolerances,
                                signals=[s for s in SIGNAL_TOPIC
                                         if s in rec or s in collector.series])
    return RegressionResult(bag, comparison, replayed, answered, timeouts, wall, changes,
                            diagnostics, stopped_early, run_time_changes)


_ANSWER_TYPES = {
    itf.WRENCH: 'geometry_msgs/msg/WrenchStamped',
    itf.REFERENCE: 'geometry_msgs/msg/TwistStamped',
    itf.ESTIMATE: 'geometry_msgs/msg/Vector3Stamped',
    itf.BRAKE_TORQUE: 'sensor_msgs/msg/JointState',
    itf.ALLOCATOR_MOMENT: 'geometry_msgs/msg/Vector3Stamped',
}


# =================================================================================== CLI

def _tolerance(text: str) -> float:
    """A tolerance: a finite number >= 0 (NaN or infinity would pass any difference)."""
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f'{text!r} is not a number') from None
    if not (math.isfinite(value) and value >= 0.0):
        raise argparse.ArgumentTypeError(f'{text!r}: a tolerance is a finite number >= 0')
    return value


def _signal_tolerance(text: str) -> tuple[str, float]:
    name, sep, value = text.partition('=')
    if not sep:
        raise argparse.ArgumentTypeError(f'{text!r}: expected SIGNAL=TOLERANCE')
    return name.strip(), _tolerance(value)


def build_parser() -> argparse.ArgumentParser:
    ap = argparse.ArgumentParser(
        prog='vsc_replay', description=__doc__.split('\n\n')[0],
        formatter_class=argparse.RawDescriptionHelpFormatter,
        epilog='Signals compared by --regression: ' + ', '.join(SIGNAL_TOPIC) +
               '\nAnything after --ros-args goes to the ROS context (e.g. remappings).')
    ap.add_argument('bag', type=Path, help='bag folder (or its .mcap file)')
    ap.add_argument('--topics', nargs='+', metavar='T', help='replay only these topics')
    ap.add_argument('--rate', type=float, default=1.0,
                    help='speed factor of the recorded timing (0: as fast as possible)')
    ap.add_argument('--no-clock', action='store_true', help='do not publish /clock')
    ap.add_argument('--loop', action='store_true', help='play again from the start until '
                    'SIGINT (/clock jumps back at each start)')
    ap.add_argument('--depth', type=int, metavar='N',
                    help='keep-last depth of every publisher instead of the recorded one '
                    '(0: keep all, so that a reliable publisher waits for slow subscribers '
                    'instead of overwriting what they have not fetched: use it with --rate 0)')
    ap.add_argument('--wait', type=float, default=10.0, metavar='S',
                    help='wait at most S s for subscribers (regression: for all endpoints '
                    'to match) before the first message (default 10)')
    ap.add_argument('--ack-timeout', type=float, default=10.0, metavar='S',
                    help='at the end, wait at most S s until reliable subscribers have '
                    'acknowledged every message (default 10)')
    ap.add_argument('--domain-id', type=argtypes.domain_id,
                    help='ROS domain id (default: ROS_DOMAIN_ID)')
    reg = ap.add_argument_group('controller regression')
    reg.add_argument('--regression', action='store_true',
                     help="replay the plant's topics into a live controller and allocator "
                     'and compare their outputs with the bag')
    reg.add_argument('--tolerance', type=_tolerance, default=1e-9,
                     help='absolute tolerance per sample (default 1e-9)')
    reg.add_argument('--rel-tolerance', type=_tolerance, default=0.0,
                     help='relative tolerance per sample, added to the absolute one')
    reg.add_argument('--signal-tolerance', action='append', type=_signal_tolerance,
                     default=[], metavar='SIGNAL=TOL', help='absolute tolerance of one signal')
    reg.add_argument('--controller-params', action='append', type=Path, default=[],
                     metavar='FILE', help='ROS parameter file for the controller (on top of '
                     "the bag's parameters)")
    reg.add_argument('--allocator-params', action='append', type=Path, default=[],
                     metavar='FILE', help='ROS parameter file for the allocator')
    reg.add_argument('-p', dest='overrides', action='append', default=[],
                     metavar='[NODE:]NAME:=VALUE', help='parameter override (last layer)')
    reg.add_argument('--node-defaults', action='store_true',
                     help="start from the nodes' defaults, not the bag's stored parameters")
    reg.add_argument('--step-timeout', type=argtypes.at_least(0.0, strict=True), default=2.0,
                     metavar='S',
                     help='wall time to wait for the answers to one state (default 2)')
    reg.add_argument('--executor', choices=('events', 'single'), default='events')
    reg.add_argument('--json', type=argtypes.new_file, metavar='FILE',
                     help='also write the result as JSON')
    return ap




def _main_replay(args: argparse.Namespace, ros_args: list[str]) -> int:
    import rclpy

    release_offsets([], args.rate)                      # validate before reading the bag
    with_depth(QosSpec(), args.depth)
    schedule = load_schedule(args.bag, args.topics, clock=not args.no_clock)
    if not schedule.messages:
        _warn(f'{args.bag}: no messages to publish')
        return 0
    for warning in type_hash_warnings(schedule.topics.values(), _local_hash):
        _warn(warning)
    if args.rate == 0 and args.depth is None and any(
            t.qos.history == 'keep_last' for t in schedule.topics.values()):
        _warn('--rate 0 with keep-last publishers: a subscriber that falls more than the '
              'depth behind loses messages; --depth 0 (keep all) makes the replay wait instead')
    context = _init_context(args.domain_id, ros_args)
    try:
        with stop_on_signals() as stop:
            stats = play(schedule, context, rate=args.rate, loop=args.loop, wait_s=args.wait,
                         depth=args.depth, ack_timeout_s=args.ack_timeout, stop=stop)
        interrupted = stop.is_set() or not context.ok()
    finally:
        rclpy.try_shutdown(context=context)
    print(stats.summary(), flush=True)
    if stats.completed or (args.loop and (interrupted or stats.passes > 0)):
        return 0
    return 1


def _main_regression(args: argparse.Namespace, ros_args: list[str]) -> int:
    with stop_on_signals() as stop:
        result = _regression_from_args(args, ros_args, stop)
    print(result.report(), flush=True)
    if args.json is not None:
        args.json.write_text(json.dumps(result.to_json(), indent=2) + '\n', encoding='utf-8')
    return result.exit_code


def _regression_from_args(args: argparse.Namespace, ros_args: list[str],
                          stop: threading.Event) -> RegressionResult:
    return run_regression(
        args.bag, overrides=args.overrides, controller_files=args.controller_params,
        allocator_files=args.allocator_params, use_bag_parameters=not args.node_defaults,
        tolerance=args.tolerance, rel_tolerance=args.rel_tolerance,
        signal_tolerances=dict(args.signal_tolerance), domain_id=args.domain_id,
        step_timeout_s=args.step_timeout, wait_s=args.wait, executor=args.executor,
        ros_args=ros_args, stop=stop)


def main(argv: Sequence[str] | None = None) -> int:
    """Console script ``vsc_replay``; returns the exit status (module docstring)."""
    from vsc_plant.paramspec import ParameterError

    local_environment(os.environ)
    own, ros_args = split_ros_args(sys.argv[1:] if argv is None else argv)
    parser = build_parser()
    try:
        args = parser.parse_args(own)
    except SystemExit as exc:
        return int(exc.code) if isinstance(exc.code, int) else 2
    if args.regression and (args.topics or args.loop or args.no_clock or args.rate != 1.0):
        _warn('--topics, --rate, --loop and --no-clock do not apply to --regression '
              '(it replays the plant topics in lockstep); ignored')
    try:
        if args.regression:
            return _main_regression(args, ros_args)
        return _main_replay(args, ros_args)
    except (ReplayError, ParameterError) as err:
        _warn(str(err))
        return 2
    except KeyboardInterrupt:
        return 1


if __name__ == '__main__':
    raise SystemExit(main())
