"""rosbag2-compatible MCAP bag writer (pure Python, no rclpy).

:class:`BagWriter` writes a bag directory the way rosbag2 Jazzy's MCAP storage plugin does, so
that ``ros2 bag info/play``, rosbags and Foxglove open it:

- ``<dir>/<dir-name>_0.mcap``: profile ``ros2``; one schema per type, encoding ``ros2msg``, with
  the full definition text (:mod:`.schema`); one channel per topic, message encoding ``cdr``,
  channel metadata ``offered_qos_profiles`` (YAML, rosbag2 version-9 style: policy names, not
  numbers) and ``topic_type_hash`` (RIHS01); messages in uncompressed chunks of about 768 KiB;
  chunk, message and metadata indexes, statistics and summary offsets; a metadata record
  ``rosbag2`` whose ``serialized_metadata`` is the bag metadata as YAML.
- ``<dir>/metadata.yaml``: ``rosbag2_bagfile_information``, version 9, written at close.

Extra metadata records (:meth:`BagWriter.add_metadata`) carry what made the run, e.g. the
record ``vsc_run`` with the node parameters (YAML text) and the software version.

Crash safety: the chunk in progress is finished and the file ``flush()``-ed and ``fsync``-ed
about every ``flush_period_s`` (checked on each write; a node should also call
:meth:`BagWriter.maybe_flush` from a timer so that an idle stream is flushed too). A process
killed with SIGKILL then leaves a footer-less file in which every message up to the last flush
can be read by a streaming reader; :mod:`.recover` rewrites it into a complete bag.

Errors: a bag folder that exists and is not empty, cannot be created or written, or sits on a
nearly full disk is refused at construction (:class:`BagFolderError`); any later I/O failure
raises :class:`BagWriteError` (and every later write raises it again): nothing is dropped
silently.

Log times: :func:`header_stamp_ns` reads the ``std_msgs/Header`` stamp straight from the CDR
bytes, so a recorder can stamp each message with its own (simulation) time without
deserializing it; see its docstring.
"""
from __future__ import annotations

import os
import shutil
import struct
import subprocess
import threading
import time
from dataclasses import dataclass
from functools import lru_cache
from pathlib import Path
from types import TracebackType
from typing import Any, Callable, Mapping

import yaml
from mcap.writer import CompressionType, IndexType
from mcap.writer import Writer as McapWriter

from . import schema

__all__ = ['BagError', 'BagFolderError', 'BagWriteError', 'BagWriter', 'TopicRecord',
           'header_stamp_ns', 'qos_profiles', 'qos_yaml', 'dump_yaml', 'bag_file_name',
           'software_version', 'DEFAULT_CHUNK_SIZE', 'ROSBAG2_VERSION', 'ROS_DISTRO',
           'RUN_METADATA_NAME']

ROSBAG2_VERSION = 9
ROS_DISTRO = 'jazzy'
STORAGE_IDENTIFIER = 'mcap'
DEFAULT_CHUNK_SIZE = 768 * 1024
#: Free disk space a new bag needs at its start (BagWriter refuses to begin with less).
DEFAULT_MIN_FREE_BYTES = 16 * 1024 * 1024
#: Name of the metadata record that stores how a run was made (parameters, version).
RUN_METADATA_NAME = 'vsc_run'
_NS = 1_000_000_000


#: MCAP chunk compression by name.
COMPRESSION = {'none': CompressionType.NONE, 'zstd': CompressionType.ZSTD,
               'lz4': CompressionType.LZ4}


class BagError(Exception):
    """Base class of bag errors."""


class BagFolderError(BagError):
    """The bag folder cannot be used (exists and not empty, not writable, disk nearly full)."""


class BagWriteError(BagError):
    """Writing to an open bag failed (for example the disk is full); the bag is incomplete."""


# --------------------------------------------------------------------------- header stamps

# Encapsulation ids (first two bytes of a serialized message; the next two are options).
# Plain CDR (XCDR1) and plain CDR2 (XCDR2, final types): the first member follows the 4-byte
# encapsulation header with no delimiter, so a Header's stamp is at offsets 4 and 8. The CDR2
# ids are those of DDS-XTypes 1.3 (Table 60; Fast-CDR's PLAIN_CDR2 = 0x6, the low bit
# little-endian); 0x0010 / 0x0011, the values XTypes 1.2 printed, no vendor writes. rmw_fastrtps
# serializes ROS messages as CDR_LE whatever the profile, so these are for other writers.
# Delimited CDR2 (0x0008 / 0x0009) is left out on purpose: every appendable struct, the nested
# Header and Time included, carries its own DHEADER, so the offset of the stamp depends on the
# type's nesting; such messages fall back (and are counted) rather than get a wrong stamp.
_STAMP_LE = struct.Struct('<iI')
_STAMP_BE = struct.Struct('>iI')
_ENCAPSULATIONS: dict[bytes, struct.Struct] = {
    b'\x00\x00': _STAMP_BE,   # CDR_BE
    b'\x00\x01': _STAMP_LE,   # CDR_LE (what ROS 2 / Fast DDS writes)
    b'\x00\x06': _STAMP_BE,   # CDR2_BE (plain)
    b'\x00\x07': _STAMP_LE,   # CDR2_LE
}


def header_stamp_ns(data: bytes) -> int | None:
    """The stamp of a serialized message's leading ``builtin_interfaces/Time``, in ns, or None.

    Every type the stack records starts with a ``std_msgs/Header`` (whose first field is its
    stamp) or is ``rosgraph_msgs/Clock`` (whose only field is a Time). Serialized, such a
    message is a 4-byte encapsulation header (2-byte id, 2 option bytes) followed by
    ``int32 sec`` and ``uint32 nanosec``, aligned, in the byte order the id names (CDR_LE,
    0x0001, for everything ROS 2 publishes). Reading those 8 bytes costs a fraction of a
    microsecond, against tens of microseconds to deserialize a message, which is what lets the
    recorder use each message's own (simulation) time as its log time at 1 kHz per topic.

    Returns None when the bytes are too short, the encapsulation is not plain (XC)DR1/2, or
    the values cannot be a stamp (negative seconds, nanoseconds >= 1e9); the caller then falls
    back to its own clock.
    """
    if len(data) < 12:
        return None
    layout = _ENCAPSULATIONS.get(bytes(data[:2]))
    if layout is None:
        return None
    sec, nanosec = layout.unpack_from(data, 4)
    if sec < 0 or nanosec >= _NS:
        return None
    return sec * _NS + nanosec


# ------------------------------------------------------------------------------------ QoS

_HISTORY = {0: 'system_default', 1: 'keep_last', 2: 'keep_all', 3: 'unknown'}
_RELIABILITY = {0: 'system_default', 1: 'reliable', 2: 'best_effort', 3: 'unknown',
                4: 'best_available'}
_DURABILITY = {0: 'system_default', 1: 'transient_local', 2: 'volatile', 3: 'unknown',
               4: 'best_available'}
_LIVELINESS = {0: 'system_default', 1: 'automatic', 3: 'manual_by_topic', 4: 'unknown',
               5: 'best_available'}
_QOS_KEYS = ('history', 'depth', 'reliability', 'durability', 'deadline', 'lifespan',
             'liveliness', 'liveliness_lease_duration', 'avoid_ros_namespace_conventions')


def _policy(value: Any, table: dict[int, str]) -> str:
    if isinstance(value, str):
        return value.lower()
    name = getattr(value, 'name', None)          # an rclpy enum (HistoryPolicy.KEEP_LAST, ...)
    if isinstance(name, str):
        return name.lower()
    return table.get(int(value), 'unknown')


def _duration(value: Any) -> dict[str, int]:
    if isinstance(value, Mapping):
        return {'sec': int(value.get('sec', 0)), 'nsec': int(value.get('nsec', 0))}
    ns = getattr(value, 'nanoseconds', value)    # an rclpy Duration, or integer nanoseconds
    ns = int(ns if ns is not None else 0)
    return {'sec': ns // _NS, 'nsec': ns % _NS}


def _profile(profile: Any) -> dict[str, Any]:
    get: Callable[[str, Any], Any]
    if isinstance(profile, Mapping):
        get = profile.get
    else:
        def get(key: str, default: Any) -> Any:
            return getattr(profile, key, default)
    return {
        'history': _policy(get('history', 3), _HISTORY),
        'depth': int(get('depth', 0) or 0),
        'reliability': _policy(get('reliability', 3), _RELIABILITY),
        'durability': _policy(get('durability', 3), _DURABILITY),
        'deadline': _duration(get('deadline', 0)),
        'lifespan': _duration(get('lifespan', 0)),
        'liveliness': _policy(get('liveliness', 3), _LIVELINESS),
        'liveliness_lease_duration': _duration(get('liveliness_lease_duration', 0)),
        'avoid_ros_namespace_conventions': bool(get('avoid_ros_namespace_conventions', False)),
    }


def qos_profiles(qos: Any) -> list[dict[str, Any]]:
    """Offered QoS profiles in rosbag2's version-9 form (a list of dicts).

    ``qos`` may be None (no profile), YAML text (as found in a bag), a mapping with the keys
    of a profile, an object with the attributes of ``rclpy.qos.QoSProfile``, or a list of
    these. Policies become rmw names (``keep_last``, ``reliable``, ...), durations
    ``{sec, nsec}``.
    """
    if qos is None:
        return []
    if isinstance(qos, str):
        loaded = yaml.safe_load(qos) if qos.strip() else []
        return qos_profiles(loaded if loaded is not None else [])
    if isinstance(qos, Mapping) or hasattr(qos, 'reliability'):
        return [_profile(qos)]
    return [_profile(p) for p in qos]


class _Rosbag2Dumper(yaml.SafeDumper):
    """Block-style YAML with sequences indented under their key, as yaml-cpp writes them."""

    def increase_indent(self, flow: bool = False, indentless: bool = False) -> None:
        super().increase_indent(flow, False)


def dump_yaml(data: Any) -> str:
    """YAML text in the layout rosbag2 writes (block style, keys in insertion order)."""
    return yaml.dump(data, Dumper=_Rosbag2Dumper, default_flow_style=False, sort_keys=False,
                     allow_unicode=True, width=1 << 16)


def qos_yaml(qos: Any) -> str:
    """The ``offered_qos_profiles`` channel-metadata text for a QoS description."""
    return dump_yaml(qos_profiles(qos)).rstrip('\n')


# ------------------------------------------------------------------------------- helpers

def bag_file_name(bag_dir: Path) -> str:
    """The storage file name rosbag2 uses inside a bag folder: ``<dir-name>_0.mcap``."""
    return f'{Path(bag_dir).name}_0.mcap'


@lru_cache(maxsize=1)
def software_version() -> str:
    """``vsc_bringup <version>``, plus the git commit (``-dirty`` if modified) when known.

    Computed once per process (it asks git, with a timeout, when the package runs from a
    work tree)."""
    try:
        from importlib.metadata import version
        text = f'vsc_bringup {version("vsc_bringup")}'
    except Exception:  # noqa: BLE001 - not installed: still say what we are
        text = 'vsc_bringup (not installed)'
    here = Path(__file__).resolve().parent
    try:
        out = subprocess.run(['git', '-C', str(here), 'describe', '--always', '--dirty',
                              '--abbrev=12'], capture_output=True, text=True, timeout=5,
                             check=False)
        if out.returncode == 0 and out.stdout.strip():
            text += f' (git {out.stdout.strip()})'
    except (OSError, subprocess.SubprocessError):
        pass
    try:
        from importlib.metadata import version
        text += f'; mcap {version("mcap")}'
    except Exception:  # noqa: BLE001
        pass
    return text


@dataclass
class TopicRecord:
    """One topic of a bag: its channel, type, QoS and message count."""

    name: str
    type: str
    channel_id: int
    qos_yaml: str
    type_hash: str
    serialization_format: str = 'cdr'
    message_count: int = 0

    def metadata(self) -> dict[str, Any]:
        """This topic's entry of ``topics_with_message_count`` (rosbag2 version 9)."""
        return {
            'topic_metadata': {
                'name': self.name,
                'type': self.type,
                'serialization_format': self.serialization_format,
                'offered_qos_profiles': qos_profiles(self.qos_yaml),
                'type_description_hash': self.type_hash,
            },
            'message_count': self.message_count,
        }


def _existing_ancestor(path: Path) -> Path:
    for candidate in (path, *path.parents):
        if candidate.exists():
            return candidate
    return Path('/')


def check_bag_folder(path: Path | str, min_free_bytes: int = DEFAULT_MIN_FREE_BYTES) -> None:
    """Raise :class:`BagFolderError` if ``path`` cannot take a new bag: it exists and is not an
    empty folder, or its disk has less than ``min_free_bytes`` free. :class:`BagWriter` checks
    this when it opens; a program can call it before it starts anything else."""
    path = Path(path)
    if path.exists() and not path.is_dir():
        raise BagFolderError(f'bag folder {path} exists and is not a folder')
    if path.is_dir():
        try:
            entries = sorted(p.name for p in path.iterdir())
        except OSError as err:
            raise BagFolderError(f'bag folder {path} cannot be read: {err}') from err
        if entries:
            shown = ', '.join(entries[:5]) + (', ...' if len(entries) > 5 else '')
            raise BagFolderError(
                f'bag folder {path} exists and is not empty ({shown}); '
                'refusing to overwrite or mix runs: choose a new folder')
    free = shutil.disk_usage(_existing_ancestor(path)).free
    if free < min_free_bytes:
        raise BagFolderError(
            f'only {free / 2**20:.1f} MiB free for bag folder {path} '
            f'(at least {min_free_bytes / 2**20:.1f} MiB required): disk full?')


# ---------------------------------------------------------------------------------- writer

class BagWriter:
    """Write a rosbag2 (Jazzy, MCAP storage) bag directory; see the module docstring.

    Use as a context manager or call :meth:`close`. Not meant for concurrent writers, but
    every public method takes a lock, so a timer thread may call :meth:`maybe_flush`.

    :param path: the bag folder; created if missing, refused if it exists and is not empty.
    :param chunk_size: bytes of messages per chunk (rosbag2's default is 768 KiB).
    :param flush_period_s: finish the current chunk and fsync at least this often while
        messages arrive (0 flushes after every message: slow, for tests only).
    :param min_free_bytes: refuse to start with less free disk space than this.
    :param custom_data: ``custom_data`` of the bag metadata (strings only).
    :param on_flush: called after each fsync with the number of messages now on disk.
    :param compression: MCAP chunk compression, ``none`` (default, as rosbag2's default
        storage preset), ``zstd`` or ``lz4`` (both read by rosbag2's MCAP plugin and Foxglove;
        used for the small reference bags in ``bags/``).
    """

    def __init__(self, path: Path | str, *, chunk_size: int = DEFAULT_CHUNK_SIZE,
                 flush_period_s: float = 1.0, min_free_bytes: int = DEFAULT_MIN_FREE_BYTES,
                 custom_data: Mapping[str, str] | None = None,
                 on_flush: Callable[[int], None] | None = None,
                 compression: str = 'none') -> None:
        if compression not in COMPRESSION:
            raise ValueError(f"compression must be one of {', '.join(COMPRESSION)}, "
                             f'got {compression!r}')
        if chunk_size <= 0:
            raise ValueError(f'chunk_size must be positive, got {chunk_size}')
        if flush_period_s < 0:
            raise ValueError(f'flush_period_s must be >= 0, got {flush_period_s}')
        self.path = Path(path)
        self.file_name = bag_file_name(self.path)
        self.file_path = self.path / self.file_name
        self.flush_period_s = float(flush_period_s)
        self.custom_data: dict[str, str] = {str(k): str(v) for k, v in (custom_data or {}).items()}
        self._on_flush = on_flush
        self._lock = threading.Lock()
        self._topics: dict[str, TopicRecord] = {}
        self._schemas: dict[str, int] = {}
        self._metadata_names: list[str] = []
        self._count = 0
        self._start_ns: int | None = None
        self._end_ns: int | None = None
        self._flushed_count = 0
        self._failure: BaseException | None = None
        self._closed = False

        self._stream = self._open(min_free_bytes)
        try:
            self._mcap = McapWriter(
                self._stream, chunk_size=chunk_size, compression=COMPRESSION[compression],
                index_types=IndexType.CHUNK | IndexType.MESSAGE | IndexType.METADATA,
                repeat_channels=True, repeat_schemas=True, use_chunking=True,
                use_statistics=True, use_summary_offsets=True, enable_crcs=True)
            self._mcap.start(profile='ros2', library=f'{software_version()}; rosbag2 v9 layout')
            self._stream.flush()
        except OSError as err:
            self._stream.close()
            raise BagFolderError(f'cannot write bag file {self.file_path}: {err}') from err
        self._next_flush = time.monotonic() + self.flush_period_s

    def _open(self, min_free_bytes: int) -> Any:
        path = self.path
        check_bag_folder(path, min_free_bytes)
        try:
            path.mkdir(parents=True, exist_ok=True)
            stream = open(self.file_path, 'xb')  # noqa: SIM115 - closed in close()
        except OSError as err:
            raise BagFolderError(f'bag folder {path} is not writable: {err}') from err
        return stream

    # ------------------------------------------------------------------------- properties

    @property
    def topics(self) -> dict[str, TopicRecord]:
        """Topics by name (a copy of the mapping; records are live)."""
        return dict(self._topics)

    @property
    def counts(self) -> dict[str, int]:
        """Messages written so far, per topic."""
        return {name: rec.message_count for name, rec in self._topics.items()}

    @property
    def message_count(self) -> int:
        """Messages written so far, all topics."""
        return self._count

    @property
    def flushed_message_count(self) -> int:
        """Messages known to be on disk (fsync-ed) so far."""
        return self._flushed_count

    @property
    def closed(self) -> bool:
        """True after :meth:`close`."""
        return self._closed

    # ---------------------------------------------------------------------------- writing

    def _check_open(self) -> None:
        if self._failure is not None:
            raise BagWriteError(f'bag {self.path} failed earlier and is incomplete: '
                                f'{self._failure}') from self._failure
        if self._closed:
            raise BagError(f'bag {self.path} is closed')

    def _fail(self, err: BaseException, doing: str) -> BagWriteError:
        self._failure = err
        return BagWriteError(f'{doing} failed for bag {self.path} ({err}); the bag is '
                             f'incomplete: `vsc_bag recover {self.file_path}` salvages '
                             'what was flushed')

    def add_topic(self, name: str, type_name: str, qos: Any = None, *,
                  definition: str | None = None, type_hash: str | None = None,
                  serialization_format: str = 'cdr',
                  schema_encoding: str = 'ros2msg') -> TopicRecord:
        """Declare a topic: registers its schema (once per type) and its channel.

        :param type_name: ``pkg/msg/Type`` (``pkg/Type`` is accepted).
        :param qos: the offered QoS: YAML text, a profile mapping or ``QoSProfile``-like
            object, or a list of them (see :func:`qos_profiles`).
        :param definition: full ``ros2msg`` text; default: built from the installed
            ``.msg`` files (:func:`.schema.message_definition`).
        :param type_hash: RIHS01 hash; default: from the installed ``.json`` file.
        :param schema_encoding: encoding of ``definition`` (``ros2msg``; ``ros2idl`` when
            copying a bag that has IDL schemas).
        """
        # a definition given (a bag copied or recovered) may be of any recorded interface
        full_type = (schema.normalize_type(type_name) if definition is None
                     else schema.normalize_recorded_type(type_name))
        text = definition if definition is not None else schema.message_definition(full_type)
        digest = type_hash if type_hash is not None else schema.type_hash(full_type)
        qos_text = qos if isinstance(qos, str) else qos_yaml(qos)
        with self._lock:
            self._check_open()
            if name in self._topics:
                existing = self._topics[name]
                if existing.type != full_type:
                    raise BagError(f'topic {name} already added with type {existing.type}')
                return existing
            try:
                schema_id = self._schemas.get(full_type)
                if schema_id is None:
                    schema_id = self._mcap.register_schema(
                        name=full_type, encoding=schema_encoding, data=text.encode('utf-8'))
                    self._schemas[full_type] = schema_id
                channel_id = self._mcap.register_channel(
                    topic=name, message_encoding=serialization_format, schema_id=schema_id,
                    metadata={'offered_qos_profiles': qos_text, 'topic_type_hash': digest})
            except OSError as err:
                raise self._fail(err, f'adding topic {name}') from err
            record = TopicRecord(name, full_type, channel_id, qos_text, digest,
                                 serialization_format)
            self._topics[name] = record
            return record

    def write(self, topic: str, data: bytes, log_time_ns: int,
              publish_time_ns: int | None = None) -> None:
        """Append one serialized (CDR) message; ``publish_time_ns`` defaults to the log time.

        Raises KeyError for a topic not added, BagWriteError when the write fails.
        """
        record = self._topics[topic]
        if log_time_ns < 0:
            raise ValueError(f'log time {log_time_ns} ns is negative')
        with self._lock:
            if self._failure is not None or self._closed:
                self._check_open()
            try:
                self._mcap.add_message(
                    channel_id=record.channel_id, log_time=log_time_ns, data=data,
                    publish_time=log_time_ns if publish_time_ns is None else publish_time_ns)
            except OSError as err:
                raise self._fail(err, f'writing a message on {topic}') from err
            record.message_count += 1
            self._count += 1
            if self._start_ns is None or log_time_ns < self._start_ns:
                self._start_ns = log_time_ns
            if self._end_ns is None or log_time_ns > self._end_ns:
                self._end_ns = log_time_ns
            now = time.monotonic()
            if now >= self._next_flush:
                self._flush_locked(now)

    def add_metadata(self, name: str, data: Mapping[str, str]) -> None:
        """Add a metadata record (string keys and values), flushed to disk at once.

        The name ``rosbag2`` is reserved: that record is written by :meth:`close`.
        """
        if name == 'rosbag2':
            raise ValueError("metadata name 'rosbag2' is reserved for the bag metadata")
        items = {str(k): str(v) for k, v in data.items()}
        with self._lock:
            self._check_open()
            try:
                self._mcap.add_metadata(name, items)
            except OSError as err:
                raise self._fail(err, f'adding metadata {name}') from err
            self._metadata_names.append(name)
            self._flush_locked(time.monotonic())

    def set_custom_data(self, key: str, value: str) -> None:
        """Set one ``custom_data`` entry of the bag metadata (written at close)."""
        self.custom_data[str(key)] = str(value)

    # ---------------------------------------------------------------------------- flushing

    def _flush_locked(self, now: float) -> None:
        try:
            self._mcap.flush()
            os.fsync(self._stream.fileno())
        except OSError as err:
            raise self._fail(err, 'flushing') from err
        self._flushed_count = self._count
        self._next_flush = now + self.flush_period_s
        if self._on_flush is not None:
            self._on_flush(self._flushed_count)

    def flush(self) -> None:
        """Finish the chunk in progress, write it out and fsync the file."""
        with self._lock:
            self._check_open()
            self._flush_locked(time.monotonic())

    def maybe_flush(self) -> bool:
        """Flush if the flush period has passed and messages are pending; True if it did."""
        with self._lock:
            if self._closed or self._failure is not None:
                return False
            now = time.monotonic()
            if now < self._next_flush or self._flushed_count == self._count:
                return False
            self._flush_locked(now)
            return True

    # ----------------------------------------------------------------------------- closing

    def bag_metadata(self) -> dict[str, Any]:
        """The rosbag2 ``BagMetadata`` (version 9) of what was written so far."""
        start = self._start_ns or 0
        duration = (self._end_ns - start) if self._end_ns is not None else 0
        return {
            'version': ROSBAG2_VERSION,
            'storage_identifier': STORAGE_IDENTIFIER,
            'duration': {'nanoseconds': duration},
            'starting_time': {'nanoseconds_since_epoch': start},
            'message_count': self._count,
            'topics_with_message_count': [rec.metadata() for rec in self._topics.values()],
            'compression_format': '',
            'compression_mode': '',
            'relative_file_paths': [self.file_name],
            'files': [{
                'path': self.file_name,
                'starting_time': {'nanoseconds_since_epoch': start},
                'duration': {'nanoseconds': duration},
                'message_count': self._count,
            }],
            'custom_data': dict(self.custom_data),
            'ros_distro': ROS_DISTRO,
        }

    def close(self) -> None:
        """Write the bag metadata record, the summary and footer, then ``metadata.yaml``.

        Idempotent. If a write failed earlier, closes the file and raises BagWriteError
        (the file then has no summary; :mod:`.recover` can rewrite it).
        """
        with self._lock:
            if self._closed:
                return
            self._closed = True
            if self._failure is not None:
                try:
                    self._stream.close()
                except OSError:
                    pass
                raise BagWriteError(f'bag {self.path} is incomplete after an earlier write '
                                    f'error: {self._failure}') from self._failure
            meta = self.bag_metadata()
            try:
                self._mcap.flush()
                self._mcap.add_metadata('rosbag2', {'serialized_metadata': dump_yaml(meta)})
                self._mcap.finish()
                self._stream.flush()
                os.fsync(self._stream.fileno())
                self._stream.close()
                self._write_metadata_yaml(meta)
            except OSError as err:
                self._failure = err
                try:
                    self._stream.close()
                except OSError:
                    pass
                raise BagWriteError(f'closing bag {self.path} failed: {err}') from err
            self._flushed_count = self._count

    def _write_metadata_yaml(self, meta: dict[str, Any]) -> None:
        text = dump_yaml({'rosbag2_bagfile_information': meta})
        tmp = self.path / '.metadata.yaml.tmp'
        with open(tmp, 'w', encoding='utf-8') as out:
            out.write(text)
            out.flush()
            os.fsync(out.fileno())
        os.replace(tmp, self.path / 'metadata.yaml')
        try:
            fd = os.open(self.path, os.O_RDONLY)
        except OSError:
            return
        try:
            os.fsync(fd)
        except OSError:
            pass
        finally:
            os.close(fd)

    def __enter__(self) -> BagWriter:
        return self

    def __exit__(self, exc_type: type[BaseException] | None, exc: BaseException | None,
                 tb: TracebackType | None) -> None:
        if exc_type is None:
            self.close()
        else:
            try:
                self.close()
            except BagError:
                pass  # the exception in flight says more

    def __del__(self) -> None:  # pragma: no cover - best effort on garbage collection
        stream = getattr(self, '_stream', None)
        if stream is not None and not getattr(self, '_closed', True):
            try:
                stream.close()
            except Exception:  # noqa: BLE001
                pass

