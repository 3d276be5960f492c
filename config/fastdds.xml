<?xml version="1.0" encoding="UTF-8" ?>
<!--
  Fast DDS (rmw_fastrtps_cpp, Jazzy's default) profile of every aco_crawl process started by the
  orchestrator (environment.ros_env sets FASTRTPS_DEFAULT_PROFILES_FILE to this file unless it is set
  already). It changes one thing: a reliable writer's heartbeat period, 3 s by default, is 0.1 s.
  A reader acknowledges a writer's samples when a heartbeat asks it to, so a node that waits at its
  stop until its subscribers have acknowledged its last messages (ros_common.flush_publishers) waited
  for the next heartbeat: the simulator's /odom ran out of its 2 s budget in every crossing with the
  recorder, and a lost sample waited as long to be sent again. ROS QoS (reliability, history,
  durability, depth) is still set by each node; a profile of the user's own is left as it is.
-->
<profiles xmlns="http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles">
  <data_writer profile_name="aco_crawl_writer" is_default_profile="true">
    <times>
      <heartbeatPeriod>
        <sec>0</sec>
        <nanosec>100000000</nanosec>
      </heartbeatPeriod>
    </times>
  </data_writer>
</profiles>
