"""A bag's scene markers drawn as RViz would draw them: /board_markers and /robot_markers rendered offscreen.

What a MarkerArray display shows of a crossing, without RViz: the last
/board_markers and the /robot_markers nearest a time (or, for a bag of /tf, the
robot of /robot_description at the /tf then), each CUBE a box, each
MESH_RESOURCE its ``package://iCub`` mesh (aco_crawl.scene.resolve_package_uri)
with the marker's scale and colour, the trail a chain of thin boxes, all in
PyBullet's offscreen TinyRenderer (DIRECT mode, no display, no GPU): the board
from above one corner, and beside it the robot close up. docs/viewer.md's marker picture is made by it:

    python -m aco_crawl.analysis.marker_render out/demo/bag docs/scene_markers.png [--at 20]

A bag without the markers, or a time after its end, is a one-line error (exit 2).
"""
import argparse
import math
import sys
from pathlib import Path
from typing import Dict, List, Optional, Tuple

import numpy as np

from aco_crawl.bag import BagError, read_bag
from aco_crawl.scene import RobotModel, matrix_of, resolve_package_uri

CUBE, LINE_STRIP, MESH_RESOURCE, DELETEALL = 1, 4, 10, 3      # visualization_msgs/Marker's constants
TRAIL_WIDTH = 0.03


def scene_markers(bag, at_s: Optional[float] = None) -> Tuple[List, List, float]:
    """Return (board markers, robot markers, time s from the bag's start) of ``bag`` at ``at_s`` (default: the end).

    A bag whose links came as /tf (scene_publisher's ``links`` tf: /robot_markers holds the trail
    alone) gets its robot from /robot_description at the /tf and /tf_static then, as RViz's
    RobotModel draws it: every link's visual as a marker (:func:`tf_robot_markers`).
    """
    board, robot, t0, when = [], [], None, 0.0
    urdf, tree = None, {}                    # /robot_description; {child frame: (parent frame, 4x4)} of /tf
    for topic, _, stamp, msg in read_bag(bag, ['board_markers', 'robot_markers', 'robot_description', 'tf',
                                               'tf_static']):
        t0 = stamp if t0 is None else t0
        t = (stamp - t0) * 1e-9
        if at_s is not None and t > at_s and (robot or tree):
            break
        if topic.endswith('robot_description'):
            urdf = msg.data
            continue
        if topic.endswith('tf') or topic.endswith('tf_static'):
            for tr in msg.transforms:
                p, q = tr.transform.translation, tr.transform.rotation
                tree[tr.child_frame_id] = tr.header.frame_id, matrix_of((p.x, p.y, p.z), (q.x, q.y, q.z, q.w))
            if topic.endswith('tf'):
                when = t
            continue
        kept = [m for m in msg.markers if m.action != DELETEALL]
        if topic.endswith('board_markers'):
            board = kept
        else:
            meshes = [m for m in kept if m.type != LINE_STRIP]
            robot = meshes + ([m for m in robot if m.type == LINE_STRIP] if len(meshes) == len(kept) else
                              [m for m in kept if m.type == LINE_STRIP])
            if meshes or not tree:
                when = t
    if urdf and tree and not any(m.type != LINE_STRIP for m in robot):
        robot = tf_robot_markers(urdf, tree) + robot
    if not board and not robot:
        raise BagError(f'no /board_markers or /robot_markers in {bag} (a crossing records them: scene_publisher)')
    return board, robot, when


def tf_robot_markers(urdf: str, tree: Dict[str, Tuple[str, np.ndarray]]) -> List:
    """Return the URDF's visuals as markers at the links' poses chained up ``tree`` to its fixed frame."""
    from builtin_interfaces.msg import Time
    from aco_crawl.msgs.scene import RobotMarkers
    model = RobotModel(urdf)

    def pose(frame: str) -> np.ndarray:
        parent, local = tree[frame]
        return pose(parent) @ local if parent in tree else local
    frames = {link: pose(link) for link in model.links if link in tree}
    return [m for m in RobotMarkers(model).update(frames, Time(), 'map').markers if m.type != LINE_STRIP]


def _body(p, client, shape: int, position, orientation) -> None:
    p.createMultiBody(0, -1, shape, basePosition=position, baseOrientation=orientation, physicsClientId=client)


def render(board, robot, png, size=(720, 540)) -> None:
    """Draw the markers into ``png`` with PyBullet's TinyRenderer: the whole board, and the robot close up."""
    import pybullet as p
    from PIL import Image
    client = p.connect(p.DIRECT)
    try:
        xs = []
        for m in board + robot:
            pose, s, c = m.pose, m.scale, m.color
            position = (pose.position.x, pose.position.y, pose.position.z)
            orientation = (pose.orientation.x, pose.orientation.y, pose.orientation.z, pose.orientation.w)
            rgba = (c.r, c.g, c.b, c.a or 1.0)
            if m.type == CUBE:
                shape = p.createVisualShape(p.GEOM_BOX, halfExtents=(s.x / 2, s.y / 2, max(s.z, 1e-3) / 2),
                                            rgbaColor=rgba, physicsClientId=client)
                _body(p, client, shape, position, orientation)
                xs.append(position)
            elif m.type == MESH_RESOURCE:
                shape = p.createVisualShape(p.GEOM_MESH, fileName=str(resolve_package_uri(m.mesh_resource)),
                                            meshScale=(s.x, s.y, s.z), rgbaColor=rgba, physicsClientId=client)
                _body(p, client, shape, position, orientation)
            elif m.type == LINE_STRIP:
                points = [(q.x, q.y, q.z) for q in m.points]
                for a, b in zip(points[::3], points[3::3]):
                    length = math.dist(a, b)
                    if length < 1e-6:
                        continue
                    yaw = math.atan2(b[1] - a[1], b[0] - a[0])
                    shape = p.createVisualShape(p.GEOM_BOX, halfExtents=(length / 2, TRAIL_WIDTH / 2, 0.005),
                                                rgbaColor=rgba, physicsClientId=client)
                    _body(p, client, shape, tuple((u + v) / 2 for u, v in zip(a, b)),
                          p.getQuaternionFromEuler((0.0, 0.0, yaw)))
        centre = np.mean(np.array(xs), axis=0) if xs else np.zeros(3)
        extent = float(np.ptp(np.array(xs)[:, :2], axis=0).max()) if len(xs) > 1 else 4.0
        meshes = [m.pose.position for m in robot if m.type == MESH_RESOURCE]
        robot_at = np.mean([(q.x, q.y, q.z) for q in meshes], axis=0) if meshes else centre
        views = ((centre, 0.95 * extent + 1.0, -45.0), (robot_at, 1.6, -30.0))
        projection = p.computeProjectionMatrixFOV(50.0, size[0] / size[1], 0.05, 100.0)
        images = []
        for target, distance, pitch in views:
            view = p.computeViewMatrixFromYawPitchRoll(list(target), distance, -35.0, pitch, 0.0, 2)
            _, _, rgb, _, _ = p.getCameraImage(size[0], size[1], view, projection, renderer=p.ER_TINY_RENDERER,
                                               lightDirection=(-1.0, -2.0, 4.0), shadow=1, physicsClientId=client)
            images.append(np.asarray(rgb, np.uint8).reshape(size[1], size[0], 4)[:, :, :3])
        Image.fromarray(np.concatenate(images, axis=1)).save(png)
    finally:
        p.disconnect(client)


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(prog='python -m aco_crawl.analysis.marker_render',
                                     description=__doc__.split('\n')[0])
    parser.add_argument('bag', help='a crossing\'s bag (directory)')
    parser.add_argument('png', help='the picture to write')
    parser.add_argument('--at', type=float, default=None, metavar='S',
                        help='seconds from the bag\'s start (default: its end)')
    args = parser.parse_args(argv)
    try:
        if not Path(args.bag).exists():
            raise BagError(f'no bag at {args.bag!r}')
        board, robot, when = scene_markers(args.bag, args.at)
        render(board, robot, args.png)
    except (BagError, OSError, ValueError) as error:
        print(f'marker_render: error: {error}', file=sys.stderr)
        return 2
    print(f'{args.png}: {len(board)} board markers, {len(robot)} robot markers at t={when:.1f} s')
    return 0


if __name__ == '__main__':
    sys.exit(main())
