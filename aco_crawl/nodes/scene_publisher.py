"""scene_publisher: the scene for RViz, Foxglove and the bags: /robot_description, the robot's links, the board in 3D.

Like robot_state_publisher, it turns /joint_states and the trunk's /odom into
the pose of every link of the URDF the simulator loads (aco_crawl.scene's
forward kinematics, no physics engine), at ``rate`` Hz of wall time:

* where tf2_msgs is importable (a ROS 2 install, or the venv of ``make venv``,
  which builds it: tools/build_tf2_msgs.sh; ``links`` auto or tf): /tf
  (odom → base_link, and every moving joint) and /tf_static (the odometry's
  frame → odom, the identity: REP 105's map → odom → base_link; base_link →
  root_link and the fixed joints), so RViz's RobotModel and
  Foxglove's URDF layer draw /robot_description;
* otherwise (the Jazzy wheels of PyPI alone have no tf2_msgs; ``links`` auto or markers),
  and with ``links`` markers anywhere:
  every link's visual as a MESH_RESOURCE marker (``package://iCub/...``, the palms
  as boxes) on /robot_markers, in the odometry's frame, which RViz's MarkerArray
  display and Foxglove's 3D panel draw with no tf at all;

and in both cases the trunk's trail (a LINE_STRIP on /robot_markers).
/robot_description (std_msgs/String, the URDF with package:// mesh URIs) is
latched from the start, and the board of every /map (floor tiles, walls, a box
per obstacle cell, the simulator's sizes and colours) is latched on
/board_markers, replacing the last one.

/joint_states and /odom come at 40 Hz of simulated time, several times faster
than real time; the node takes only the newest of each at every tick (their
subscriptions keep one message and no executor waits on them: ros_common.Polled),
so it costs the run the same at any simulation speed. The trail gets a point at
those ticks.

A viewer must not hold or release a simulation: the node subscribes to /odom
only once a /joint_states stamp has moved on (the simulation is running), so it
never counts among the /odom subscribers a simulator's ``wait_for_subscribers``
waits for. A frame other than /odom's, or a link route that needs tf2_msgs
where it is missing, ends the node with one line at start-up.
"""
from typing import Dict, Optional

import numpy as np
from nav_msgs.msg import OccupancyGrid, Odometry
from rclpy.clock import Clock, ClockType
from rclpy.node import Node
from sensor_msgs.msg import JointState
from std_msgs.msg import String
from visualization_msgs.msg import MarkerArray

from aco_crawl import scene
from aco_crawl.msgs import scene as scene_msgs
from aco_crawl.msgs.conversions import msg_to_grid
from aco_crawl.planning.grid import MapError
from aco_crawl.ros_common import ConfigError, Polled, declare_fields, publishing_guard, run_node, take_newest
from aco_crawl.topics import (BOARD_MARKERS, JOINT_STATES, MAP, NEWEST_ONLY, ODOM, QOS, ROBOT_DESCRIPTION,
                              ROBOT_MARKERS, TF, TF_STATIC, publisher_qos, with_depth)


class ScenePublisher(Node):
    def __init__(self):
        super().__init__('scene_publisher')
        self.params = scene.ScenePublisherParams(**declare_fields(self, scene.ScenePublisherParams))
        route = self.params.links
        if route == 'auto':
            route = 'tf' if scene_msgs.tf2_available() else 'markers'
        elif route == 'tf' and not scene_msgs.tf2_available():
            raise ConfigError('links tf needs tf2_msgs, which is not importable here (the Jazzy wheels lack it; '
                              'make venv builds it into its venv): use links:=markers or auto')
        self.route = route
        urdf = scene.robot_description()
        self.model = scene.RobotModel(urdf)
        self.markers = scene_msgs.RobotMarkers(self.model)
        self.trail = scene.Trail(self.params.trail_spacing, self.params.trail_points)
        self.trail_changed = False
        self.angles: Dict[str, float] = {}
        self.joint_stamp = None            # the /joint_states stamp of the newest message
        self.start = scene.StartWatch()
        self.odom: Optional[Odometry] = None
        self.fresh = False                 # a message since the last publish
        self.description_pub = self.create_publisher(String, ROBOT_DESCRIPTION, publisher_qos(ROBOT_DESCRIPTION))
        self.description_pub.publish(scene_msgs.description_msg(urdf))
        self.board_pub = self.create_publisher(MarkerArray, BOARD_MARKERS, publisher_qos(BOARD_MARKERS))
        self.robot_pub = self.create_publisher(MarkerArray, ROBOT_MARKERS, publisher_qos(ROBOT_MARKERS))
        self.tf_pub = self.tf_static_pub = None
        if self.route == 'tf':
            from tf2_msgs.msg import TFMessage
            self.tf_pub = self.create_publisher(TFMessage, TF, publisher_qos(TF))
            self.tf_static_pub = self.create_publisher(TFMessage, TF_STATIC, publisher_qos(TF_STATIC))
        self.static_sent = False
        self.create_subscription(OccupancyGrid, MAP, self.on_map, QOS[MAP])
        self.polled = Polled()
        self.joints_sub = self.polled_subscription(JointState, JOINT_STATES, self.on_joint_states)
        self.odom_sub = None
        self.create_timer(1.0 / self.params.rate, self.on_tick, clock=Clock(clock_type=ClockType.STEADY_TIME))
        self.get_logger().info(f'publishing /robot_description ({len(self.model.links)} links), /board_markers at '
                               f'each /map and the links as {self.route} at {self.params.rate:g} Hz')

    def on_map(self, msg: OccupancyGrid) -> None:
        try:
            grid = msg_to_grid(msg)
        except MapError as error:
            self.get_logger().error(f'ignoring a malformed /map: {error}')
            return
        self.board_pub.publish(scene_msgs.board_markers(grid, msg.header.stamp))

    def on_joint_states(self, msg: JointState) -> None:
        if len(msg.name) != len(msg.position):
            return
        self.angles.update(zip(msg.name, msg.position))
        self.joint_stamp, self.fresh = msg.header.stamp, True
        if self.start.seen((msg.header.stamp.sec, msg.header.stamp.nanosec)):   # it runs: follow the trunk
            self.odom_sub = self.polled_subscription(Odometry, ODOM, self.on_odom)

    def polled_subscription(self, msg_type, topic: str, callback):
        """Return a subscription holding the newest message of ``topic`` for :meth:`give_newest` (no executor)."""
        return self.create_subscription(msg_type, topic, callback, with_depth(QOS[topic], NEWEST_ONLY),
                                        callback_group=self.polled)

    @staticmethod
    def give_newest(subscription) -> None:
        """Give ``subscription``'s callback its newest message, if one came since the last tick."""
        taken = take_newest(subscription) if subscription is not None else None
        if taken is not None:
            subscription.callback(taken[0])

    def on_odom(self, msg: Odometry) -> None:
        p = msg.pose.pose.position
        self.odom, self.fresh = msg, True
        self.trail_changed |= self.trail.add(p.x, p.y, p.z)

    def on_tick(self) -> None:
        """Publish the links at the newest joints and trunk pose, if anything changed."""
        self.give_newest(self.joints_sub)
        self.give_newest(self.odom_sub)
        if not self.fresh or self.odom is None:
            return
        self.fresh = False
        odom = self.odom
        p, q = odom.pose.pose.position, odom.pose.pose.orientation
        values = (p.x, p.y, p.z, q.x, q.y, q.z, q.w)
        if not np.all(np.isfinite(values)) or abs(q.x * q.x + q.y * q.y + q.z * q.z + q.w * q.w - 1.0) > 1e-3:
            return
        base = scene.matrix_of((p.x, p.y, p.z), (q.x, q.y, q.z, q.w))
        frame, stamp = odom.header.frame_id or 'map', self.joint_stamp
        with publishing_guard(self):
            if self.route == 'tf':
                moving, static = scene_msgs.link_transforms(self.model, frame, base, self.angles, stamp)
                self.tf_pub.publish(scene_msgs.tf_message(moving))
                if not self.static_sent:
                    self.tf_static_pub.publish(scene_msgs.tf_message(static))
                    self.static_sent = True
                if self.trail_changed:
                    self.robot_pub.publish(self.markers.trail_message(self.trail.points, stamp, frame))
            else:
                frames = self.model.link_matrices(base, self.angles)
                trail = self.trail.points if self.trail_changed else None
                self.robot_pub.publish(self.markers.update(frames, stamp, frame, trail))
            self.trail_changed = False


def main(args=None):
    run_node(ScenePublisher, args, 'scene_publisher', events_executor=False)    # polled subscriptions


if __name__ == '__main__':
    main()
