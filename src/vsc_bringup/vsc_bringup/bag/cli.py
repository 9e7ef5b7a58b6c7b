"""``vsc_bag``: look into and repair the stack's bags without a ROS install (no rclpy).

    vsc_bag info BAG [--decode]           # like `ros2 bag info`, plus the stored run info
    vsc_bag recover FILE_OR_DIR [--out DIR]

``info`` reads ``metadata.yaml`` and the MCAP summary and says whether they agree; for a
file without a summary (a killed recorder) it counts what a streaming reader can still read
and points to ``recover``. With ``--decode`` it also decodes every message of a complete
bag with the definitions stored in it (``mcap_ros2``) and names the topics whose messages do
not decode: the recorder writes the bytes it takes and does not judge them, so a malformed
message from a foreign publisher is in the bag as it came (a report skips it with a note,
``vsc_replay`` sends it as it came, and the nodes refuse it). ``recover`` writes a new,
complete bag folder (default: a sibling ``<bag>_recovered``) and never modifies its input.

Exit status: 0 on success, 1 when the bag is incomplete or cannot be read, 2 on bad usage.
"""
from __future__ import annotations

import argparse
import datetime as _dt
import sys
from pathlib import Path
from typing import Sequence, TextIO

from .reader import decode_check, mcap_path, read_metadata_records, read_metadata_yaml
from .recover import recover
from .writer import RUN_METADATA_NAME, BagError

__all__ = ['main', 'info']


def _size(n: int) -> str:
    for unit in ('B', 'KiB', 'MiB', 'GiB'):
        if n < 1024 or unit == 'GiB':
            return f'{n:.1f} {unit}' if unit != 'B' else f'{n} B'
        n /= 1024
    return f'{n} B'  # pragma: no cover


def _time(ns: int) -> str:
    stamp = _dt.datetime.fromtimestamp(ns / 1e9, tz=_dt.timezone.utc)
    return f'{stamp:%b %d %Y %H:%M:%S}.{ns % 1_000_000_000 // 1_000_000:03d} UTC ({ns / 1e9:.9f})'


def _stream_count(path: Path) -> tuple[dict[str, int], str | None]:
    """Messages per topic a streaming reader gets from the file, and why it stopped."""
    from mcap.records import Channel, DataEnd, Message
    from mcap.stream_reader import StreamReader

    topics: dict[int, str] = {}
    counts: dict[str, int] = {}
    with open(path, 'rb') as stream:
        try:
            for record in StreamReader(stream, validate_crcs=True).records:
                if isinstance(record, Channel):
                    topics[record.id] = record.topic
                    counts.setdefault(record.topic, 0)
                elif isinstance(record, Message):
                    topic = topics.get(record.channel_id, f'<channel {record.channel_id}>')
                    counts[topic] = counts.get(topic, 0) + 1
                elif isinstance(record, DataEnd):
                    return counts, None
        except Exception as err:  # noqa: BLE001 - cut-off file
            return counts, f'{type(err).__name__} {err}'.strip()
    return counts, None


def _summary(path: Path):  # noqa: ANN202 - mcap.summary.Summary | None
    from mcap.reader import make_reader
    try:
        with open(path, 'rb') as stream:
            return make_reader(stream).get_summary()
    except Exception:  # noqa: BLE001 - no footer or summary
        return None


def info(bag: Path, out: TextIO | None = None, decode: bool = False) -> int:
    """Print what a bag holds (to ``out``, default stdout); 0 if complete and consistent
    (and, with ``decode``, every message decodes as its type)."""
    out = sys.stdout if out is None else out
    bag = Path(bag)
    path = mcap_path(bag)
    bag_dir = path.parent if bag.is_file() else bag
    meta = read_metadata_yaml(bag_dir) if (bag_dir / 'metadata.yaml').is_file() else None
    summary = _summary(path)
    status = 0
    print(f'Files:             {path.name}', file=out)
    print(f'Bag size:          {_size(path.stat().st_size)}', file=out)
    if meta is None or summary is None:
        counts, stopped = _stream_count(path)
        reasons = []
        if meta is None:
            reasons.append('no metadata.yaml')
        if summary is None:
            reasons.append('no MCAP summary/footer')
        print(f'State:             INCOMPLETE ({", ".join(reasons)}; recorder killed?)',
              file=out)
        print(f'Readable messages: {sum(counts.values())} (streaming'
              f'{"; stopped: " + stopped if stopped else ""})', file=out)
        for topic, count in counts.items():
            print(f'  {topic} | Count: {count}', file=out)
        print(f'Repair with:       vsc_bag recover {bag}', file=out)
        if decode:
            print('Decoded:           not checked (an incomplete bag: recover it, then '
                  'check the recovered one)', file=out)
        return 1
    print(f'Storage id:        {meta["storage_identifier"]}', file=out)
    print(f'ROS Distro:        {meta.get("ros_distro", "")}', file=out)
    duration = meta['duration']['nanoseconds']
    start = meta['starting_time']['nanoseconds_since_epoch']
    print(f'Duration:          {duration / 1e9:.9f}s', file=out)
    print(f'Start:             {_time(start)}', file=out)
    print(f'End:               {_time(start + duration)}', file=out)
    print(f'Messages:          {meta["message_count"]}', file=out)
    by_channel = {}
    if summary.statistics is not None:
        by_channel = {summary.channels[cid].topic: n
                      for cid, n in summary.statistics.channel_message_counts.items()
                      if cid in summary.channels}
    print('Topic information:', file=out)
    for entry in meta['topics_with_message_count']:
        topic = entry['topic_metadata']
        count = entry['message_count']
        flag = ''
        if by_channel.get(topic['name'], 0) != count:
            flag = f'  (MCAP statistics say {by_channel.get(topic["name"], 0)})'
            status = 1
        print(f'  Topic: {topic["name"]} | Type: {topic["type"]} | Count: {count} | '
              f'Serialization Format: {topic["serialization_format"]}{flag}', file=out)
    records = read_metadata_records(path)
    print(f'Metadata records:  {", ".join(records) or "(none)"}', file=out)
    run = records.get(RUN_METADATA_NAME)
    if run is not None:
        print(f'Recorded by:       {run.get("version", "(unknown)")}', file=out)
        params = run.get('parameters', '')
        print(f'Run parameters:    {len(params.splitlines())} lines of YAML '
              f'(vsc_bringup.bag.reader.read_run_parameters)', file=out)
    if decode:
        checked = decode_check(path)
        decoded = sum(ok for ok, _bad, _first in checked.values())
        bad = {topic: entry for topic, entry in checked.items() if entry[1]}
        failed = sum(entry[1] for entry in bad.values())
        print(f'Decoded:           {decoded} of {decoded + failed} messages '
              f'(mcap_ros2, with the definitions in the bag)', file=out)
        for topic, (_ok, n_bad, first) in bad.items():
            print(f'  {topic} | Undecodable: {n_bad} (first: {first})', file=out)
        if bad:
            status = 1
    return status


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of the ``vsc_bag`` console script."""
    parser = argparse.ArgumentParser(prog='vsc_bag', description=__doc__.split('\n')[0])
    sub = parser.add_subparsers(dest='command', required=True)
    p_info = sub.add_parser('info', help='show what a bag holds')
    p_info.add_argument('bag', type=Path, help='bag folder or .mcap file')
    p_info.add_argument('--decode', action='store_true',
                        help='also decode every message and name the topics whose messages '
                             'do not decode (reads the whole bag)')
    p_rec = sub.add_parser('recover', help='rewrite a cut-off MCAP into a complete bag')
    p_rec.add_argument('source', type=Path, help='the .mcap file or its bag folder')
    p_rec.add_argument('--out', type=Path, default=None,
                       help='new bag folder (default: <bag>_recovered beside the source)')
    args = parser.parse_args(argv)
    try:
        if args.command == 'info':
            return info(args.bag, decode=args.decode)
        report = recover(args.source, args.out)
        print(report.summary())
        return 0
    except (BagError, FileNotFoundError, OSError, KeyError, ValueError) as err:
        print(f'vsc_bag {args.command}: {err}', file=sys.stderr)
        return 1


if __name__ == '__main__':
    sys.exit(main())
