"""The bring-up tools' DDS environment (vsc_bringup.dds): what it sets, what it leaves to the
user, and that Fast DDS loads the shipped participant profile without an error."""
from __future__ import annotations

import os
import subprocess
import sys
import xml.etree.ElementTree as ET

import pytest

from vsc_bringup.dds import FASTDDS_PROFILE, local_environment

NS = {'dds': 'http://www.eprosima.com'}
#: Fast DDS's participant announcement period and lease duration by default [s]
#: (DiscoverySettings::leaseDuration_announcementperiod = {3, 0}, leaseDuration = {20, 0})
DEFAULT_ANNOUNCEMENT_S, DEFAULT_LEASE_S = 3.0, 20.0


def test_fills_in_what_is_not_set_and_keeps_what_is():
    env = local_environment({})
    assert env == {'ROS_AUTOMATIC_DISCOVERY_RANGE': 'LOCALHOST',
                   'FASTRTPS_DEFAULT_PROFILES_FILE': str(FASTDDS_PROFILE)}
    mine = {'ROS_AUTOMATIC_DISCOVERY_RANGE': 'SUBNET', 'FASTRTPS_DEFAULT_PROFILES_FILE': '/my.xml'}
    assert local_environment(dict(mine)) == mine


def test_the_profile_announces_faster_than_the_default_and_touches_nothing_else():
    root = ET.parse(FASTDDS_PROFILE).getroot()
    participants = root.findall('dds:profiles/dds:participant', NS)
    assert len(participants) == 1 and participants[0].get('is_default_profile') == 'true'
    rtps = participants[0].find('dds:rtps', NS)
    # one setting only: no transports, peers or QoS that would override the RMW's own
    assert [e.tag.split('}')[1] for e in rtps.iter()] == [
        'rtps', 'builtin', 'discovery_config', 'leaseAnnouncement', 'sec', 'nanosec']
    period = rtps.find('dds:builtin/dds:discovery_config/dds:leaseAnnouncement', NS)
    seconds = int(period.find('dds:sec', NS).text) + int(period.find('dds:nanosec', NS).text) * 1e-9
    assert 0.0 < seconds < DEFAULT_ANNOUNCEMENT_S
    assert seconds < DEFAULT_LEASE_S / 10          # a peer is never dropped for silence


def _fast_dds_log(profile: str, ros_env) -> str:
    """What a process that makes a participant and a node with ``profile`` prints (Fast DDS
    logs its errors to standard output)."""
    env = dict(ros_env, FASTRTPS_DEFAULT_PROFILES_FILE=profile)
    code = ('import rclpy; rclpy.init(); node = rclpy.create_node("profile_check"); '
            'node.destroy_node(); rclpy.shutdown(); print("made")')
    result = subprocess.run([sys.executable, '-c', code], env=env, capture_output=True,
                            text=True, timeout=60)
    assert result.returncode == 0 and 'made' in result.stdout, result.stderr
    return result.stdout + result.stderr


@pytest.mark.ros
def test_fast_dds_loads_the_profile_without_an_error(ros_env, tmp_path):
    assert os.environ['FASTRTPS_DEFAULT_PROFILES_FILE']      # set by conftest for every test
    assert 'XMLPARSER' not in _fast_dds_log(str(FASTDDS_PROFILE), ros_env)
    # ... where a file it cannot read is reported (so the check above can fail)
    broken = tmp_path / 'broken.xml'
    broken.write_text(FASTDDS_PROFILE.read_text().replace('</leaseAnnouncement>', ''))
    assert 'XMLPARSER' in _fast_dds_log(str(broken), ros_env)
