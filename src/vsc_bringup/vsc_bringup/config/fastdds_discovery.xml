<?xml version="1.0" encoding="UTF-8" ?>
<!--
  Fast DDS participant profile of the VSC bring-up tools (vsc_bringup.dds.local_environment):
  vsc_run, the soak, the replay, the tests and the benchmarks point FASTRTPS_DEFAULT_PROFILES_FILE
  here unless it is already set. It changes one value and nothing about transports or peers
  (ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST still keeps discovery on loopback).

  leaseAnnouncement: how often a participant announces itself to the others once its five
  initial announcements (100 ms apart) are out. Fast DDS's default is 3 s
  (DiscoverySettings::leaseDuration_announcementperiod = {3, 0}; the lease duration, 20 s,
  stays). When a process starting beside others is not heard in that first half second, they
  find it only at its next announcement. On this project's machine, four processes started
  one after the other (recorder, controller, allocator, then a plant waiting for every peer; a
  /tmp script of the session that made this file) waited about 3 s for a peer in 5 of 24
  start-ups with the default, and never more than 1.06 s in 26 with 0.5 s.
-->
<dds xmlns="http://www.eprosima.com">
  <profiles>
    <participant profile_name="vsc_local_discovery" is_default_profile="true">
      <rtps>
        <builtin>
          <discovery_config>
            <leaseAnnouncement>
              <sec>0</sec>
              <nanosec>500000000</nanosec>
            </leaseAnnouncement>
          </discovery_config>
        </builtin>
      </rtps>
    </participant>
  </profiles>
</dds>
