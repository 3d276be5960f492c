"""PyBullet world of the crawling iCub: the real model, a board built from an occupancy grid, load sensors.

No ROS here: the simulator node only translates messages to and from a
:class:`World`.

Frames
- map: x east, y north, z up; the board's cell (0, 0) has its lower-left
  corner at ``origin``, as in nav_msgs/OccupancyGrid.
- base_link: the iCub's root link position with a clean crawling orientation:
  x forward (where the head points), y to the robot's left, z out of its back.
  The model's own root frame has x backward, y right, z towards the head; and
  PyBullet reports the root's *inertial* frame, which is converted here.
"""
import hashlib
import math
import os
import tempfile
import time
import xml.etree.ElementTree as ET
from dataclasses import dataclass
from typing import Callable, Dict, List, Mapping, Optional, Sequence, Tuple

import numpy as np
import pybullet as p

from aco_crawl.locomotion import icub
from aco_crawl.locomotion.fall import has_fallen
from aco_crawl.sim.footprint import Cell, ObstacleDeferral, footprint_cells
from aco_crawl.sim.ground_truth import GroundTruth
from aco_crawl.sim.terrain import rough_floor

#: Each joint's index in icub.JOINTS (set_targets by name, 40 times a second).
_JOINT_INDEX = {name: k for k, name in enumerate(icub.JOINTS)}
# base_link axes in the model's root frame (columns: forward, left, up).
_ROOT_TO_BASE = np.array([[0.0, 0.0, 1.0], [0.0, -1.0, 0.0], [1.0, 0.0, 0.0]])

#: The hands' collision shape: a box over the palm and the open fingers, in each hand link's
#: frame (centre, half extents; m). The hand mesh's convex hull, which includes the raised
#: thumb, rests on a fingertip or an edge; a crawling hand rests on its palm. The box spans
#: the mesh's bounding box along the hand (x, wrist to fingertips, mirrored for the right
#: hand) and across its thickness (y, the palm normal), and the palm's width (z) without
#: the thumb (icub-models 3.2.0 meshes, measured).
PALM_BOXES: Dict[str, Tuple[Tuple[float, float, float], Tuple[float, float, float]]] = {
    'l_hand': ((0.07, 0.006, 0.015), (0.07, 0.022, 0.035)),
    'r_hand': ((-0.07, 0.006, 0.015), (0.07, 0.022, 0.035)),
}

#: The physics step at which ``position_gain`` is given (s).
REFERENCE_STEP = 1.0 / 240.0

#: Side (m) of the rough floor, centred on the origin: room for a minute of crawling.
ROUGH_FLOOR_SIZE = 16.0

#: New contacts kept for :meth:`World.take_collisions` until taken (the oldest go first beyond it).
MAX_PENDING_COLLISIONS = 10000

WALL_HEIGHT = 0.30
BOX_HEIGHT = 0.30
WALL_THICKNESS = 0.05


def stripped_urdf(cache_dir: Optional[str] = None, model: str = 'iCubGazeboV2_5') -> str:
    """Write the iCub URDF without its inertia-less leaf links, with absolute mesh paths; return its path.

    174 of the model's 213 links (skin, IMU, frames) have no <inertial>; PyBullet
    would give each 1 kg (207 kg in all). They are all leaves on fixed joints,
    so removing them leaves the real 33.06 kg robot. The hands collide as the
    boxes of :data:`PALM_BOXES`. The cached file's name carries a hash of the
    source model's path and of the hand boxes: another checkout or venv (whose
    mesh paths differ) or a changed hand box never reuses a stale file.
    """
    import icub_models
    src = str(icub_models.get_model_file(model))
    share = os.path.dirname(os.path.dirname(os.path.dirname(src)))  # <prefix>/share/iCub
    cache_dir = cache_dir or os.path.join(tempfile.gettempdir(), f'aco_crawl-{os.getuid()}')
    os.makedirs(cache_dir, exist_ok=True)
    key = hashlib.sha1(repr((src, sorted(PALM_BOXES.items()))).encode()).hexdigest()[:12]
    out = os.path.join(cache_dir, f'{model}-stripped-palms-{key}.urdf')
    if os.path.exists(out) and os.path.getmtime(out) >= os.path.getmtime(src):
        return out
    tree = ET.parse(src)
    root = tree.getroot()
    while True:
        parents = {j.find('parent').get('link') for j in root.findall('joint')}
        drop = {link.get('name') for link in root.findall('link')
                if link.find('inertial') is None and link.get('name') not in parents}
        if not drop:
            break
        for link in root.findall('link'):
            if link.get('name') in drop:
                root.remove(link)
        for joint in root.findall('joint'):
            if joint.find('child').get('link') in drop:
                root.remove(joint)
    for link in root.findall('link'):
        box = PALM_BOXES.get(link.get('name'))
        if box is not None:
            collision = link.find('collision')
            collision.find('origin').set('xyz', ' '.join(str(v) for v in box[0]))
            collision.find('origin').set('rpy', '0 0 0')
            geometry = collision.find('geometry')
            for child in list(geometry):
                geometry.remove(child)
            ET.SubElement(geometry, 'box', size=' '.join(str(2 * v) for v in box[1]))
    for element in root.findall('gazebo'):
        root.remove(element)
    for mesh in root.iter('mesh'):
        mesh.set('filename', mesh.get('filename').replace('package://iCub', share))
    tmp = f'{out}.{os.getpid()}.tmp'
    tree.write(tmp)
    os.replace(tmp, out)
    return out


class BuildCancelled(Exception):
    """A board build ended early because its ``cancelled`` callable said so."""


def _unless_cancelled(cancelled: Callable[[], bool]) -> None:
    """Raise BuildCancelled when ``cancelled()`` says so: a build asks between bodies."""
    if cancelled():
        raise BuildCancelled('the build of the board was cancelled')


@dataclass
class TrunkState:
    """The trunk (base_link) in the map frame."""

    position: np.ndarray            # x, y, z (m)
    orientation: np.ndarray         # quaternion x, y, z, w
    rpy: np.ndarray                 # roll, pitch, yaw (rad); pitch < 0 is head-up
    linear: np.ndarray              # velocity (m/s), map frame
    angular: np.ndarray             # angular velocity (rad/s), map frame

    @property
    def heading(self) -> float:
        return float(self.rpy[2])

    @property
    def rotation(self) -> np.ndarray:
        """base_link axes in the map frame (3x3, columns forward, left, up)."""
        return np.array(p.getMatrixFromQuaternion(self.orientation.tolist())).reshape(3, 3)


@dataclass
class Collision:
    """A new contact of the robot with a wall or an obstacle box."""

    count: int
    link: str
    point: Tuple[float, float, float]
    obstacle: str                    # 'wall' or 'box x,y'


@dataclass
class Board:
    """The board now built: obstacle mask [y, x], cell size (m), lower-left corner (x, y, yaw)."""

    occupied: np.ndarray
    resolution: float
    origin: Tuple[float, float, float]

    def to_map(self, lx: float, ly: float) -> Tuple[float, float]:
        """Board-frame (from the lower-left corner, along the rows) to map-frame coordinates."""
        ox, oy, yaw = self.origin
        c, s = math.cos(yaw), math.sin(yaw)
        return ox + c * lx - s * ly, oy + s * lx + c * ly

    def to_board(self, x: float, y: float) -> Tuple[float, float]:
        """Map-frame to board-frame coordinates (the inverse of :meth:`to_map`)."""
        ox, oy, yaw = self.origin
        c, s = math.cos(yaw), math.sin(yaw)
        return c * (x - ox) + s * (y - oy), -s * (x - ox) + c * (y - oy)


class World:
    """The iCub on a board of square cells, with a wall around it and a box on every obstacle cell.

    ``step()`` advances one fixed physics step; joint targets set with
    :meth:`set_targets` are tracked by position motors with the force caps of
    :data:`aco_crawl.locomotion.icub.FORCE_LIMITS`.
    """

    def __init__(self, time_step: float = 1.0 / 240.0, gui: bool = False,
                 load_filter_tau: float = 0.03, load_spike_cap: float = 400.0,
                 friction: float = 0.8, position_gain: float = 0.1,
                 solver_iterations: int = 30, cache_dir: Optional[str] = None,
                 ground_truth: bool = True, rough_floor_m: float = 0.0, floor_seed: int = 0,
                 impedance: Optional[Mapping[str, Tuple[float, float]]] = None):
        unknown = sorted(set(impedance or {}) - set(icub.JOINTS))
        if unknown:
            raise ValueError(f'impedance: {unknown[0]!r} is not a joint of the model')
        self.time_step = float(time_step)
        self.client = p.connect(p.GUI if gui else p.DIRECT)
        self._p = dict(physicsClientId=self.client)
        p.resetSimulation(**self._p)
        p.setGravity(0, 0, -9.81, **self._p)
        p.setPhysicsEngineParameter(fixedTimeStep=self.time_step, numSolverIterations=solver_iterations,
                                    **self._p)
        if gui:
            p.configureDebugVisualizer(p.COV_ENABLE_GUI, 0, **self._p)
        self.friction = friction
        # PyBullet's position gain closes that fraction of the error per step: the gain is
        # given at the reference step and rescaled, so the motors' time constant (and the
        # gait) does not change with the step.
        self.position_gain = position_gain
        self._step_gain = position_gain * self.time_step / REFERENCE_STEP
        self.load_filter_tau = load_filter_tau
        self.load_spike_cap = load_spike_cap
        self.sim_time = 0.0
        self.steps = 0
        #: Wall seconds spent inside pybullet.stepSimulation: the bare physics, for its real-time factor.
        self.physics_wall_s = 0.0
        #: While true, step() adds the thread's CPU seconds in its parts to :attr:`cpu_s` (sim.budget.StateBudget).
        self.cpu_timing = False
        self.cpu_s = {'physics': 0.0, 'ground_truth': 0.0, 'world_other': 0.0}
        self.collision_count = 0
        self.last_collision: Optional[Collision] = None
        #: Every new contact since the last :meth:`take_collisions`, in order.
        self.new_collisions: List[Collision] = []
        #: Obstacle cells of the board whose box waits for the robot to leave them (``spare_robot``).
        self.deferral = ObstacleDeferral()
        self.grid: Optional[Board] = None
        self._boxes: Dict[Tuple[int, int], int] = {}
        self._walls: List[int] = []
        self._tiles: List[int] = []
        self._touching: set = set()
        if rough_floor_m > 0.0:     # bumps within ±rough_floor_m around z = 0 (sim.terrain)
            self.ground = rough_floor(self.client, ROUGH_FLOOR_SIZE, rough_floor_m, seed=floor_seed,
                                      friction=friction)
        else:
            plane = p.createCollisionShape(p.GEOM_PLANE, **self._p)
            self.ground = p.createMultiBody(0, plane, **self._p)
            p.changeDynamics(self.ground, -1, lateralFriction=friction, **self._p)
        self.robot = p.loadURDF(stripped_urdf(cache_dir), [0, 0, 1], useFixedBase=False,
                                flags=p.URDF_USE_INERTIA_FROM_FILE, **self._p)
        self._index: Dict[str, int] = {}
        self._link_index: Dict[str, int] = {'root_link': -1}
        for i in range(p.getNumJoints(self.robot, **self._p)):
            info = p.getJointInfo(self.robot, i, **self._p)
            self._link_index[info[12].decode()] = i
            if info[2] == p.JOINT_REVOLUTE:
                self._index[info[1].decode()] = i
        missing = [j for j in icub.JOINTS if j not in self._index]
        if missing:
            raise RuntimeError(f'the iCub model lacks joints {missing}')
        self.joint_ids = [self._index[j] for j in icub.JOINTS]
        self._link_names = {i: n for n, i in self._link_index.items()}
        self.forces = [icub.FORCE_LIMITS[j] for j in icub.JOINTS]
        self.max_velocities = [icub.VELOCITY_LIMITS[j] for j in icub.JOINTS]
        self.limits = np.array([p.getJointInfo(self.robot, i, **self._p)[8:10] for i in self.joint_ids])
        self.load_link_ids = {name: self._link_index[link] for name, link in icub.LOAD_LINKS.items()}
        for link in [-1, *range(p.getNumJoints(self.robot, **self._p))]:
            p.changeDynamics(self.robot, link, lateralFriction=friction, **self._p)
        self._inertial = p.getDynamicsInfo(self.robot, -1, **self._p)[3:5]
        self._inv_inertial = p.invertTransform(*self._inertial)
        # base_link's pose from the base's centre-of-mass frame in one transform: the inertial offset,
        # then the URDF root's axes turned to base_link's (trunk() composes it with the base's pose).
        # In double precision here: PyBullet's multiplyTransforms is off by up to 8e-8.
        self._base_link_from_com = (tuple(self._inv_inertial[0]),
                                    _quat_multiply(self._inv_inertial[1], _quat_from_matrix(_ROOT_TO_BASE)))
        self.loads = {name: 0.0 for name in icub.LOAD_LINKS}
        # Joints under impedance control instead of the position motor, ``impedance`` (joint name ->
        # stiffness N·m/rad, damping N·m·s/rad; none by default): step() applies the torque
        # K (target − q) − D q̇, clipped to the joint's cap, before each physics step (the velocity
        # limit does not apply to them). Kept as (index in JOINTS, stiffness, damping, cap).
        self._impedance: List[Tuple[int, float, float, float]] = []
        for name, (stiffness, damping) in (impedance or {}).items():
            if stiffness > 0.0:
                k = _JOINT_INDEX[name]
                self._impedance.append((k, float(stiffness), float(damping), float(self.forces[k])))
        self.impedance_torques = np.zeros(len(self._impedance))    # applied in the last step (N·m)
        self.targets = np.array(icub.posture())
        self.commanded = self.targets.copy()     # the last targets as requested, before clipping
        self.truth: Optional[GroundTruth] = GroundTruth.for_world(self) if ground_truth else None

    # ----------------------------------------------------------------- robot
    @property
    def mass(self) -> float:
        n = p.getNumJoints(self.robot, **self._p)
        return sum(p.getDynamicsInfo(self.robot, i, **self._p)[0] for i in range(-1, n))

    def reset_robot(self, x: float = 0.0, y: float = 0.0, heading: float = 0.0,
                    pitch: float = -0.3, height: float = 0.40,
                    joints: Optional[Sequence[float]] = None) -> None:
        """Place the robot prone at (x, y) facing ``heading`` (rad), joints at ``joints`` (crawl posture)."""
        joints = icub.posture() if joints is None else list(joints)
        base = p.getQuaternionFromEuler([0.0, pitch, heading])
        root_rot = np.array(p.getMatrixFromQuaternion(base)).reshape(3, 3) @ _ROOT_TO_BASE.T
        root_q = _quat_from_matrix(root_rot)
        pos, orn = p.multiplyTransforms([x, y, height], root_q, *self._inertial)
        p.resetBasePositionAndOrientation(self.robot, pos, orn, **self._p)
        p.resetBaseVelocity(self.robot, [0, 0, 0], [0, 0, 0], **self._p)
        for i, q in zip(self.joint_ids, joints):
            p.resetJointState(self.robot, i, q, 0.0, **self._p)
        self.set_targets(joints)
        self.loads = {name: 0.0 for name in icub.LOAD_LINKS}
        self._touching = set()

    def settle(self, seconds: float = 1.0) -> None:
        """Let the robot drop onto its hands and knees holding the current targets.

        The ground truth (:attr:`truth`) starts afresh after the settle: it measures the crawl.
        """
        for _ in range(int(round(seconds / self.time_step))):
            self.step()
        if self.truth is not None:
            self.truth.reset()

    def set_targets(self, positions: Sequence[float], names: Optional[Sequence[str]] = None) -> None:
        """Joint position targets (rad), in JOINTS order or for the given joint names; clipped to limits.

        The motors track them with the force caps of ``icub.FORCE_LIMITS`` and never
        faster than ``icub.VELOCITY_LIMITS``; what was asked before clipping is kept in
        :attr:`commanded` (the ground truth counts clipped commands).
        """
        if names is None:
            self.commanded = np.asarray(positions, float).copy()
        else:
            index = _JOINT_INDEX
            for name, q in zip(names, positions):
                k = index.get(name)
                if k is None:
                    raise ValueError(f'{name!r} is not a joint of the iCub')
                self.commanded[k] = float(q)
        self.targets = np.clip(self.commanded, self.limits[:, 0], self.limits[:, 1])
        # Every argument by position (half the cost of keywords: 16 against 35 us for the 32 joints);
        # targetVelocity 0 and velocityGain 1 are PyBullet's defaults (test_world: the same steps).
        robot, control, gain, client = self.robot, p.POSITION_CONTROL, self._step_gain, self.client
        for i, q, force, speed in zip(self.joint_ids, self.targets.tolist(), self.forces, self.max_velocities):
            p.setJointMotorControl2(robot, i, control, q, 0.0, force, gain, 1.0, speed, client)
        for k, _, _, _ in self._impedance:       # its motor off: step() applies the impedance's torque
            p.setJointMotorControl2(self.robot, self.joint_ids[k], p.VELOCITY_CONTROL, targetVelocity=0.0,
                                    force=0.0, **self._p)

    def step(self) -> None:
        """One physics step; then the load filters and collision count are updated.

        While :attr:`cpu_timing` is on, the thread's CPU seconds in stepSimulation, in the
        ground truth and in the rest of the step are added to :attr:`cpu_s`.
        """
        timing = self.cpu_timing
        if timing:
            entered = time.thread_time()
        for n, (k, stiffness, damping, cap) in enumerate(self._impedance):
            q, q_dot = p.getJointState(self.robot, self.joint_ids[k], **self._p)[:2]
            tau = min(cap, max(-cap, stiffness * (self.targets[k] - q) - damping * q_dot))
            p.setJointMotorControl2(self.robot, self.joint_ids[k], p.TORQUE_CONTROL, force=tau, **self._p)
            self.impedance_torques[n] = tau
        if timing:
            before = time.thread_time()
        started = time.perf_counter()
        p.stepSimulation(**self._p)
        self.physics_wall_s += time.perf_counter() - started
        if timing:
            physics = time.thread_time() - before
        self.steps += 1
        self.sim_time = self.steps * self.time_step
        contacts = p.getContactPoints(bodyA=self.robot, **self._p)
        self._update_loads(contacts)
        self._update_collisions(contacts)
        truth = 0.0
        if self.truth is not None:
            if timing:
                before = time.thread_time()
            self.truth.record(self.commanded, self.targets, contacts, self.motor_torques())
            if timing:
                truth = time.thread_time() - before
        if timing:
            cpu = self.cpu_s
            cpu['physics'] += physics
            cpu['ground_truth'] += truth
            cpu['world_other'] += time.thread_time() - entered - physics - truth

    @property
    def physics_real_time_factor(self) -> float:
        """Return simulated s per wall s inside pybullet.stepSimulation alone, since the world was built (0 before)."""
        return self.sim_time / self.physics_wall_s if self.physics_wall_s > 0.0 else 0.0

    def _update_loads(self, contacts) -> None:
        alpha = self.time_step / (self.time_step + self.load_filter_tau)
        raw = {name: 0.0 for name in self.load_link_ids}
        by_link = {i: name for name, i in self.load_link_ids.items()}
        for c in contacts:
            if c[2] == self.robot:
                continue
            name = by_link.get(c[3])
            if name is not None:
                raw[name] += c[9]
        for name, force in raw.items():
            force = min(force, self.load_spike_cap)   # single-step spikes exceed 1 kN
            self.loads[name] += alpha * (force - self.loads[name])

    def _update_collisions(self, contacts) -> None:
        """Count the robot's new contacts with a wall or a box among this step's ``contacts`` (robot's, as bodyA).

        One contact query a step serves the loads, the ground truth and this: the
        walls and boxes are looked up only when the robot touches something other
        than the ground (a query per obstacle body, as before, cost 9 PyBullet calls
        a physics step on board8).
        """
        now = set()
        obstacles = None
        for c in contacts:
            body = c[2]
            if body == self.robot or body == self.ground:
                continue
            if obstacles is None:
                obstacles = {b: 'wall' for b in self._walls}
                obstacles.update({b: f'box {x},{y}' for (x, y), b in self._boxes.items()})
            what = obstacles.get(body)
            if what is None:
                continue
            key = (body, c[3])
            now.add(key)
            if key not in self._touching:
                self.collision_count += 1
                self.last_collision = Collision(self.collision_count, self._link_names.get(c[3], '?'),
                                                tuple(c[6]), what)
                self.new_collisions.append(self.last_collision)
        if len(self.new_collisions) > MAX_PENDING_COLLISIONS:
            del self.new_collisions[:-MAX_PENDING_COLLISIONS]
        self._touching = now

    def take_collisions(self) -> List[Collision]:
        """Return every new contact since the last call, in order (their ``count`` runs on), and forget them.

        A step can start many contacts at once (43 when a box was built inside the
        robot); each is one :class:`Collision`, so a caller that publishes them all
        stays consistent with :attr:`collision_count`. At most
        MAX_PENDING_COLLISIONS wait: a caller that never takes them loses the oldest.
        """
        taken, self.new_collisions = self.new_collisions, []
        return taken

    def trunk(self) -> TrunkState:
        """Pose and twist of base_link in the map frame."""
        pos, orn = p.getBasePositionAndOrientation(self.robot, **self._p)
        (vx, vy, vz), ang = p.getBaseVelocity(self.robot, **self._p)
        offset, turn = self._base_link_from_com
        ox, oy, oz = _rotate(orn, offset)            # from the centre of mass to base_link, map frame
        root_pos, quat = (pos[0] + ox, pos[1] + oy, pos[2] + oz), _quat_multiply(orn, turn)
        # Linear velocity of the root link origin (PyBullet's is the centre of mass's): v + ω × offset.
        wx, wy, wz = ang
        lin = (vx + wy * oz - wz * oy, vy + wz * ox - wx * oz, vz + wx * oy - wy * ox)
        return TrunkState(np.array(root_pos), np.array(quat), np.array(p.getEulerFromQuaternion(quat)),
                          np.array(lin), np.array(ang))

    def place_trunk(self, x: float, y: float, heading: Optional[float] = None) -> None:
        """Move the whole robot rigidly so its trunk is at (x, y) facing ``heading`` (None: as now).

        The posture, the height, roll and pitch and the velocities (turned with the
        robot) are kept: a kidnapped-robot displacement. ValueError (nothing moved)
        for a place off the board, more than 1 km away, or where the robot would
        touch a box or the wall.
        """
        trunk = self.trunk()
        heading = trunk.heading if heading is None else float(heading)
        if not all(math.isfinite(v) and abs(v) <= 1000.0 for v in (x, y, heading)):
            raise ValueError('not a finite place within 1 km')
        g = self.grid
        if g is not None:
            lx, ly = g.to_board(x, y)
            rows, cols = g.occupied.shape
            if not (0.0 <= lx <= cols * g.resolution and 0.0 <= ly <= rows * g.resolution):
                raise ValueError('off the board')
        turn = heading - trunk.heading
        c, s = math.cos(turn), math.sin(turn)
        rot = np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])
        pos, orn = p.getBasePositionAndOrientation(self.robot, **self._p)
        lin, ang = p.getBaseVelocity(self.robot, **self._p)
        new_pos = rot @ (np.array(pos) - trunk.position) + np.array([x, y, trunk.position[2]])
        _, new_orn = p.multiplyTransforms([0, 0, 0], p.getQuaternionFromEuler([0, 0, turn]), [0, 0, 0], orn)
        p.resetBasePositionAndOrientation(self.robot, new_pos.tolist(), new_orn, **self._p)
        p.resetBaseVelocity(self.robot, (rot @ np.array(lin)).tolist(), (rot @ np.array(ang)).tolist(), **self._p)
        if any(p.getClosestPoints(self.robot, body, 0.0, **self._p) for body in [*self._walls, *self._boxes.values()]):
            p.resetBasePositionAndOrientation(self.robot, pos, orn, **self._p)
            p.resetBaseVelocity(self.robot, lin, ang, **self._p)
            raise ValueError('the robot would touch a box or the wall')

    def motor_torques(self) -> Optional[List[Tuple[int, float]]]:
        """(index in JOINTS, torque N·m) the impedance applied in the last step; None without one.

        PyBullet reports no motor torque for a joint under torque control: these are the torques given.
        """
        if not self._impedance:
            return None
        return [(k, float(tau)) for (k, _, _, _), tau in zip(self._impedance, self.impedance_torques)]

    def joint_states(self) -> Tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Positions (rad), velocities (rad/s) and applied torques (N·m), in JOINTS order."""
        states = p.getJointStates(self.robot, self.joint_ids, **self._p)
        torques = np.array([s[3] for s in states])
        for k, tau in self.motor_torques() or []:
            torques[k] = tau
        return np.array([s[0] for s in states]), np.array([s[1] for s in states]), torques

    def fallen(self) -> bool:
        """Tell whether the robot is no longer on hands and knees (rolled over, collapsed or nose-down)."""
        trunk = self.trunk()
        return has_fallen(trunk.rpy[0], trunk.rpy[1], trunk.position[2])

    def link_position(self, link: str) -> np.ndarray:
        state = p.getLinkState(self.robot, self._link_index[link], **self._p)
        return np.array(state[4])

    def contact_links(self) -> List[str]:
        """Names of the robot links touching the ground or the board now."""
        links = {c[3] for c in p.getContactPoints(bodyA=self.robot, bodyB=self.ground, **self._p)}
        return sorted(self._link_names.get(i, '?') for i in links)

    # ------------------------------------------------------------------ grid
    def set_map(self, grid, cancelled: Optional[Callable[[], bool]] = None, spare_robot: bool = False) -> List[Cell]:
        """Build the world of an :class:`aco_crawl.planning.grid.Grid` (obstacles, cell size, origin).

        See :meth:`set_grid` (``spare_robot``, the cells returned).
        """
        return self.set_grid(grid.occupied, grid.resolution, grid.origin, cancelled, spare_robot)

    def set_grid(self, occupied: np.ndarray, resolution: float,
                 origin: Sequence[float] = (0.0, 0.0, 0.0), cancelled: Optional[Callable[[], bool]] = None,
                 spare_robot: bool = False) -> List[Cell]:
        """Build the board, the wall and a box on every obstacle cell; update only what changed.

        ``occupied[y, x]`` is a bool array with y counted from the bottom (row 0
        is the lowest row), as nav_msgs/OccupancyGrid; ``resolution`` is the cell
        size (m) and ``origin`` the map pose (x, y[, yaw]) of the lower-left corner.
        ``cancelled`` is asked between bodies: when it says True the build stops
        with :class:`BuildCancelled`, the world half built (a node that is stopping).

        ``spare_robot``: a new obstacle on a cell under the robot's footprint
        (:func:`aco_crawl.sim.footprint.footprint_cells` of the trunk now) gets no box
        yet, since a box built inside the robot throws it through the wall; the cell
        waits in :attr:`deferral` until :meth:`build_deferred` finds the robot gone.
        Returns the cells deferred by this call (sorted), and builds those deferred
        before that the robot has left.
        """
        cancelled = cancelled or (lambda: False)
        occupied = np.asarray(occupied, bool)
        if occupied.ndim != 2 or occupied.size == 0:
            raise ValueError('occupied must be a non-empty 2-D array [y, x]')
        if not resolution > 0:
            raise ValueError('resolution must be positive')
        origin = tuple(float(v) for v in origin) + (0.0,) * (3 - len(origin))
        board = Board(occupied.copy(), float(resolution), origin[:3])
        same_frame = (self.grid is not None and self.grid.occupied.shape == occupied.shape
                      and self.grid.resolution == board.resolution and self.grid.origin == board.origin)
        if not same_frame:
            self._clear_grid()
            self.deferral.clear()
            self._build_board(board, cancelled)
        wanted = {(int(x), int(y)) for y, x in zip(*np.nonzero(occupied))}
        for cell in list(self._boxes):
            if cell not in wanted:
                p.removeBody(self._boxes.pop(cell), **self._p)
        self.deferral.removed(self.deferral.pending - wanted)
        new = wanted - set(self._boxes) - self.deferral.pending
        deferred: List[Cell] = []
        if spare_robot:
            new |= set(self.deferral.moved(self.robot_cells(board)))      # left since: built now
            deferred = self.deferral.added(new)
            new -= set(deferred)
        else:
            new |= self.deferral.pending
            self.deferral.clear()
        self._add_boxes(board, sorted(new), cancelled)
        self.grid = board
        return deferred

    def robot_cells(self, board: Optional[Board] = None) -> frozenset:
        """Cells of the board (now built, or ``board``) under the robot's footprint now (sim.footprint)."""
        board = board or self.grid
        if board is None:
            return frozenset()
        trunk = self.trunk()
        return footprint_cells(float(trunk.position[0]), float(trunk.position[1]), trunk.heading,
                               board.resolution, board.origin, board.occupied.shape)

    def build_deferred(self) -> List[Cell]:
        """Build the boxes of deferred cells (``spare_robot`` of :meth:`set_grid`) the robot has left; return them."""
        if not self.deferral.pending or self.grid is None:
            return []
        cells = self.deferral.moved(self.robot_cells())
        self._add_boxes(self.grid, cells, lambda: False)
        return cells

    def _add_boxes(self, board: Board, cells: Sequence[Cell], cancelled: Callable[[], bool]) -> None:
        if not cells:
            return
        resolution = board.resolution
        half = [resolution / 2, resolution / 2, BOX_HEIGHT / 2]
        col = p.createCollisionShape(p.GEOM_BOX, halfExtents=half, **self._p)
        vis = p.createVisualShape(p.GEOM_BOX, halfExtents=half, rgbaColor=[0.75, 0.3, 0.2, 1], **self._p)
        orn = p.getQuaternionFromEuler([0, 0, board.origin[2]])
        for x, y in cells:
            _unless_cancelled(cancelled)
            cx, cy = board.to_map((x + 0.5) * resolution, (y + 0.5) * resolution)
            self._boxes[(x, y)] = p.createMultiBody(0, col, vis, [cx, cy, BOX_HEIGHT / 2], orn, **self._p)

    @property
    def boxes(self) -> List[Tuple[int, int]]:
        """Cells (x, y) that carry an obstacle box now."""
        return sorted(self._boxes)

    def cell_centre(self, x: int, y: int) -> Tuple[float, float]:
        g = self.grid
        if g is None:
            return float(x), float(y)
        return g.to_map((x + 0.5) * g.resolution, (y + 0.5) * g.resolution)

    def _clear_grid(self) -> None:
        for body in [*self._boxes.values(), *self._walls, *self._tiles]:
            p.removeBody(body, **self._p)
        self._boxes.clear()
        self._walls = []
        self._tiles = []
        self._touching = set()

    def _build_board(self, board: Board, cancelled: Callable[[], bool]) -> None:
        rows, cols = board.occupied.shape
        res = board.resolution
        width, depth = cols * res, rows * res
        t, h = WALL_THICKNESS, WALL_HEIGHT
        orn = p.getQuaternionFromEuler([0, 0, board.origin[2]])
        for (hx, hy), (lx, ly) in (
                ((width / 2 + t, t / 2), (width / 2, -t / 2)),
                ((width / 2 + t, t / 2), (width / 2, depth + t / 2)),
                ((t / 2, depth / 2), (-t / 2, depth / 2)),
                ((t / 2, depth / 2), (width + t / 2, depth / 2))):
            col = p.createCollisionShape(p.GEOM_BOX, halfExtents=[hx, hy, h / 2], **self._p)
            vis = p.createVisualShape(p.GEOM_BOX, halfExtents=[hx, hy, h / 2],
                                      rgbaColor=[0.55, 0.55, 0.6, 1], **self._p)
            px, py = board.to_map(lx, ly)
            self._walls.append(p.createMultiBody(0, col, vis, [px, py, h / 2], orn, **self._p))
        # A chess-like board: thin visual-only tiles (no collision shape).
        half = [res / 2, res / 2, 0.0005]
        dark = p.createVisualShape(p.GEOM_BOX, halfExtents=half, rgbaColor=[0.25, 0.25, 0.3, 1], **self._p)
        light = p.createVisualShape(p.GEOM_BOX, halfExtents=half, rgbaColor=[0.85, 0.85, 0.8, 1], **self._p)
        for y in range(rows):
            _unless_cancelled(cancelled)
            for x in range(cols):
                cx, cy = board.to_map((x + 0.5) * res, (y + 0.5) * res)
                self._tiles.append(p.createMultiBody(0, -1, dark if (x + y) % 2 == 0 else light,
                                                     [cx, cy, 0.0005], orn, **self._p))

    # ------------------------------------------------------------- rendering
    def render(self, width: int = 320, height: int = 240, distance: float = 1.6,
               yaw: float = 45.0, pitch: float = -30.0, target: Optional[Sequence[float]] = None) -> np.ndarray:
        """Render an RGB image (height, width, 3) from a camera looking at ``target`` (default: the trunk)."""
        if target is None:
            target = self.trunk().position.tolist()
            target[2] = 0.2
        view = p.computeViewMatrixFromYawPitchRoll(target, distance, yaw, pitch, 0, 2, **self._p)
        proj = p.computeProjectionMatrixFOV(60, width / height, 0.05, 30, **self._p)
        img = p.getCameraImage(width, height, view, proj, renderer=p.ER_TINY_RENDERER,
                               shadow=0, **self._p)
        return np.reshape(np.asarray(img[2], np.uint8), (height, width, 4))[:, :, :3]

    def render_board(self, width: int = 480, height: int = 360, pitch: float = -55.0) -> np.ndarray:
        """Render the whole board from above and south of it, the robot on it (a crossing's overview).

        Without a board, the view of :meth:`render` (following the trunk).
        """
        g = self.grid
        if g is None:
            return self.render(width, height)
        rows, cols = g.occupied.shape
        # Aimed a little south of the centre: the near rows, larger in perspective, stay in the frame.
        cx, cy = g.to_map(cols * g.resolution / 2, rows * g.resolution * 0.42)
        size = max(rows, cols) * g.resolution
        # The 60 degree vertical field of view takes the board's depth, foreshortened by the pitch,
        # and its width; the larger of the two sets the distance.
        fit_height = size * math.sin(math.radians(-pitch)) / (2 * math.tan(math.radians(30)))
        fit_width = size / (2 * math.tan(math.radians(30)) * width / height)
        yaw = math.degrees(g.origin[2])
        return self.render(width, height, distance=1.3 * max(fit_height, fit_width), yaw=yaw,
                           pitch=pitch, target=[cx, cy, 0.0])

    def close(self) -> None:
        if self.client is not None:
            try:
                p.disconnect(**self._p)
            except p.error:
                pass
            self.client = None

    def __enter__(self) -> 'World':
        return self

    def __exit__(self, *exc) -> None:
        self.close()


def gif_frame(rgb: np.ndarray):
    """Return one GIF frame: the RGB array on a 128-colour adaptive palette (Pillow), a third of its memory."""
    from PIL import Image
    return Image.fromarray(rgb).convert('P', palette=Image.ADAPTIVE, colors=128)


def save_gif(frames: Sequence, path: str, fps: float = 10.0) -> None:
    """Write frames (RGB arrays, or :func:`gif_frame` images taken as they came) to an animated GIF."""
    images = [gif_frame(f) if isinstance(f, np.ndarray) else f for f in frames]
    images[0].save(path, save_all=True, append_images=images[1:], duration=int(1000 / fps), loop=0,
                   optimize=True)


def _quat_multiply(a: Sequence[float], b: Sequence[float]) -> Tuple[float, float, float, float]:
    """Return the Hamilton product a b of quaternions (x, y, z, w), normalised."""
    x1, y1, z1, w1 = a
    x2, y2, z2, w2 = b
    x, y = w1 * x2 + x1 * w2 + y1 * z2 - z1 * y2, w1 * y2 - x1 * z2 + y1 * w2 + z1 * x2
    z, w = w1 * z2 + x1 * y2 - y1 * x2 + z1 * w2, w1 * w2 - x1 * x2 - y1 * y2 - z1 * z2
    norm = math.sqrt(x * x + y * y + z * z + w * w)
    return x / norm, y / norm, z / norm, w / norm


def _rotate(q: Sequence[float], v: Sequence[float]) -> Tuple[float, float, float]:
    """Return the vector v turned by the unit quaternion q (x, y, z, w): v + 2w (u × v) + 2 u × (u × v)."""
    x, y, z, w = q
    vx, vy, vz = v
    tx, ty, tz = 2.0 * (y * vz - z * vy), 2.0 * (z * vx - x * vz), 2.0 * (x * vy - y * vx)
    return (vx + w * tx + y * tz - z * ty, vy + w * ty + z * tx - x * tz, vz + w * tz + x * ty - y * tx)


def _quat_from_matrix(m: np.ndarray) -> List[float]:
    """Quaternion (x, y, z, w) of a rotation matrix."""
    trace = m[0, 0] + m[1, 1] + m[2, 2]
    if trace > 0:
        s = 0.5 / math.sqrt(trace + 1.0)
        w, x = 0.25 / s, (m[2, 1] - m[1, 2]) * s
        y, z = (m[0, 2] - m[2, 0]) * s, (m[1, 0] - m[0, 1]) * s
    elif m[0, 0] > m[1, 1] and m[0, 0] > m[2, 2]:
        s = 2.0 * math.sqrt(1.0 + m[0, 0] - m[1, 1] - m[2, 2])
        w, x = (m[2, 1] - m[1, 2]) / s, 0.25 * s
        y, z = (m[0, 1] + m[1, 0]) / s, (m[0, 2] + m[2, 0]) / s
    elif m[1, 1] > m[2, 2]:
        s = 2.0 * math.sqrt(1.0 + m[1, 1] - m[0, 0] - m[2, 2])
        w, x = (m[0, 2] - m[2, 0]) / s, (m[0, 1] + m[1, 0]) / s
        y, z = 0.25 * s, (m[1, 2] + m[2, 1]) / s
    else:
        s = 2.0 * math.sqrt(1.0 + m[2, 2] - m[0, 0] - m[1, 1])
        w, x = (m[1, 0] - m[0, 1]) / s, (m[0, 2] + m[2, 0]) / s
        y, z = (m[1, 2] + m[2, 1]) / s, 0.25 * s
    return [x, y, z, w]
