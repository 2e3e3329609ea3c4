<?xml version="1.0" encoding="UTF-8"?>
<!-- The Fast DDS profile every tactile node and tool loads unless the user names their own
     (FASTRTPS_DEFAULT_PROFILES_FILE / FASTDDS_DEFAULT_PROFILES_FILE) or sets
     TACTILE_FASTDDS_PROFILE=off. What it sets and why: tactile_common/ros/middleware/fastdds.py
     (the "Fast DDS profile" workaround row) and docs/ros_graph.md "Cost per message". -->
<dds xmlns="http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles">
  <profiles>
    <transport_descriptors>
      <!-- same-host data: shared memory, with a segment that holds a publisher's whole
           history of 64 x 64 images (depth 100 x 16.4 kB) instead of the 512 kB default -->
      <transport_descriptor>
        <transport_id>tactile_shm</transport_id>
        <type>SHM</type>
        <segment_size>4194304</segment_size>
      </transport_descriptor>
      <!-- discovery: loopback only (the profile is used only with
           ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST, the project's default) -->
      <transport_descriptor>
        <transport_id>tactile_udp</transport_id>
        <type>UDPv4</type>
        <interfaceWhiteList>
          <address>127.0.0.1</address>
        </interfaceWhiteList>
      </transport_descriptor>
    </transport_descriptors>
    <participant profile_name="tactile_participant" is_default_profile="true">
      <rtps>
        <userTransports>
          <transport_id>tactile_shm</transport_id>
          <transport_id>tactile_udp</transport_id>
        </userTransports>
        <useBuiltinTransports>false</useBuiltinTransports>
        <!-- a participant re-announces itself every 0.25 s instead of every 3 s: a new one
             (a node, tactile inspect) learns the others at their next announcement, so its
             discovery stalls 0.25 s at most, not up to 3 s; the cost is measured by
             benchmarks/bench_discovery.py -->
        <builtin>
          <discovery_config>
            <leaseAnnouncement>
              <sec>0</sec>
              <nanosec>250000000</nanosec>
            </leaseAnnouncement>
          </discovery_config>
        </builtin>
      </rtps>
    </participant>
  </profiles>
</dds>
