"""Read bags back (pure Python, no rclpy): for tests, reports and the ``vsc_bag`` tool.

Two independent readers are offered, so that what :mod:`.writer` produced is checked by code
that did not write it:

- :func:`read_with_rosbags`: rosbags' ``AnyReader`` on the bag folder (reads ``metadata.yaml``
  and the MCAP summary and indexes; decodes with the definitions stored in the bag);
- :func:`read_with_mcap`: the ``mcap`` seeking reader with ``mcap_ros2``'s decoder.

Both return ``{topic: [(log_time_ns, message), ...]}`` in log-time order. The run parameters
stored by the recorder (metadata record ``vsc_run``) come back with :func:`read_run_info`.
"""
from __future__ import annotations

from pathlib import Path
from typing import Any, Callable, Iterator, Sequence

import yaml

from .writer import RUN_METADATA_NAME

__all__ = ['mcap_path', 'read_metadata_yaml', 'read_with_rosbags', 'read_with_mcap',
           'decode_check', 'read_metadata_records', 'read_run_info', 'read_run_parameters']

Messages = dict[str, list[tuple[int, Any]]]


class SplitBagError(OSError):
    """A bag split over several files (``ros2 bag record --max-bag-size``): the readers here
    read one file, and would otherwise silently read only the first."""


def mcap_path(bag: Path | str) -> Path:
    """The MCAP file of a bag: the path itself if a file, else the file metadata.yaml names
    (or the only ``*.mcap`` in the folder); :class:`SplitBagError` if it names several."""
    bag = Path(bag)
    if bag.is_file():
        return bag
    meta = bag / 'metadata.yaml'
    if meta.is_file():
        info = read_metadata_yaml(bag)
        files = info.get('relative_file_paths') or []
        if len(files) > 1:
            raise SplitBagError(f'{bag}: split over {len(files)} files ({", ".join(files)}); '
                                'only single-file bags are read here (give one file\'s path '
                                'to read that part)')
        if files:
            return bag / Path(files[0]).name
    found = sorted(bag.glob('*.mcap'))
    if len(found) != 1:
        raise FileNotFoundError(f'{bag}: expected one .mcap file, found {len(found)}')
    return found[0]


def read_metadata_yaml(bag_dir: Path | str) -> dict[str, Any]:
    """The ``rosbag2_bagfile_information`` mapping of a bag folder's metadata.yaml."""
    text = (Path(bag_dir) / 'metadata.yaml').read_text(encoding='utf-8')
    return yaml.safe_load(text)['rosbag2_bagfile_information']


def _sorted(messages: Messages) -> Messages:
    return {topic: sorted(items, key=lambda item: item[0]) for topic, items in messages.items()}


def read_with_rosbags(bag_dir: Path | str) -> Messages:
    """Every message of a bag folder, decoded by rosbags (``AnyReader``)."""
    from rosbags.highlevel import AnyReader

    out: Messages = {}
    with AnyReader([Path(bag_dir)]) as reader:
        for conn in reader.connections:
            out.setdefault(conn.topic, [])
        for conn, timestamp, raw in reader.messages():
            out[conn.topic].append((timestamp, reader.deserialize(raw, conn.msgtype)))
    return _sorted(out)


def _iter_decoded(bag: Path | str, topics: Sequence[str] | None,
                  on_error: Callable[[str, Exception], None] | None
                  ) -> Iterator[tuple[str, int, Any]]:
    """(topic, log time [ns], decoded message) in file order, decoded by ``mcap`` +
    ``mcap_ros2`` with the bag's own schemas; first (topic, 0, None) for each topic of the
    summary. A message that does not decode raises, or with ``on_error`` is passed to it
    (topic, the decoder's exception) and skipped; so is every message of a channel that has
    no decoder (no schema, an encoding other than CDR, a schema that does not parse)."""
    from mcap.reader import make_reader
    from mcap_ros2.decoder import DecoderFactory

    factory = DecoderFactory()
    decoders: dict[int, Any] = {}
    with open(mcap_path(bag), 'rb') as stream:
        reader = make_reader(stream)
        summary = reader.get_summary()
        if summary is not None:
            for channel in summary.channels.values():
                if topics is None or channel.topic in topics:
                    yield channel.topic, 0, None
        for schema, channel, message in reader.iter_messages(
                topics=list(topics) if topics is not None else None, log_time_order=False):
            decode = decoders.get(channel.id)
            if decode is None:
                decode = decoders[channel.id] = _decoder(factory, channel, schema)
            try:
                if isinstance(decode, Exception):
                    raise decode
                decoded = decode(message.data)
            except Exception as err:                # noqa: BLE001 - any decoder failure
                if on_error is None:
                    raise
                on_error(channel.topic, err)
                continue
            yield channel.topic, message.log_time, decoded


def _decoder(factory: Any, channel: Any, schema: Any) -> Callable[[bytes], Any] | Exception:
    """The channel's decoder, or the exception that says why it has none."""
    try:
        decode = factory.decoder_for(channel.message_encoding, schema)
    except Exception as err:                        # noqa: BLE001 - a schema that does not parse
        return err
    if decode is None:
        return ValueError(f'no ROS 2 decoder for {channel.topic}: message encoding '
                          f'{channel.message_encoding!r}, schema '
                          f'{getattr(schema, "encoding", None)!r}')
    return decode


def read_with_mcap(bag: Path | str, *, topics: Sequence[str] | None = None,
                   undecodable: dict[str, int] | None = None) -> Messages:
    """Every message of a bag (folder or .mcap file), decoded by ``mcap`` + ``mcap_ros2``
    (only those of ``topics`` if given).

    A message whose bytes do not decode as its type (a truncated message that the recorder
    took as it came: it records bytes, it does not judge them) raises, unless
    ``undecodable`` is given: then it is skipped and counted there by topic, and the rest of
    the bag is read (a report of a run then still has its run).
    """
    def count(topic: str, _err: Exception) -> None:
        undecodable[topic] = undecodable.get(topic, 0) + 1

    out: Messages = {}
    for topic, log_time, decoded in _iter_decoded(
            bag, topics, None if undecodable is None else count):
        items = out.setdefault(topic, [])
        if decoded is not None:
            items.append((log_time, decoded))
    return _sorted(out)


def decode_check(bag: Path | str) -> dict[str, tuple[int, int, str | None]]:
    """Decode every message of a bag without keeping it (bounded memory): per topic
    (messages decoded, messages that do not decode, the first decoder error or None)."""
    found: dict[str, list] = {}

    def failed(topic: str, err: Exception) -> None:
        entry = found.setdefault(topic, [0, 0, None])
        entry[1] += 1
        if entry[2] is None:
            kind = type(err)
            name = (kind.__name__ if kind.__module__ == 'builtins'
                    else f'{kind.__module__}.{kind.__name__}')
            entry[2] = f'{name}: {err}'.strip()

    for topic, _log_time, decoded in _iter_decoded(bag, None, failed):
        entry = found.setdefault(topic, [0, 0, None])
        if decoded is not None:
            entry[0] += 1
    return {topic: (ok, bad, first) for topic, (ok, bad, first) in found.items()}


def iter_raw(bag: Path | str, topics: Sequence[str] | None = None
             ) -> Iterator[tuple[str, int, bytes]]:
    """Stream (topic, log time [ns], CDR bytes) of a bag in log-time order, without decoding:
    bounded memory for bags of any size (decode with :mod:`vsc_plant.wire` or rclpy)."""
    from mcap.reader import make_reader

    with open(mcap_path(bag), 'rb') as stream:
        reader = make_reader(stream)
        # log-time order, chunk by chunk through the index: about 26 MB for a 1.3 GB bag
        # (file order reads the whole file's records first: 680 MB for the same bag)
        for _schema, channel, message in reader.iter_messages(
                topics=list(topics) if topics is not None else None, log_time_order=True):
            yield channel.topic, message.log_time, message.data


def read_metadata_records(bag: Path | str) -> dict[str, dict[str, str]]:
    """The MCAP metadata records of a bag by name (the last one wins for a repeated name).

    Reads through the summary's metadata index when the file has one, else streams the file
    (a footer-less file left by a killed recorder).
    """
    from mcap.reader import NonSeekingReader, make_reader

    path = mcap_path(bag)
    out: dict[str, dict[str, str]] = {}
    try:
        with open(path, 'rb') as stream:
            for record in make_reader(stream).iter_metadata():
                out[record.name] = dict(record.metadata)
        return out
    except Exception:  # noqa: BLE001 - no summary: fall back to streaming
        out.clear()
    with open(path, 'rb') as stream:
        try:
            for record in NonSeekingReader(stream).iter_metadata():
                out[record.name] = dict(record.metadata)
        except Exception:  # noqa: BLE001 - truncated tail: keep what was read
            pass
    return out


def read_run_info(bag: Path | str) -> dict[str, Any]:
    """How the run was made: ``{'parameters': {...}, 'version': '...', ...}`` from ``vsc_run``.

    ``parameters`` is parsed from its YAML text; other keys are returned as stored. Empty if
    the bag has no ``vsc_run`` record.
    """
    record = read_metadata_records(bag).get(RUN_METADATA_NAME)
    if record is None:
        return {}
    info: dict[str, Any] = dict(record)
    if 'parameters' in info:
        info['parameters'] = yaml.safe_load(info['parameters']) or {}
    return info


def read_run_parameters(bag: Path | str) -> dict[str, Any]:
    """The stored run parameters (``vsc_run`` / ``parameters``), or {}."""
    return read_run_info(bag).get('parameters', {})
