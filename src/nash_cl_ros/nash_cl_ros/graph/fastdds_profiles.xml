<?xml version="1.0" encoding="UTF-8"?>
<!-- Fast DDS defaults of the nash_cl graph (graph/dds.py sets FASTRTPS_DEFAULT_PROFILES_FILE to
     this file in every node and in run_game, unless it is already set). Two timings only:
     - initial announcements: 40 at 10 Hz (Fast DDS: 5 at 10 Hz, then one every 3 s). A node
       that joins more than half a second after another only learned of it at that one's next
       3 s announcement: the plant then held State 0 for about 2.7 s.
     - the writers' heartbeat period 0.1 s (Fast DDS: 3 s): a node's last samples are
       acknowledged, which it waits for before it exits, within about 0.1 s instead of 0.7 s. -->
<profiles xmlns="http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles">
  <participant profile_name="nash_cl_participant" is_default_profile="true">
    <rtps>
      <builtin>
        <discovery_config>
          <initialAnnouncements>
            <count>40</count>
            <period><nanosec>100000000</nanosec></period>
          </initialAnnouncements>
        </discovery_config>
      </builtin>
    </rtps>
  </participant>
  <data_writer profile_name="nash_cl_writer" is_default_profile="true">
    <times>
      <heartbeatPeriod><nanosec>100000000</nanosec></heartbeatPeriod>
    </times>
  </data_writer>
</profiles>
