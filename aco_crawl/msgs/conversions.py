"""Conversions between ROS messages and the cores' types (grids, cells, paths, headings, times)."""
import math
from typing import Optional, Sequence, Tuple

from builtin_interfaces.msg import Time
from geometry_msgs.msg import PoseStamped, Quaternion
from nav_msgs.msg import OccupancyGrid, Path

from aco_crawl.planning.grid import (LETHAL_THRESHOLD, Cell, Grid, MapError, direction_of, from_occupancy_values,
                                     to_occupancy_values)


def seconds_to_stamp(seconds: float) -> Time:
    """Return the stamp of ``seconds``, rounded to the nanosecond (2.9999999996 s is 3 s, not 2 s)."""
    sec, nanosec = divmod(int(round(seconds * 1e9)), 1000000000)
    return Time(sec=sec, nanosec=nanosec)


def stamp_seconds(stamp: Time) -> float:
    return stamp.sec + stamp.nanosec * 1e-9


def yaw_to_quaternion(yaw: float) -> Quaternion:
    return Quaternion(x=0.0, y=0.0, z=math.sin(yaw / 2.0), w=math.cos(yaw / 2.0))


def quaternion_to_yaw(q: Quaternion) -> Optional[float]:
    """Yaw of a quaternion in radians, or None for the all-zero (unset) or a non-finite quaternion.

    The quaternion need not be normalised: it is scaled by its largest component
    first, so huge components (1e300) do not overflow.
    """
    values = (q.x, q.y, q.z, q.w)
    if not all(math.isfinite(v) for v in values):
        return None
    scale = max(abs(v) for v in values)
    if scale < 1e-9:
        return None
    x, y, z, w = (v / scale for v in values)
    norm = math.sqrt(x * x + y * y + z * z + w * w) * scale
    if norm < 1e-9:
        return None
    if abs(norm - 1.0) < 1e-9:          # already a unit quaternion (odometry's): used as it is
        return quaternion_to_rpy(q)[2]
    norm /= scale
    return quaternion_to_rpy(Quaternion(x=x / norm, y=y / norm, z=z / norm, w=w / norm))[2]


def requested_heading(q: Quaternion) -> Optional[float]:
    """Heading (rad) that a pose request's orientation asks for, or None: keep the heading as it is.

    The rule of /teleport (and of any request whose orientation may be left out):
    an orientation left at the ROS default, the identity quaternion (x, y, z, w) =
    (0, 0, 0, 1) of a default-constructed geometry_msgs/Pose, or the all-zero
    quaternion, is *unset*: None. To ask for heading 0 (facing +x, east)
    explicitly, send the same rotation negated, (0, 0, 0, -1), or any other
    quaternion of yaw 0 that is not exactly the default. Any other quaternion,
    normalised or not, asks for its yaw. ValueError for a non-finite quaternion.
    """
    values = (q.x, q.y, q.z, q.w)
    if values in ((0.0, 0.0, 0.0, 1.0), (0.0, 0.0, 0.0, 0.0)):
        return None
    yaw = quaternion_to_yaw(q)
    if yaw is None:
        raise ValueError('the orientation is not a finite quaternion')
    return yaw


def quaternion_to_rpy(q) -> Tuple[float, float, float]:
    """Roll, pitch and yaw (rad, fixed axes x-y-z) of a unit quaternion (anything with x, y, z, w)."""
    roll = math.atan2(2.0 * (q.w * q.x + q.y * q.z), 1.0 - 2.0 * (q.x * q.x + q.y * q.y))
    pitch = math.asin(max(-1.0, min(1.0, 2.0 * (q.w * q.y - q.z * q.x))))
    yaw = math.atan2(2.0 * (q.w * q.z + q.x * q.y), 1.0 - 2.0 * (q.y * q.y + q.z * q.z))
    return roll, pitch, yaw


def grid_to_msg(grid: Grid, stamp: Time) -> OccupancyGrid:
    """Return an OccupancyGrid (0 free, 100 obstacle) of a Grid; origin at its lower-left corner."""
    msg = OccupancyGrid()
    msg.header.stamp = stamp
    msg.header.frame_id = grid.frame_id
    msg.info.map_load_time = stamp
    msg.info.resolution = float(grid.resolution)
    msg.info.width, msg.info.height = grid.width, grid.height
    ox, oy, yaw = grid.origin
    msg.info.origin.position.x, msg.info.origin.position.y = float(ox), float(oy)
    msg.info.origin.orientation = yaw_to_quaternion(yaw)
    msg.data = to_occupancy_values(grid).tolist()
    return msg


def msg_to_grid(msg: OccupancyGrid, lethal_threshold: int = LETHAL_THRESHOLD,
                unknown_is_obstacle: bool = True) -> Grid:
    """Return a Grid from an OccupancyGrid; raise MapError if the data does not match its size.

    An all-zero origin orientation (left unset) is yaw 0, as the identity is; a
    non-finite origin is a MapError.
    """
    info = msg.info
    o, q = info.origin.position, info.origin.orientation
    if not all(math.isfinite(v) for v in (o.x, o.y, q.x, q.y, q.z, q.w)):
        raise MapError('the map origin is not finite')
    yaw = quaternion_to_yaw(q) or 0.0
    return from_occupancy_values(msg.data, info.width, info.height, info.resolution,
                                 (info.origin.position.x, info.origin.position.y, yaw),
                                 lethal_threshold, unknown_is_obstacle, msg.header.frame_id or 'map')


def path_to_msg(grid: Grid, cells: Sequence[Cell], stamp: Time) -> Path:
    """Return a nav_msgs/Path through the cells' centres, each pose facing its next move."""
    msg = Path()
    msg.header.stamp = stamp
    msg.header.frame_id = grid.frame_id
    yaw = 0.0
    for i, cell in enumerate(cells):
        if i + 1 < len(cells):
            yaw = math.radians(45.0 * direction_of(cell, cells[i + 1])) + grid.origin[2]
        pose = PoseStamped()
        pose.header = msg.header
        pose.pose.position.x, pose.pose.position.y = grid.cell_center(cell)
        pose.pose.orientation = yaw_to_quaternion(yaw)
        msg.poses.append(pose)
    return msg
