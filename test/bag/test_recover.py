"""recover: a file cut anywhere gives back exactly the messages of its complete chunks.

What "complete chunk" means is computed here from the raw bytes of the intact file
(bagcheck.walk), not by the code under test; the recovered bags are read with rosbags and
checked with bagcheck.
"""
from __future__ import annotations

import struct
from pathlib import Path

import pytest
import yaml

from bagcheck import check_mcap, walk
from mcap.opcode import Opcode

serialization = pytest.importorskip('rclpy.serialization')
from test_writer import TYPES, make_messages, share_json_hash, write_bag  # noqa: E402

from vsc_bringup.bag import BagWriter, cli, header_stamp_ns  # noqa: E402
from vsc_bringup.bag.reader import read_run_info, read_with_mcap, read_with_rosbags  # noqa: E402
from vsc_bringup.bag.recover import default_output, recover  # noqa: E402
from vsc_plant.ros_common import STREAM_QOS  # noqa: E402


@pytest.fixture(scope='module')
def intact(tmp_path_factory):
    """A complete bag with many small chunks, and its messages."""
    messages = make_messages(200)
    path = tmp_path_factory.mktemp('intact') / 'run'
    write_bag(path, messages, chunk_size=8 * 1024)
    return path, messages


def chunk_ends(mcap_file: Path) -> list[tuple[int, int]]:
    """(end offset, messages so far) after each chunk record of the data section."""
    buf = mcap_file.read_bytes()
    (summary_start,) = struct.unpack_from('<Q', buf, len(buf) - 8 - 20 - 0)
    out, total = [], 0
    for rec in walk(buf, 8, summary_start):
        if rec.opcode == Opcode.CHUNK:
            chunk = rec.parse()
            total += sum(1 for r in walk(chunk.data, 0, len(chunk.data))
                         if r.opcode == Opcode.MESSAGE)
            out.append((rec.offset + rec.length, total))
    return out


def test_complete_file_is_copied_whole(intact, tmp_path):
    path, messages = intact
    report = recover(path, tmp_path / 'copy')
    assert report.complete and report.stopped is None
    assert report.messages == len(messages)
    check_mcap(str(tmp_path / 'copy' / 'copy_0.mcap'))
    assert read_with_rosbags(tmp_path / 'copy').keys() == set(TYPES)


def test_cut_files_give_back_every_complete_chunk(intact, tmp_path):
    path, messages = intact
    source = path / 'run_0.mcap'
    data = source.read_bytes()
    ends = chunk_ends(source)
    assert len(ends) >= 5
    # Cut exactly at chunk ends, just after them, and in the middle of the next chunk.
    picked = sorted({0, 1, 2, len(ends) // 2, len(ends) - 2})
    cuts = []
    for k in picked:
        (end, count), (next_end, _) = ends[k], ends[k + 1]
        cuts += [(end, count), (end + 3, count), ((end + next_end) // 2, count)]
    for k, (cut, expected) in enumerate(cuts):
        cut_file = tmp_path / f'cut{k}.mcap'
        cut_file.write_bytes(data[:cut])
        out = tmp_path / f'fixed{k}'
        report = recover(cut_file, out)
        assert not report.complete and report.stopped
        assert report.messages == expected, (cut, report)
        check_mcap(str(out / f'fixed{k}_0.mcap'))
        got = read_with_rosbags(out)
        want: dict[str, list[int]] = {}
        for topic, _msg, t in messages[:expected]:
            want.setdefault(topic, []).append(t)
        for topic, times in want.items():
            assert [t for t, _ in got[topic]] == times
        assert read_run_info(out)['version'] == 'test 1.0'


def test_recovered_bag_keeps_qos_hash_and_definitions(intact, tmp_path):
    from mcap.reader import make_reader
    path, _ = intact
    data = (path / 'run_0.mcap').read_bytes()
    cut = tmp_path / 'run' / 'run_0.mcap'
    cut.parent.mkdir()
    cut.write_bytes(data[:len(data) // 2])
    report = recover(cut.parent)
    assert report.bag_dir == default_output(cut.parent) == tmp_path / 'run_recovered'
    with open(path / 'run_0.mcap', 'rb') as a, \
            open(report.bag_dir / 'run_recovered_0.mcap', 'rb') as b:
        old, new = make_reader(a).get_summary(), make_reader(b).get_summary()
    old_channels = {c.topic: c for c in old.channels.values()}
    for channel in new.channels.values():
        assert channel.metadata == old_channels[channel.topic].metadata
        assert channel.metadata['topic_type_hash'] == share_json_hash(TYPES[channel.topic])
        assert new.schemas[channel.schema_id].data == \
            old.schemas[old_channels[channel.topic].schema_id].data
    meta = yaml.safe_load((report.bag_dir / 'metadata.yaml').read_text())
    info = meta['rosbag2_bagfile_information']
    assert info['message_count'] == report.messages
    assert info['relative_file_paths'] == ['run_recovered_0.mcap']
    # the cut-off rosbag2 record (written at close) is gone: the version comes from vsc_run's
    assert info['custom_data'] == {'vsc_version': 'test 1.0'}
    assert sum(len(v) for v in read_with_mcap(report.bag_dir).values()) == report.messages


def test_cli_info_and_recover(intact, tmp_path, capsys):
    path, messages = intact
    assert cli.main(['info', str(path)]) == 0
    out = capsys.readouterr().out
    assert f'Messages:          {len(messages)}' in out
    assert '/vsc/odom' in out and 'vsc_run' in out
    data = (path / 'run_0.mcap').read_bytes()
    cut = tmp_path / 'killed'
    cut.mkdir()
    (cut / 'killed_0.mcap').write_bytes(data[:len(data) * 2 // 3])
    assert cli.main(['info', str(cut)]) == 1
    assert 'INCOMPLETE' in capsys.readouterr().out
    assert cli.main(['recover', str(cut), '--out', str(tmp_path / 'fixed')]) == 0
    assert 'recovered' in capsys.readouterr().out
    assert cli.main(['info', str(tmp_path / 'fixed')]) == 0
    assert cli.main(['recover', str(cut), '--out', str(tmp_path / 'fixed')]) == 1  # not empty


def test_a_service_event_topic_is_recovered_not_taken_for_a_cut(tmp_path):
    """rosbag2 records service introspection as pkg/srv/Name_Event: a complete file with such
    a topic is recovered whole (its type name stopped recovery there, as if the file were
    cut, and recovery still ended well)."""
    from mcap.writer import Writer
    src = tmp_path / 'svc'
    src.mkdir()
    with open(src / 'svc_0.mcap', 'wb') as f:
        w = Writer(f)
        w.start(profile='ros2')
        clock = w.register_schema('rosgraph_msgs/msg/Clock', 'ros2msg',
                                  b'builtin_interfaces/Time clock\n')
        event = w.register_schema('example_interfaces/srv/AddTwoInts_Event', 'ros2msg',
                                  b'uint8 x\n')
        meta = {'offered_qos_profiles': '', 'topic_type_hash': ''}
        c1 = w.register_channel('/clock', 'cdr', clock, meta)
        c2 = w.register_channel('/add/_service_event', 'cdr', event, meta)
        for k in range(100):
            w.add_message(c1, k, b'\x00\x01\x00\x00' + bytes(8), k)
            w.add_message(c2, k, b'\x00\x01\x00\x00\x01', k)
        w.finish()
    report = recover(src, tmp_path / 'out')
    assert report.complete and report.stopped is None, report.summary()
    assert report.counts == {'/clock': 100, '/add/_service_event': 100}


def test_cli_info_decode_names_the_messages_that_do_not_decode(intact, tmp_path, capsys):
    """info --decode reads every message: the intact bag decodes whole; a bag holding one
    odometry cut to 60 bytes (as the recorder would take it from a foreign publisher) is
    complete and consistent for plain info, and --decode names that message."""
    path, messages = intact
    assert cli.main(['info', '--decode', str(path)]) == 0
    out = capsys.readouterr().out
    assert f'Decoded:           {len(messages)} of {len(messages)} messages' in out
    assert 'Undecodable' not in out

    good = [serialization.serialize_message(m) for topic, m, _t in messages[:8]
            if topic == '/vsc/odom']
    bag = tmp_path / 'foreign'
    with BagWriter(bag) as writer:
        writer.add_topic('/vsc/odom', TYPES['/vsc/odom'], STREAM_QOS)
        for data in good:
            writer.write('/vsc/odom', data, header_stamp_ns(data))
        cut = good[0][:60]
        writer.write('/vsc/odom', cut, header_stamp_ns(cut))
    assert cli.main(['info', str(bag)]) == 0           # the bag itself is sound
    assert 'Decoded' not in capsys.readouterr().out
    assert cli.main(['info', '--decode', str(bag)]) == 1
    out = capsys.readouterr().out
    assert f'Decoded:           {len(good)} of {len(good) + 1} messages' in out
    assert '/vsc/odom | Undecodable: 1 (first: ' in out
    # an incomplete bag is not decoded: it says so and points to recover
    data = (path / 'run_0.mcap').read_bytes()
    (tmp_path / 'killed').mkdir()
    (tmp_path / 'killed' / 'killed_0.mcap').write_bytes(data[:len(data) // 2])
    assert cli.main(['info', '--decode', str(tmp_path / 'killed')]) == 1
    out = capsys.readouterr().out
    assert 'INCOMPLETE' in out and 'Decoded:           not checked' in out


def test_decode_check_counts_channels_without_a_decoder(tmp_path):
    """A channel whose schema does not parse and one in another encoding: every message of
    each is counted as undecodable with the reason, and the check does not raise."""
    from mcap.writer import Writer

    from vsc_bringup.bag.reader import decode_check
    path = tmp_path / 'odd.mcap'
    with open(path, 'wb') as stream:
        writer = Writer(stream)
        writer.start(profile='ros2', library='test')
        broken = writer.register_schema(name='pkg/msg/Broken', encoding='ros2msg',
                                        data=b'float64 x\nnot a field line at all !!\n')
        writer.register_channel('/broken', 'cdr', broken)
        writer.register_channel('/json', 'json', 0)
        for i in range(3):
            writer.add_message(1, i, b'\x00\x01\x00\x00' + bytes(8), i)
            writer.add_message(2, i, b'{"x": 1}', i)
        writer.finish()
    checked = decode_check(path)
    assert checked.keys() == {'/broken', '/json'}
    assert checked['/broken'][:2] == (0, 3) and checked['/json'][:2] == (0, 3)
    assert "message encoding 'json'" in checked['/json'][2]
    assert checked['/broken'][2]                      # the parser's own reason
