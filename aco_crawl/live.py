"""The live Foxglove server's core, without rclpy: ros2msg schemas, the CDR stamp of a message, the package assets.

``foxglove_server`` (aco_crawl.nodes.foxglove_server) serves every topic of a
run over the Foxglove WebSocket protocol with the foxglove-sdk package, as
foxglove_bridge does on a ROS install: one channel per topic, its schema the
message definition in the ``ros2msg`` encoding (rosbags' Jazzy typestore,
:func:`ros2msg_schema`) and its messages the CDR bytes the node receives
(a raw subscription: never deserialized). What it needs besides:

* :func:`asset`: the bytes behind a ``package://iCub/...`` URI (the meshes of
  /robot_description and /robot_markers), resolved by
  :func:`aco_crawl.scene.resolve_package_uri`: nothing outside icub-models'
  package is ever served, and a refused or missing URI is None, never an exception.
* :func:`cdr_stamp`: the stamp of a raw /joint_states, for
  :class:`aco_crawl.scene.StartWatch` (whether the simulation runs: a viewer
  subscribes to /odom only then, and never counts among the subscribers a
  simulator's ``wait_for_subscribers`` holds its start for).
"""
import struct
from typing import Optional, Tuple

from aco_crawl.scene import resolve_package_uri

#: The schema and message encodings of every channel, as foxglove_bridge advertises them.
SCHEMA_ENCODING, MESSAGE_ENCODING = 'ros2msg', 'cdr'
#: The host a server binds to unless told otherwise: this machine only.
DEFAULT_HOST = '127.0.0.1'
DEFAULT_PORT = 8765


def ros2msg_schema(msgtype: str) -> bytes:
    """Return the ros2msg definition of ``pkg/msg/Name`` with its dependencies (KeyError for an unknown type)."""
    from aco_crawl.bag import is_known_type, typestore          # rosbags: only when a server runs
    if not is_known_type(msgtype):
        raise KeyError(f'no Jazzy definition of {msgtype!r}')
    text, _ = typestore().generate_msgdef(msgtype, ros_version=2)
    return text.encode()


def asset(uri: str) -> Optional[bytes]:
    """Return the file a ``package://iCub/...`` URI names, or None for any URI that is refused or unreadable."""
    if not isinstance(uri, str):
        return None
    try:
        return resolve_package_uri(uri).read_bytes()
    except (ValueError, OSError):
        return None


def port_problem(host: str, port: int):
    """Return why a server could not listen on ``host``:``port`` now (one line), or None if it could."""
    import socket
    try:
        with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as probe:
            probe.bind((host, port))
    except OSError as error:
        return f'cannot listen on {host}:{port}: {error.strerror or error}'
    return None


def cdr_stamp(data: bytes) -> Optional[Tuple[int, int]]:
    """Return (sec, nanosec) of a CDR message that starts with a std_msgs/Header or a builtin_interfaces/Time.

    The 4-byte encapsulation header says the byte order (0x00 0x01 little endian,
    0x00 0x00 big endian); None for anything else or too short.
    """
    if len(data) < 12 or data[0] != 0 or data[1] not in (0, 1):
        return None
    return struct.unpack_from('<iI' if data[1] == 1 else '>iI', data, 4)


def foxglove_layout() -> str:
    """Return the Foxglove layout of a crossing as JSON (docs/foxglove_layout.json), built with foxglove.layouts.

    Left the 3D scene in the map frame: the board's markers, the map and the
    pheromone, the robot (its link markers; and the URDF of /robot_description
    where /tf comes), the planned path and the trunk; clicking publishes on
    /clicked_point (an obstacle toggled). Right the four loads and steering's states.
    """
    import foxglove.layouts as fl
    from aco_crawl.locomotion.icub import LIMB_LOAD
    topics = {
        '/board_markers': fl.BaseRendererRosMarkerTopicSettings(visible=True),
        '/robot_markers': fl.BaseRendererRosMarkerTopicSettings(visible=True),
        '/map': fl.BaseRendererRosOccupancyGridTopicSettings(visible=False, color_mode='map'),
        '/pheromone': fl.BaseRendererRosOccupancyGridTopicSettings(visible=True, color_mode='costmap', alpha=0.6),
        '/planned_path': fl.BaseRendererPosesTopicSettings(visible=True, type='line', line_width=0.05,
                                                           gradient=('#32c850ff', '#32c850ff')),
        '/odom': fl.BaseRendererPoseTopicSettings(visible=True, type='axis', axis_scale=0.3),
    }
    layers = {
        'grid': fl.BaseRendererGridLayerSettings(visible=True, layer_id='foxglove.Grid', frame_id='map', size=20,
                                                 divisions=20),
        'urdf': fl.BaseRendererUrdfLayerSettings(visible=True, layer_id='foxglove.Urdf', source_type='topic',
                                                 topic='/robot_description', display_mode='visual'),
    }
    scene = fl.ThreeDeePanel(title='crossing', config=fl.ThreeDeeConfig(
        topics=topics, layers=layers, follow_tf='map', follow_mode='follow-none',
        camera_state=fl.ThreeDeeCameraState(distance=14.0, perspective=True, phi=55.0, theta_offset=30.0,
                                            target_offset=(4.0, 4.0, 0.0)),
        publish=fl.ThreeDeePublishSettings(type='point', point_topic='/clicked_point', pose_topic='/goal_pose')))
    loads = fl.PlotPanel(title='loads (N)', config=fl.PlotConfig(paths=[
        fl.PlotSeries(value=f'/load/{limb}.wrench.force.z', label=limb, enabled=True,
                      timestamp_method='receiveTime') for limb in LIMB_LOAD]))
    states = fl.StateTransitionsPanel(title='steering', config=fl.StateTransitionsConfig(paths=[
        fl.StateTransitionsSeries(value='/steering_state.data', label='state', timestamp_method='receiveTime')]))
    right = fl.SplitContainer(direction='column', items=[fl.SplitItem(proportion=2, content=loads),
                                                         fl.SplitItem(proportion=1, content=states)])
    layout = fl.Layout(content=fl.SplitContainer(direction='row', items=[
        fl.SplitItem(proportion=2, content=scene), fl.SplitItem(proportion=1, content=right)]))
    return layout.to_json()
