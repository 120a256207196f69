<?xml version="1.0" encoding="UTF-8" ?>
<!-- FastDDS profile for the live tests: one UDPv4 transport bound to 127.0.0.1, builtin
     transports (shared memory, all-interface UDP) off, so no DDS traffic leaves loopback. -->
<profiles xmlns="http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles">
  <transport_descriptors>
    <transport_descriptor>
      <transport_id>loopback_udpv4</transport_id>
      <type>UDPv4</type>
      <interfaceWhiteList>
        <address>127.0.0.1</address>
      </interfaceWhiteList>
    </transport_descriptor>
  </transport_descriptors>
  <participant profile_name="xirvio_loopback" is_default_profile="true">
    <rtps>
      <userTransports>
        <transport_id>loopback_udpv4</transport_id>
      </userTransports>
      <useBuiltinTransports>false</useBuiltinTransports>
    </rtps>
  </participant>
</profiles>
