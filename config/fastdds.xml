<?xml version="1.0" encoding="UTF-8" ?>
<!--
  Fast DDS (rmw_fastrtps_cpp, Jazzy's default) profile of every aco_crawl process started by the
  orchestrator (environment.ros_env sets FASTRTPS_DEFAULT_PROFILES_FILE to this file unless it is set
  already). ROS QoS (reliability, history, durability, depth) is still set by each node; a profile of
  the user's own is left as it is. It changes three times.

  A reliable writer's heartbeat, 3 s by default, is 0.5 s. A reader acknowledges a writer's samples
  when a heartbeat asks it to, so a node that waits at its stop until its subscribers have
  acknowledged its last messages (ros_common.flush_publishers) waited for the next heartbeat: the
  simulator's /odom ran out of its 2 s budget in every crossing with the recorder, and a lost sample
  waited as long to be sent again. 0.1 s (the first choice) cost more than it saved: every heartbeat
  of every writer to every reader wakes two threads on each side, and a wake-up costs 50 us of CPU
  or more on the 2-core VMs this runs on.

  A writer ignores a reader's negative acknowledgement of a sample for 20 ms after sending it
  (nackSupressionDuration, 0 by default): with 0, every sample sent to a reader woke the writer's
  event thread at once (3.6 wake-ups per /odom sent to one reader, 0.6 with 20 ms). On one machine
  a sample is not lost in 20 ms; a lost one is sent again at the next heartbeat.

  A participant announces itself every 0.5 s instead of 3 s: a node started while others ran was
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
        <nanosec>500000000</nanosec>
      </heartbeatPeriod>
      <nackSupressionDuration>
        <sec>0</sec>
        <nanosec>20000000</nanosec>
      </nackSupressionDuration>
    </times>
  </data_writer>
</profiles>
