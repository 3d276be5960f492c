"""Topic and service names of the aco_crawl nodes, and the QoS of every topic, in one place.

Which names are relative and which absolute, decided per topic. One node set
(grid_publisher, aco_planner, simulator, cpg_gait, steering, a recorder) is one
robot in one world of its own: its simulator builds the boxes of its own /map
and makes its own simulated time. Everything such a set owns is therefore a
relative name, so a namespace moves it (``-r __ns:=/r1`` gives /r1/odom,
/r1/map, /r1/cmd_vel, /r1/plan, /r1/diagnostics, ...): the map, the plan, the
commands, the state streams, the contacts, the ground truth on diagnostics (not
the global /diagnostics of diagnostic_updater: each world's ground truth
belongs to its set; remap ``diagnostics:=/diagnostics`` to feed one aggregator),
and the inputs from RViz (clicked_point, goal_pose: remap RViz's tool topics to
the set's, e.g. /r1/clicked_point). Only /clock is absolute, because rclpy's
use_sim_time listens on /clock whatever the namespace; several sets each get
their own with the remap ``-r /clock:=/<robot>/clock`` on every node of the set
(the simulator publishes through the same remap), so no /clock has two
publishers (see the simulator's docstring). A subscriber of a topic uses
``QOS[topic]``; its publisher offers ``publisher_qos(topic)``, the same profile
but for a stream's history (STREAM_HISTORY: a lagging reader gets what it missed).
"""
from typing import Dict

from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

from aco_crawl.locomotion.icub import LOAD_LINKS

# --- QoS, named by purpose ----------------------------------------------------------
#: A latched topic (/map, /planned_path, /collision_count): a late subscriber gets the last message.
LATCHED_QOS = QoSProfile(depth=1, history=HistoryPolicy.KEEP_LAST, reliability=ReliabilityPolicy.RELIABLE,
                         durability=DurabilityPolicy.TRANSIENT_LOCAL)
#: Every transition of a state machine (steering's state): reliable and transient local like a latched
#: topic, but the last 20 kept, not 1: a burst of transitions (FOLLOWING, REPLANNING, TRAPPED within one
#: control step) reaches a reader whole instead of collapsed to its last (the crossing's monitor lost the
#: REPLANNING between them, and with it a replan, in 1 of 3 runs under load); a late subscriber gets the
#: recent transitions, the newest being the current state.
STATE_QOS = QoSProfile(depth=20, history=HistoryPolicy.KEEP_LAST, reliability=ReliabilityPolicy.RELIABLE,
                       durability=DurabilityPolicy.TRANSIENT_LOCAL)
#: High-rate state and command streams: keep only the newest few samples.
STREAM_QOS = QoSProfile(depth=5, history=HistoryPolicy.KEEP_LAST, reliability=ReliabilityPolicy.RELIABLE,
                        durability=DurabilityPolicy.VOLATILE)
#: Sparse events (a goal pose, a push): reliable, a burst of ten is kept (RViz's default depth).
EVENT_QOS = QoSProfile(depth=10, history=HistoryPolicy.KEEP_LAST, reliability=ReliabilityPolicy.RELIABLE,
                       durability=DurabilityPolicy.VOLATILE)
#: Commands that must each be served, even in a burst faster than the node (a storm of clicked toggles,
#: 100 /plan requests at once): reliable and KEEP_ALL, so a burst waits in the reader's queue (the
#: sender is held back when it is full) instead of losing the oldest as KEEP_LAST 10 did: every lost
#: toggle left a wrong /map, every lost request a client waiting for ever (bench/bench_load.py); and
#: the contacts of /collisions, which come in bursts (43 at once) that /collision_count counts.
QUEUED_QOS = QoSProfile(depth=1000, history=HistoryPolicy.KEEP_ALL, reliability=ReliabilityPolicy.RELIABLE,
                        durability=DurabilityPolicy.VOLATILE)
#: The /plan service's requests and answers (rclpy's default for services keeps the last 10).
SERVICE_QOS = QUEUED_QOS
#: /diagnostics at about 1 Hz: reliable and volatile like diagnostic_updater's publisher (a late
#: subscriber waits for the next report), so rqt_robot_monitor and diagnostic_aggregator match it.
DIAGNOSTICS_QOS = QoSProfile(depth=10, history=HistoryPolicy.KEEP_LAST, reliability=ReliabilityPolicy.RELIABLE,
                             durability=DurabilityPolicy.VOLATILE)

#: Messages a stream's publisher keeps for a reader that has not acknowledged them yet: a recorder
#: stalled on a loaded machine (a campaign's bag lost 6 /odom states in a row with 5) gets them again by
#: DDS reliability. A reader keeps its own depth (STREAM_QOS's 5: a controller wants the newest).
STREAM_HISTORY = 100

# --- names --------------------------------------------------------------------------
MAP = 'map'                              # nav_msgs/OccupancyGrid
CLICKED_POINT = 'clicked_point'          # geometry_msgs/PointStamped (RViz "Publish Point")
PLAN = 'plan'                            # service nav_msgs/srv/GetPlan
PLANNED_PATH = 'planned_path'            # nav_msgs/Path
CMD_VEL = 'cmd_vel'                      # geometry_msgs/Twist
ODOM = 'odom'                            # nav_msgs/Odometry
JOINT_STATES = 'joint_states'            # sensor_msgs/JointState
JOINT_COMMANDS = 'joint_commands'        # sensor_msgs/JointState
CPG_STATE = 'cpg_state'                  # std_msgs/Float64MultiArray
COLLISIONS = 'collisions'                # geometry_msgs/PointStamped, one per new contact (simulator)
COLLISION_COUNT = 'collision_count'      # std_msgs/UInt32
DIAGNOSTICS = 'diagnostics'              # diagnostic_msgs/DiagnosticArray (the simulator's ground truth)
CLOCK = '/clock'                         # rosgraph_msgs/Clock: absolute; remap it per robot set
GOAL_POSE = 'goal_pose'                  # geometry_msgs/PoseStamped (RViz "2D Goal Pose"), to steering
STEERING_STATE = 'steering_state'        # std_msgs/String, the path follower's state (locomotion.steering.State)
PLANNER_CONVERGENCE = 'planner_convergence'  # std_msgs/Float64MultiArray, generation-best objective per generation
PHEROMONE = 'pheromone'                  # nav_msgs/OccupancyGrid, the colony's τ at the end of each /plan, 0-100
# The scene for RViz, Foxglove and the bags (scene_publisher): REP 105/120 frames, the model, the board in 3D.
ROBOT_DESCRIPTION = 'robot_description'  # std_msgs/String, the URDF with package:// mesh URIs
BOARD_MARKERS = 'board_markers'          # visualization_msgs/MarkerArray, the board's boxes, at each /map
ROBOT_MARKERS = 'robot_markers'          # visualization_msgs/MarkerArray, every link's mesh and the trunk's trail
TF = 'tf'                                # tf2_msgs/TFMessage (where tf2_msgs is importable)
TF_STATIC = 'tf_static'                  # tf2_msgs/TFMessage, the fixed joints
PUSH = 'push'                            # geometry_msgs/WrenchStamped: a force on the trunk (simulator)
TELEPORT = 'teleport'                    # geometry_msgs/PoseStamped: the robot moved there rigidly (simulator)
# Repeatable crossings (sim.pacer's barriers): sensor_msgs/TimeReference, header.stamp the state handled,
# time_ref the next state the node must answer before the simulator steps from it.
STEERING_ACK = 'steering_ack'            # steering, at its control times (none while a plan is in flight)
GRID_ACK = 'grid_ack'                    # grid_publisher, at its scenario's events (/map published first)
CROSSING_ACK = 'crossing_ack'            # the crossing's orchestrator, once it has judged each control time


def load_topic(limb: str) -> str:
    """Return the load sensor topic of a limb (geometry_msgs/WrenchStamped): load/l_hand, load/r_knee, ..."""
    return f'load/{limb}'


#: The QoS of every topic above.
QOS: Dict[str, QoSProfile] = {
    MAP: LATCHED_QOS, PLANNED_PATH: LATCHED_QOS, COLLISION_COUNT: LATCHED_QOS,
    CLICKED_POINT: QUEUED_QOS, COLLISIONS: QUEUED_QOS,
    CMD_VEL: STREAM_QOS, ODOM: STREAM_QOS, JOINT_STATES: STREAM_QOS, JOINT_COMMANDS: STREAM_QOS,
    CPG_STATE: STREAM_QOS, CLOCK: STREAM_QOS, DIAGNOSTICS: DIAGNOSTICS_QOS,
    GOAL_POSE: EVENT_QOS, STEERING_STATE: STATE_QOS, PLANNER_CONVERGENCE: LATCHED_QOS, PUSH: EVENT_QOS,
    TELEPORT: EVENT_QOS, PHEROMONE: LATCHED_QOS,
    ROBOT_DESCRIPTION: LATCHED_QOS, BOARD_MARKERS: LATCHED_QOS, ROBOT_MARKERS: STREAM_QOS, TF: STREAM_QOS,
    TF_STATIC: LATCHED_QOS,
    # Latched: only the newest answer counts, and one given before the simulator listens must reach it.
    STEERING_ACK: LATCHED_QOS, GRID_ACK: LATCHED_QOS, CROSSING_ACK: LATCHED_QOS,
    **{load_topic(limb): STREAM_QOS for limb in LOAD_LINKS},
}


#: The depth of a viewer's polled subscription to a stream (ros_common.Polled): it takes only the newest.
NEWEST_ONLY = 1


def with_depth(qos: QoSProfile, depth: int) -> QoSProfile:
    """Return ``qos`` keeping ``depth`` messages (its history, reliability and durability as they are)."""
    return QoSProfile(depth=depth, history=qos.history, reliability=qos.reliability, durability=qos.durability)


def publisher_qos(topic: str) -> QoSProfile:
    """Return the QoS a publisher of ``topic`` offers: QOS[topic], a stream's with STREAM_HISTORY kept."""
    qos = QOS[topic]
    return with_depth(qos, STREAM_HISTORY) if qos is STREAM_QOS else qos
