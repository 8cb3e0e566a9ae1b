<?xml version="1.0" encoding="UTF-8" ?>
<!-- Fast DDS (the Jazzy default RMW) for camera images on one machine: a 32 MiB shared-memory segment
     per participant instead of the default 512 kB, so a 921 600-byte 640x480 rgb8 frame goes whole
     through shared memory. Without it Fast DDS lost a quarter to a half of such best-effort frames on a
     loaded machine (docs/RESULTS.md, "Recording the camera"). Use it for every process of the graph:
       export FASTRTPS_DEFAULT_PROFILES_FILE=$(ros2 pkg prefix irldc_ros)/share/irldc_ros/config/fastdds_large_data.xml
-->
<profiles xmlns="http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles">
  <transport_descriptors>
    <transport_descriptor>
      <transport_id>shm_large</transport_id>
      <type>SHM</type>
      <segment_size>33554432</segment_size>
      <maxMessageSize>4194304</maxMessageSize>
    </transport_descriptor>
    <transport_descriptor>
      <transport_id>udp</transport_id>
      <type>UDPv4</type>
    </transport_descriptor>
  </transport_descriptors>
  <participant profile_name="large_data" is_default_profile="true">
    <rtps>
      <userTransports>
        <transport_id>shm_large</transport_id>
        <transport_id>udp</transport_id>
      </userTransports>
      <useBuiltinTransports>false</useBuiltinTransports>
    </rtps>
  </participant>
</profiles>
