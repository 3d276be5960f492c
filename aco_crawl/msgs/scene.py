"""The scene's messages: the pheromone grid, the board and the robot's links as markers, /robot_description, tf.

Built from :mod:`aco_crawl.scene`'s plain values (no node, no spin):

* :func:`pheromone_to_msg`: the colony's τ as a nav_msgs/OccupancyGrid with the
  map's geometry, 0-100 (:func:`aco_crawl.scene.pheromone_values`).
* :func:`board_markers`: a visualization_msgs/MarkerArray that replaces the
  whole board (a DELETEALL first, then a CUBE per floor tile, wall and obstacle).
* :class:`RobotMarkers`: every link's visual as a MESH_RESOURCE marker
  (``package://iCub/...``; the palm boxes as CUBEs) in the map frame, and the
  trunk's trail as a LINE_STRIP, built once and refilled with new poses.
* :func:`link_transforms`: the tree's transforms as geometry_msgs/TransformStamped
  (the odometry's, then every joint's) for /tf, which needs tf2_msgs
  (:func:`tf_message`, None where tf2_msgs is not importable).
"""
from typing import Dict, List, Optional, Sequence, Tuple

import numpy as np
from builtin_interfaces.msg import Time
from geometry_msgs.msg import Point, TransformStamped
from nav_msgs.msg import OccupancyGrid
from std_msgs.msg import ColorRGBA, String
from visualization_msgs.msg import Marker, MarkerArray

from aco_crawl import scene
from aco_crawl.msgs.conversions import grid_to_msg
from aco_crawl.planning.grid import Grid

#: Marker namespaces of the robot: its links' visuals and the trunk's trail.
ROBOT_NS, TRAIL_NS = 'robot', 'trail'
#: The trail's line width (m) and colour (yellow, as the Rerun view's).
TRAIL_WIDTH = 0.02
TRAIL_COLOUR = (1.0, 0.85, 0.1, 1.0)


def tf2_available() -> bool:
    """Whether tf2_msgs can be imported (a ROS 2 install and make venv's venv have it; the Jazzy wheels do not)."""
    try:
        import tf2_msgs.msg  # noqa: F401
    except ImportError:
        return False
    return True


def pheromone_to_msg(grid: Grid, tau: Sequence[float], stamp: Time) -> OccupancyGrid:
    """Return the pheromone τ on ``grid``'s cells as an OccupancyGrid: 0-100, -1 on obstacles, the map's geometry."""
    msg = grid_to_msg(grid, stamp)
    msg.data = scene.pheromone_values(tau, grid.width, grid.height, grid.occupied).tolist()
    return msg


def description_msg(urdf: str) -> String:
    return String(data=urdf)


def _colour(rgba) -> ColorRGBA:
    r, g, b, a = (float(v) for v in rgba)
    return ColorRGBA(r=r, g=g, b=b, a=a)


def _set_pose(marker: Marker, position: Sequence[float], quaternion: Sequence[float]) -> None:
    p, q = marker.pose.position, marker.pose.orientation
    p.x, p.y, p.z = (float(v) for v in position)
    q.x, q.y, q.z, q.w = (float(v) for v in quaternion)


def box_marker(box: scene.Box, frame_id: str, stamp: Time) -> Marker:
    """Return a scene.Box as a CUBE marker (its ns and id)."""
    marker = Marker(ns=box.ns, id=box.id, type=Marker.CUBE, action=Marker.ADD)
    marker.header.frame_id, marker.header.stamp = frame_id, stamp
    _set_pose(marker, box.centre, box.quaternion)
    marker.scale.x, marker.scale.y, marker.scale.z = (float(v) for v in box.size)
    marker.color = _colour(box.colour)
    return marker


def board_markers(grid: Grid, stamp: Time) -> MarkerArray:
    """Return the board of ``grid`` as markers: DELETEALL (the previous board goes), then every box."""
    clear = Marker(action=Marker.DELETEALL)
    clear.header.frame_id, clear.header.stamp = grid.frame_id, stamp
    return MarkerArray(markers=[clear] + [box_marker(box, grid.frame_id, stamp) for box in scene.board_boxes(grid)])


class RobotMarkers:
    """The robot's links and the trunk's trail as one MarkerArray, built once and refilled on every :meth:`update`."""

    def __init__(self, model: scene.RobotModel):
        self.model = model
        self.msg = MarkerArray()
        self.visual_markers: List[Marker] = []
        for k, visual in enumerate(model.visuals):
            marker = Marker(ns=ROBOT_NS, id=k, action=Marker.ADD, frame_locked=False)
            if visual.mesh:
                marker.type, marker.mesh_resource = Marker.MESH_RESOURCE, visual.mesh
                marker.scale.x, marker.scale.y, marker.scale.z = (float(v) for v in visual.scale)
            else:
                marker.type = Marker.CUBE
                marker.scale.x, marker.scale.y, marker.scale.z = (float(v) for v in visual.size)
            marker.color = _colour(visual.colour)
            self.visual_markers.append(marker)
        self.trail = Marker(ns=TRAIL_NS, id=0, type=Marker.LINE_STRIP, action=Marker.ADD)
        self.trail.scale.x = TRAIL_WIDTH
        self.trail.color = _colour(TRAIL_COLOUR)
        self.msg.markers = self.visual_markers + [self.trail]

    def update(self, frames: Dict[str, np.ndarray], stamp: Time, frame_id: str,
               trail: Optional[Sequence[Tuple[float, float, float]]] = None) -> MarkerArray:
        """Refill the markers with the links' transforms (:meth:`scene.RobotModel.link_matrices`); the trail if given.

        Without a new trail (None) the trail marker is left out of the message:
        a viewer keeps the one it has.
        """
        for marker, (visual, (position, quaternion)) in zip(self.visual_markers, self.model.visual_poses(frames)):
            marker.header.frame_id, marker.header.stamp = frame_id, stamp
            _set_pose(marker, position, quaternion)
        self.msg.markers = self.visual_markers + ([self._fill_trail(trail, stamp, frame_id)] if trail is not None
                                                  else [])
        return self.msg

    def trail_message(self, trail: Sequence[Tuple[float, float, float]], stamp: Time, frame_id: str) -> MarkerArray:
        """Return a MarkerArray of the trail alone (with /tf, the links need no markers)."""
        return MarkerArray(markers=[self._fill_trail(trail, stamp, frame_id)])

    def _fill_trail(self, trail, stamp: Time, frame_id: str) -> Marker:
        self.trail.header.frame_id, self.trail.header.stamp = frame_id, stamp
        self.trail.points = [Point(x=float(x), y=float(y), z=float(z)) for x, y, z in trail]
        self.trail.pose.orientation.w = 1.0
        return self.trail


#: REP 105's odometry frame, between the map and base_link.
ODOM_FRAME = 'odom'


def _transform(parent: str, child: str, matrix, stamp: Time) -> TransformStamped:
    out = TransformStamped(child_frame_id=child)
    out.header.frame_id, out.header.stamp = parent, stamp
    position, quaternion = scene.pose_of(matrix)
    t, r = out.transform.translation, out.transform.rotation
    t.x, t.y, t.z = (float(v) for v in position)
    r.x, r.y, r.z, r.w = (float(v) for v in quaternion)
    return out


def link_transforms(model: scene.RobotModel, odometry_frame: str, base: np.ndarray,
                    angles: Dict[str, float], stamp: Time) -> Tuple[List[TransformStamped], List[TransformStamped]]:
    """Return (moving, static) transforms of the robot's tree, as robot_state_publisher sends them.

    The tree is REP 105's: map → odom → base_link. The simulator's odometry is its
    ground truth, in ``odometry_frame`` (the map): so map → odom is the identity,
    on /tf_static, and odom → base_link is ``base``, the odometry's 4x4 pose (an
    odometry already in ``odom`` hangs there directly). Moving (/tf): odom →
    base_link and every joint that moves; static (/tf_static): base_link → the
    root link and every fixed joint.
    """
    moving = [_transform(ODOM_FRAME, scene.BASE_FRAME, base, stamp)]
    static = [_transform(scene.BASE_FRAME, model.root, scene.root_in_base(), stamp)]
    if odometry_frame != ODOM_FRAME:
        static.insert(0, _transform(odometry_frame, ODOM_FRAME, np.eye(4), stamp))
    for joint, local in model.local_transforms(angles):
        (static if joint.kind == 'fixed' else moving).append(_transform(joint.parent, joint.child, local, stamp))
    return moving, static


def tf_message(transforms: List[TransformStamped]):
    """Return a tf2_msgs/TFMessage of ``transforms``; None where tf2_msgs is not importable."""
    try:
        from tf2_msgs.msg import TFMessage
    except ImportError:
        return None
    return TFMessage(transforms=transforms)
