<?xml version="1.0" encoding="UTF-8" ?>
<!--
  Fast DDS (rmw_fastrtps_cpp, Jazzy's default) profile of every aco_crawl process started by the
  orchestrator (environment.ros_env sets FASTRTPS_DEFAULT_PROFILES_FILE to this file unless it is set
  already). It changes two periods. A reliable writer's heartbeat, 3 s by default, is 0.1 s.
  A reader acknowledges a writer's samples when a heartbeat asks it to, so a node that waits at its
  stop until its subscribers have acknowledged its last messages (ros_common.flush_publishers) waited
  for the next heartbeat: the simulator's /odom ran out of its 2 s budget in every crossing with the
  recorder, and a lost sample waited as long to be sent again. ROS QoS (reliability, history,
  durability, depth) is still set by each node; a profile of the user's own is left as it is.

  And a participant announces itself every 0.5 s instead of 3 s: a node started while others run was
  seen by them up to 2.9 s later here (its endpoints matched at the next announcement), which lost a
  service's first answer and a test's first /odom; with 0.5 s, at most 0.53 s (16 nodes started in
  turn, each timed until a running client saw its publisher).
-->
<profiles xmlns="http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles">
  <participant profile_name="aco_crawl_participant" is_default_profile="true">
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
  <data_writer profile_name="aco_crawl_writer" is_default_profile="true">
    <times>
      <heartbeatPeriod>
        <sec>0</sec>
        <nanosec>100000000</nanosec>
      </heartbeatPeriod>
    </times>
  </data_writer>
</profiles>
