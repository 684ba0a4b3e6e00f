<?xml version="1.0" encoding="UTF-8" ?>
<!--
  drillstring_vibration: loopback-only Fast DDS profile (default for tests, CI and demo).

  * Builtin transports (UDPv4 on every interface + shared memory) are disabled.
  * A single UDPv4 transport is allowed to use only the loopback interface
    (interface allow-list 127.0.0.1), so every socket is bound to 127.0.0.1.
  * Discovery is unicast only: no multicast locators, initial peer 127.0.0.1.

  To discover nodes on a rig network, point DRILLSTRING_DDS_PROFILE at your own
  profile file, or set it to the empty string to use the Fast DDS defaults
  (see README.md, "Networking / DDS").
-->
<dds xmlns="http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles">
  <profiles>
    <transport_descriptors>
      <transport_descriptor>
        <transport_id>drillstring_loopback_udpv4</transport_id>
        <type>UDPv4</type>
        <!-- 4 MiB socket buffers: with the 208 KiB Linux default, a burst of samples at
             5,000 messages/s overflows a reader's receive buffer, and the reliable
             topics then stall in retransmissions (the kernel caps these at
             net.core.rmem_max / wmem_max). -->
        <sendBufferSize>4194304</sendBufferSize>
        <receiveBufferSize>4194304</receiveBufferSize>
        <interfaceWhiteList>
          <address>127.0.0.1</address>
        </interfaceWhiteList>
      </transport_descriptor>
      <!-- Shared memory between processes of this machine (no socket at all): what Fast DDS
           uses by default between local processes, and the one transport that carries
           thousands of samples a second without loss. -->
      <transport_descriptor>
        <transport_id>drillstring_shm</transport_id>
        <type>SHM</type>
      </transport_descriptor>
    </transport_descriptors>

    <participant profile_name="drillstring_loopback_participant" is_default_profile="true">
      <rtps>
        <useBuiltinTransports>false</useBuiltinTransports>
        <userTransports>
          <transport_id>drillstring_shm</transport_id>
          <transport_id>drillstring_loopback_udpv4</transport_id>
        </userTransports>
        <defaultUnicastLocatorList>
          <locator>
            <udpv4>
              <address>127.0.0.1</address>
            </udpv4>
          </locator>
        </defaultUnicastLocatorList>
        <builtin>
          <discovery_config>
            <discoveryProtocol>SIMPLE</discoveryProtocol>
            <!-- A fresh participant (ros2 param get with no daemon, a test probe) finds the
                 nodes sooner: 10 initial announcements 20 ms apart (default 5 x 100 ms), and
                 every participant re-announces itself every 0.5 s (default 3 s), so one that
                 missed the newcomer's announcements answers within 0.5 s instead of ~3 s.
                 bench/discovery.py, 12 lookups against bringup: found within 2 s 4 of 12
                 with the defaults, 12 of 12 (at most 0.81 s) with these. -->
            <initialAnnouncements>
              <count>10</count>
              <period><nanosec>20000000</nanosec></period>
            </initialAnnouncements>
            <leaseAnnouncement>
              <sec>0</sec>
              <nanosec>500000000</nanosec>
            </leaseAnnouncement>
          </discovery_config>
          <metatrafficUnicastLocatorList>
            <locator>
              <udpv4>
                <address>127.0.0.1</address>
              </udpv4>
            </locator>
          </metatrafficUnicastLocatorList>
          <initialPeersList>
            <locator>
              <udpv4>
                <address>127.0.0.1</address>
              </udpv4>
            </locator>
          </initialPeersList>
        </builtin>
      </rtps>
    </participant>
  </profiles>
</dds>
