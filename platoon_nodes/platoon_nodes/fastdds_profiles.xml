<?xml version="1.0" encoding="UTF-8"?>
<!--
  Fast DDS settings of the platoon (loaded through FASTDDS_DEFAULT_PROFILES_FILE,
  which spawn_platoon.py sets unless the environment already names a file).

  Lockstep runs on reliable topics: a vehicle cannot compute step k + 1 until
  it holds step k of both neighbours. When a sample is lost on the way (seen with
  several processes: shared-memory or UDP buffers overflow in a burst), the
  reliable protocol repairs it only after the writer's next periodic heartbeat,
  3 s by default, and the whole platoon waits that long. With N = 100 over 4
  processes that was 50 of 59 s of a run, in 17 stalls of up to 8.5 s.
  A 50 ms heartbeat and prompt NACK handling bound each stall to tens of ms.
  Fast DDS sends periodic heartbeats only while samples are unacknowledged, so
  an idle or keeping-up writer costs nothing extra. QoS (reliability, history,
  durability) and transports stay as the nodes and ROS set them: only timing is configured here.
-->
<dds xmlns="http://www.eprosima.com">
  <profiles>
    <!--
      A process that dies without saying goodbye (kill -9, a crash) is noticed
      when its lease runs out: 20 s by default, longer than the supervisor's
      10 s liveness timeout, which then could only blame the vehicle furthest
      behind (sometimes a neighbour of the dead one). With a 6 s lease its
      publishers vanish first, and the supervisor names the vehicle whose
      publisher is gone. Announcements every second keep live peers well
      inside the lease on a loaded machine. Over a discovery server of the
      run the launcher writes a copy with a 30 s lease (discovery.SERVER_LEASE).
    -->
    <!--
      Socket buffers of 4 MiB (the kernel grants at most net.core.rmem_max /
      wmem_max, and Fast DDS takes what it is granted). Over UDP (a discovery
      server's run is UDPv4 only) a receiver that falls behind on 2 busy cores
      overflowed the system's default 208 KiB: 4108 of 151 000 datagrams dropped
      in a 30-process run, each a reliable sample repaired after a heartbeat.
      With these, 0 in the same run (RcvbufErrors in /proc/net/snmp).
      The launcher gives the same participant settings to the run's discovery
      server (middleware.for_server).
    -->
    <participant profile_name="platoon_participant" is_default_profile="true">
      <rtps>
        <sendSocketBufferSize>4194304</sendSocketBufferSize>
        <listenSocketBufferSize>4194304</listenSocketBufferSize>
        <builtin>
          <discovery_config>
            <leaseDuration><sec>6</sec><nanosec>0</nanosec></leaseDuration>
            <leaseAnnouncement><sec>1</sec><nanosec>0</nanosec></leaseAnnouncement>
          </discovery_config>
        </builtin>
      </rtps>
    </participant>
    <data_writer profile_name="platoon_writer" is_default_profile="true">
      <times>
        <heartbeat_period><sec>0</sec><nanosec>50000000</nanosec></heartbeat_period>
        <nack_response_delay><sec>0</sec><nanosec>1000000</nanosec></nack_response_delay>
      </times>
    </data_writer>
    <data_reader profile_name="platoon_reader" is_default_profile="true">
      <times>
        <heartbeat_response_delay><sec>0</sec><nanosec>1000000</nanosec></heartbeat_response_delay>
      </times>
    </data_reader>
  </profiles>
</dds>
