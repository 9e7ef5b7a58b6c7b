"""The DDS environment of the bring-up tools: discovery on this machine only, and quick.

:func:`local_environment` fills in, where the caller (or the user's shell) has not set them:

* ``ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST``: discovery traffic stays on loopback;
* ``FASTRTPS_DEFAULT_PROFILES_FILE``: :data:`FASTDDS_PROFILE`, which makes a Fast DDS
  participant announce itself every 0.5 s instead of every 3 s, so that a process that joins
  a running loop is found within about a second (the file says why and what was measured).
  Other RMW implementations ignore it.

``vsc_run``, the soak, the replay, the evaluation, the tests and the benchmarks call it before
their first rclpy context and for every child process. The nodes' own ``main`` does not: under
``ros2 run`` the DDS settings are the user's; export the same variable to get the same start-up.
"""
from __future__ import annotations

from importlib import resources
from pathlib import Path
from typing import MutableMapping

#: The Fast DDS participant profile shipped with vsc_bringup (config/fastdds_discovery.xml).
FASTDDS_PROFILE = Path(str(resources.files('vsc_bringup') / 'config' / 'fastdds_discovery.xml'))


def local_environment(env: MutableMapping[str, str]) -> MutableMapping[str, str]:
    """Set the two variables in ``env`` (e.g. ``os.environ``, or a child's copy) unless set;
    returns ``env``. Fast DDS reads the profile file when a process makes its first
    participant: call this before ``rclpy.init``."""
    env.setdefault('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')
    env.setdefault('FASTRTPS_DEFAULT_PROFILES_FILE', str(FASTDDS_PROFILE))
    return env
