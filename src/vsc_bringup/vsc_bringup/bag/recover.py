"""Rewrite an incomplete MCAP file (a recorder killed mid-run) into a complete bag (no rclpy).

A recorder killed with SIGKILL, or a machine that lost power, leaves a file with no summary
and no footer, cut anywhere, possibly inside a record. Seeking readers (``ros2 bag``,
rosbags, ``make_reader`` on a file) need the summary and refuse it. The chunks written before
the last flush are intact, though, and a streaming reader reads them front to back.

:func:`recover` streams the file (``mcap.stream_reader.StreamReader``, chunk CRCs checked),
keeps every schema, channel (with its QoS and type-hash metadata), message (log and publish
time) and metadata record up to the first record that is cut off or corrupt, and writes them
with :class:`.writer.BagWriter` into a new bag folder: MCAP with summary, indexes and footer,
plus ``metadata.yaml``. The ``rosbag2`` metadata record is regenerated (its ``custom_data`` is
carried over when the source had one; without it, a recorder killed before closing, the
stack's version is taken from the ``vsc_run`` record). The source is never modified.

A complete file may be recovered too: that is a plain copy, with ``complete=True``.
"""
from __future__ import annotations

import re
import struct
from dataclasses import dataclass, field
from pathlib import Path

import yaml
from mcap.exceptions import EndOfFile
from mcap.records import Channel, DataEnd, Footer, Message, Metadata, Schema
from mcap.stream_reader import StreamReader

from .writer import RUN_METADATA_NAME, BagError, BagWriter

__all__ = ['RecoveryReport', 'recover', 'default_output', 'source_file']


@dataclass
class RecoveryReport:
    """What :func:`recover` found and wrote."""

    source: Path
    bag_dir: Path
    messages: int = 0
    counts: dict[str, int] = field(default_factory=dict)
    schemas: int = 0
    channels: int = 0
    metadata: list[str] = field(default_factory=list)
    complete: bool = False        # the source reached its data end (it was not cut off)
    stopped: str | None = None    # why reading stopped early, if it did
    skipped: int = 0              # messages on channels never declared (should stay 0)
    start_ns: int | None = None
    end_ns: int | None = None

    def summary(self) -> str:
        """A few human-readable lines."""
        state = 'complete source' if self.complete else f'incomplete source ({self.stopped})'
        lines = [f'recovered {self.messages} messages on {len(self.counts)} topics from '
                 f'{self.source} ({state})', f'wrote bag {self.bag_dir}']
        lines += [f'  {topic}: {count}' for topic, count in self.counts.items()]
        if self.metadata:
            lines.append(f'  metadata records: {", ".join(self.metadata)}')
        if self.skipped:
            lines.append(f'  skipped {self.skipped} messages on undeclared channels')
        return '\n'.join(lines)


def source_file(source: Path | str) -> Path:
    """The MCAP file to recover: ``source`` itself, or the single ``*.mcap`` in a folder."""
    source = Path(source)
    if source.is_file():
        return source
    if source.is_dir():
        found = sorted(source.glob('*.mcap'))
        if len(found) != 1:
            raise FileNotFoundError(f'{source}: expected one .mcap file, found {len(found)}')
        return found[0]
    raise FileNotFoundError(f'{source}: no such file or folder')


def default_output(source: Path | str) -> Path:
    """Where :func:`recover` writes by default: a sibling folder ``<bag>_recovered``.

    For a folder, or a file named like rosbag2's ``<folder>_<n>.mcap``, the bag is the
    folder; for any other file, the file's stem.
    """
    source = Path(source)
    if source.is_dir():
        return source.parent / f'{source.name}_recovered'
    parent = source.parent
    if re.fullmatch(re.escape(parent.name) + r'_\d+\.mcap', source.name):
        return parent.parent / f'{parent.name}_recovered'
    return parent / f'{source.stem}_recovered'


def recover(source: Path | str, out_dir: Path | str | None = None, *,
            chunk_size: int | None = None) -> RecoveryReport:
    """Stream ``source`` (an .mcap file or a bag folder) into a new, complete bag folder.

    :param out_dir: the new bag folder (must not exist or be empty); default
        :func:`default_output`.
    :param chunk_size: chunk size of the new file; default the writer's (768 KiB).
    """
    path = source_file(source)
    out = Path(out_dir) if out_dir is not None else default_output(source)
    report = RecoveryReport(source=path, bag_dir=out)
    kwargs = {'flush_period_s': 3600.0}
    if chunk_size is not None:
        kwargs['chunk_size'] = chunk_size
    schemas: dict[int, Schema] = {}
    topics: dict[int, str] = {}
    custom_data: dict[str, str] = {}
    run_version: str | None = None
    saw_rosbag2 = False

    with BagWriter(out, **kwargs) as writer, open(path, 'rb') as stream:
        reader = StreamReader(stream, validate_crcs=True)
        try:
            for record in reader.records:
                if isinstance(record, Message):
                    topic = topics.get(record.channel_id)
                    if topic is None:
                        report.skipped += 1
                        continue
                    writer.write(topic, record.data, record.log_time, record.publish_time)
                    report.messages += 1
                    report.counts[topic] = report.counts.get(topic, 0) + 1
                    if report.start_ns is None or record.log_time < report.start_ns:
                        report.start_ns = record.log_time
                    if report.end_ns is None or record.log_time > report.end_ns:
                        report.end_ns = record.log_time
                elif isinstance(record, Schema):
                    if record.id not in schemas:
                        report.schemas += 1
                    schemas[record.id] = record
                elif isinstance(record, Channel):
                    if record.id in topics:
                        continue
                    schema = schemas.get(record.schema_id)
                    if schema is None:
                        raise ValueError(f'channel {record.topic} refers to missing schema '
                                         f'{record.schema_id}')
                    writer.add_topic(
                        record.topic, schema.name,
                        record.metadata.get('offered_qos_profiles', ''),
                        definition=schema.data.decode('utf-8'),
                        type_hash=record.metadata.get('topic_type_hash', ''),
                        serialization_format=record.message_encoding,
                        schema_encoding=schema.encoding)
                    topics[record.id] = record.topic
                    report.channels += 1
                    report.counts.setdefault(record.topic, 0)
                elif isinstance(record, Metadata):
                    if record.name == 'rosbag2':
                        custom_data.update(_custom_data(record.metadata))
                        saw_rosbag2 = True
                        continue
                    writer.add_metadata(record.name, record.metadata)
                    report.metadata.append(record.name)
                    if record.name == RUN_METADATA_NAME and record.metadata.get('version'):
                        run_version = record.metadata['version']
                elif isinstance(record, (DataEnd, Footer)):
                    report.complete = True
                    break
        except (BagError, OSError):
            raise  # our own write failing, or the source unreadable: not a cut-off file
        except Exception as err:  # noqa: BLE001 - any cut or corrupt record ends the data
            report.stopped = _describe(err)
        # a recorder killed before closing never wrote its rosbag2 record: the stack's version
        # is also in the vsc_run record
        if not saw_rosbag2 and run_version is not None:
            custom_data['vsc_version'] = run_version
        for key, value in custom_data.items():
            writer.set_custom_data(key, value)
    return report


def _custom_data(record: dict[str, str]) -> dict[str, str]:
    try:
        meta = yaml.safe_load(record.get('serialized_metadata', '')) or {}
        data = meta.get('custom_data') or {}
        return {str(k): str(v) for k, v in data.items()}
    except (yaml.YAMLError, AttributeError):
        return {}


def _describe(err: BaseException) -> str:
    if isinstance(err, (EndOfFile, struct.error)):
        return 'file ends inside a record (cut off)'
    name = type(err).__name__
    text = str(err)
    return f'{name}: {text}' if text else name
