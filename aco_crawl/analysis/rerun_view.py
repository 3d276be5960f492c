"""A run's bag in Rerun: board, path, robot, trunk and trail, pheromone, loads, CPG and steering on its timeline.

:func:`write_rrd` reads a bag (:func:`aco_crawl.bag.read_bag`) and writes a
Rerun recording (``.rrd``); :class:`RerunServer` serves one with the ``rerun``
executable of the rerun-sdk wheel, its web viewer and its gRPC server on
127.0.0.1 only (the SDK's own serve functions listen on every interface).

What each topic becomes (``ns`` is the topic's namespace, empty for one robot;
the entity paths of a namespaced set are ``world/<ns>/...``, ``plots/<ns>/...``):

=====================================  ==============================================================
``map`` (nav_msgs/OccupancyGrid)       ``world/board/{floor,walls,obstacles}``: boxes
                                       (:func:`aco_crawl.scene.board_boxes`), again when /map changes
``planned_path`` (nav_msgs/Path)       ``world/planned_path``: a line strip, replaced by each plan
``odom`` (nav_msgs/Odometry)           ``world/trunk``: the trunk's transform (a box and its axes);
                                       ``world/trail``: its trail (:class:`aco_crawl.scene.Trail`)
``load/<limb>`` (WrenchStamped)        ``plots/load/<limb>``: the normal force (N)
``cpg_state`` (Float64MultiArray)      ``plots/cpg/<LA|RA|LL|RL>``: each rhythmic unit's output x (rad)
``steering_state`` (std_msgs/String)   ``log/steering``: a text log line when the state changes
``tf``, ``tf_static`` (TFMessage)      ``world/tf/<parent>/.../<child>``: a transform per frame,
                                       ``map`` being ``world`` (REP 105)
``robot_markers`` (MarkerArray)        ``world/robot/link_<id>``: each link's mesh (its STL from
                                       icub-models, logged once) at the marker's pose
``robot_description`` (String)         each URDF visual (mesh or box) under its link's tf frame,
                                       ``world/tf/.../<link>/visual_<k>``, once that frame comes:
                                       the robot of a bag whose links came as /tf (scene_publisher's
                                       ``links`` tf), which the transforms then move
``pheromone`` (nav_msgs/OccupancyGrid) ``world/pheromone``: a flat tile on every cell the colony
                                       marked (value >= :data:`PHEROMONE_SHOWN`), yellow to red
=====================================  ==============================================================

Time: the timeline ``sim_time`` is each message's bag time (the recorder's
clock: simulated under ``use_sim_time``), as a duration from zero; a bag
stamped with wall time (after 1973) gets a timestamp timeline instead.
"""
from __future__ import annotations

import contextlib
import os
import re
import signal
import socket
import subprocess
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Dict, List, Optional, Tuple, Union

import numpy as np

from aco_crawl import scene
from aco_crawl.analysis.marker_render import CUBE, MESH_RESOURCE
from aco_crawl.bag import bag_info, read_bag

#: The recording's application id and its timeline.
APPLICATION_ID = 'aco_crawl'
TIMELINE = 'sim_time'
#: Bag times above this (ns; 1973) are wall-clock stamps, logged as timestamps.
WALL_CLOCK_NS = 100_000_000 * 1_000_000_000

#: The limbs of /cpg_state's cells, in its order (nodes.cpg_gait's layout).
CPG_CELLS = ('LA', 'RA', 'LL', 'RL')
#: Trunk drawn at its odometry pose: a box of the iCub's trunk size (m, full extents, base_link axes).
TRUNK_SIZE = (0.30, 0.20, 0.10)
TRUNK_COLOUR = (0.2, 0.45, 0.85, 1.0)
PATH_COLOUR = (0.1, 0.8, 0.3, 1.0)
TRAIL_COLOUR = (0.95, 0.8, 0.1, 1.0)
#: Height of the planned path's line over the floor (m).
PATH_HEIGHT = 0.02
#: The trail keeps a point every so many metres.
TRAIL_SPACING = 0.03

_LOAD = re.compile(r'^(.*)/load/([^/]+)$')
_NAMES = ('map', 'planned_path', 'odom', 'cpg_state', 'steering_state', 'tf', 'tf_static', 'robot_markers',
          'robot_description', 'pheromone')
#: Pheromone values (0-100) drawn: the cells the colony marked; its tiles' height over the floor (m).
PHEROMONE_SHOWN = 10
PHEROMONE_HEIGHT = 0.004


def split_topic(topic: str) -> Tuple[str, str]:
    """Return (namespace, name) of a topic this view draws (``/r1/load/l_hand`` → ``('r1', 'load/l_hand')``).

    The name is '' for a topic it does not draw.
    """
    match = _LOAD.match(topic)
    if match:
        return match.group(1).strip('/'), f'load/{match.group(2)}'
    head, _, name = topic.rpartition('/')
    if name in _NAMES:
        return head.strip('/'), name
    return head.strip('/'), ''


def _under(root: str, ns: str, path: str) -> str:
    return '/'.join(part for part in (root, ns, path) if part)


def _rgba(colour) -> List[int]:
    return [int(round(255 * c)) for c in colour]


@dataclass
class ViewSummary:
    """What :func:`write_rrd` logged: messages drawn per topic, topics of the bag it does not draw, skipped messages."""

    path: Path
    drawn: Dict[str, int] = field(default_factory=dict)
    not_drawn: List[str] = field(default_factory=list)
    skipped: List[str] = field(default_factory=list)        # one line per message it could not draw
    duration_s: float = 0.0


class _Logger:
    """Log a bag's messages to a RecordingStream, one handler per kind of topic."""

    def __init__(self, rec):
        import rerun as rr
        self.rr, self.rec = rr, rec
        self.trails: Dict[str, scene.Trail] = {}
        self.steering: Dict[str, str] = {}
        self.frames: Dict[Tuple[str, str], str] = {}           # (ns, frame) -> entity path
        self.parents: Dict[Tuple[str, str], str] = {}          # (ns, frame) -> its parent frame (the whole bag's)
        self.visuals: Dict[Tuple[str, str], List[scene.Visual]] = {}   # (ns, link) -> visuals not drawn yet
        self.static_done: set = set()
        rec.log('world', rr.ViewCoordinates.RIGHT_HAND_Z_UP, static=True)

    def handle(self, ns: str, name: str, msg) -> None:
        if name.startswith('load/'):
            self.load(ns, name[5:], msg)
        else:
            getattr(self, name)(ns, msg)

    def map(self, ns: str, msg) -> None:
        from aco_crawl.msgs.conversions import msg_to_grid
        grid = msg_to_grid(msg)
        for kind, boxes in ((scene.FLOOR, scene.floor_boxes(grid)), (scene.WALLS, scene.wall_boxes(grid)),
                            (scene.OBSTACLES, scene.obstacle_boxes(grid))):
            self.rec.log(_under('world', ns, f'board/{kind}'), self._boxes(boxes))

    def _boxes(self, boxes):
        rr = self.rr
        if not boxes:
            return rr.Boxes3D(centers=np.zeros((0, 3)), half_sizes=np.zeros((0, 3)))
        return rr.Boxes3D(centers=[b.centre for b in boxes], half_sizes=[b.half_size for b in boxes],
                          quaternions=[b.quaternion for b in boxes], colors=[_rgba(b.colour) for b in boxes],
                          fill_mode=rr.components.FillMode.Solid)

    def planned_path(self, ns: str, msg) -> None:
        points = [(p.pose.position.x, p.pose.position.y, PATH_HEIGHT) for p in msg.poses]
        self.rec.log(_under('world', ns, 'planned_path'),
                     self.rr.LineStrips3D([points] if points else [], radii=0.02, colors=_rgba(PATH_COLOUR)))

    def odom(self, ns: str, msg) -> None:
        rr, pose = self.rr, msg.pose.pose
        p, q = pose.position, pose.orientation
        trunk = _under('world', ns, 'trunk')
        if trunk not in self.static_done:
            self.static_done.add(trunk)
            self.rec.log(trunk, rr.TransformAxes3D(0.25), static=True)
            self.rec.log(f'{trunk}/body', rr.Boxes3D(half_sizes=[[v / 2 for v in TRUNK_SIZE]],
                                                     colors=[_rgba(TRUNK_COLOUR)],
                                                     fill_mode=rr.components.FillMode.Solid), static=True)
        self.rec.log(trunk, rr.Transform3D(translation=[p.x, p.y, p.z], quaternion=[q.x, q.y, q.z, q.w]))
        trail = self.trails.setdefault(ns, scene.Trail(spacing=TRAIL_SPACING))
        if trail.add(p.x, p.y, p.z):
            self.rec.log(_under('world', ns, 'trail'),
                         rr.LineStrips3D([trail.points], radii=0.01, colors=_rgba(TRAIL_COLOUR)))

    def load(self, ns: str, limb: str, msg) -> None:
        self.rec.log(_under('plots', ns, f'load/{limb}'), self.rr.Scalars(float(msg.wrench.force.z)))

    def cpg_state(self, ns: str, msg) -> None:
        data = np.asarray(msg.data, dtype=float)
        dims = list(msg.layout.dim)
        fields = (dims[1].label.partition(':')[2].split(',') if len(dims) == 2 else [])
        if 'x' not in fields or data.size != len(CPG_CELLS) * len(fields):
            raise ValueError(f'/cpg_state has {data.size} values in an unknown layout')
        x = data.reshape(len(CPG_CELLS), len(fields))[:, fields.index('x')]
        for cell, value in zip(CPG_CELLS, x):
            self.rec.log(_under('plots', ns, f'cpg/{cell}'), self.rr.Scalars(float(value)))

    def steering_state(self, ns: str, msg) -> None:
        if self.steering.get(ns) != msg.data:
            self.steering[ns] = msg.data
            self.rec.log(_under('log', ns, 'steering'), self.rr.TextLog(msg.data, level='INFO'))

    def tf(self, ns: str, msg, static: bool = False) -> None:
        for t in msg.transforms:
            entity = self._frame(ns, t.child_frame_id, t.header.frame_id)
            tr, q = t.transform.translation, t.transform.rotation
            self.rec.log(entity, self.rr.Transform3D(translation=[tr.x, tr.y, tr.z],
                                                     quaternion=[q.x, q.y, q.z, q.w]), static=static)
            if entity not in self.static_done:
                self.static_done.add(entity)
                self.rec.log(entity, self.rr.TransformAxes3D(0.05), static=True)
                self._draw_visuals(ns, t.child_frame_id.strip('/'), entity)

    def robot_description(self, ns: str, msg) -> None:
        """Keep the URDF's visuals; each is drawn under its link's tf frame, now or once that frame comes."""
        model = scene.RobotModel(msg.data)
        self.visuals = {key: v for key, v in self.visuals.items() if key[0] != ns}
        for visual in model.visuals:
            self.visuals.setdefault((ns, visual.link), []).append(visual)
        for (frame_ns, frame), entity in list(self.frames.items()):
            if frame_ns == ns:
                self._draw_visuals(ns, frame, entity)

    def _draw_visuals(self, ns: str, link: str, entity: str) -> None:
        """Log ``link``'s visuals (static) under its frame's entity: each at its URDF origin in the link."""
        rr = self.rr
        for k, visual in enumerate(self.visuals.pop((ns, link), [])):
            path = f'{entity}/visual_{k}'
            position, quaternion = scene.pose_of(visual.origin)
            colour = _rgba(visual.colour)
            if visual.mesh:
                self.rec.log(path, rr.Transform3D(translation=position, quaternion=quaternion,
                                                  scale=[float(v) for v in visual.scale]), static=True)
                self.rec.log(path, rr.Asset3D(path=scene.resolve_package_uri(visual.mesh), albedo_factor=colour),
                             static=True)
            else:
                self.rec.log(path, rr.Transform3D(translation=position, quaternion=quaternion), static=True)
                self.rec.log(path, rr.Boxes3D(half_sizes=[[v / 2 for v in visual.size]], colors=[colour],
                                              fill_mode=rr.components.FillMode.Solid), static=True)

    def tf_static(self, ns: str, msg) -> None:
        self.tf(ns, msg, static=True)

    def robot_markers(self, ns: str, msg) -> None:
        """Draw each link's visual at its marker's pose; its mesh (or box) logged once, with the marker's scale."""
        rr = self.rr
        for m in msg.markers:
            if m.ns != 'robot' or m.type not in (MESH_RESOURCE, CUBE):
                continue                              # the trail marker: world/trail draws /odom's
            link = _under('world', ns, f'robot/link_{m.id}')
            if link not in self.static_done:
                self.static_done.add(link)
                c = m.color
                colour = _rgba((c.r, c.g, c.b, c.a or 1.0))
                if m.type == MESH_RESOURCE:
                    self.rec.log(f'{link}/mesh', rr.Transform3D(scale=[m.scale.x, m.scale.y, m.scale.z]),
                                 static=True)
                    self.rec.log(f'{link}/mesh', rr.Asset3D(path=scene.resolve_package_uri(m.mesh_resource),
                                                            albedo_factor=colour), static=True)
                else:
                    self.rec.log(f'{link}/mesh', rr.Boxes3D(half_sizes=[[m.scale.x / 2, m.scale.y / 2,
                                                                         m.scale.z / 2]], colors=[colour],
                                                            fill_mode=rr.components.FillMode.Solid), static=True)
            p, q = m.pose.position, m.pose.orientation
            self.rec.log(link, rr.Transform3D(translation=[p.x, p.y, p.z], quaternion=[q.x, q.y, q.z, q.w]))

    def pheromone(self, ns: str, msg) -> None:
        """Draw the colony's pheromone as flat tiles over the floor, yellow (little) to red (the most)."""
        info = msg.info
        values = np.asarray(msg.data, dtype=np.int16).reshape(info.height, info.width)
        ys, xs = np.nonzero(values >= PHEROMONE_SHOWN)
        res, ox, oy = info.resolution, info.origin.position.x, info.origin.position.y
        share = values[ys, xs] / 100.0
        centres = np.stack([ox + (xs + 0.5) * res, oy + (ys + 0.5) * res, np.full(len(xs), PHEROMONE_HEIGHT)], 1)
        colours = np.stack([np.full(len(xs), 255), 230 * (1 - share) + 20, 40 * (1 - share),
                            np.full(len(xs), 170)], 1).astype(np.uint8)
        self.rec.log(_under('world', ns, 'pheromone'), self.rr.Boxes3D(
            centers=centres.reshape(-1, 3), half_sizes=np.tile([0.45 * res, 0.45 * res, 0.001], (len(xs), 1)),
            colors=colours.reshape(-1, 4), fill_mode=self.rr.components.FillMode.Solid))

    def know_tree(self, ns: str, msg) -> None:
        """Take the parents of a /tf or /tf_static message's frames (the first parent each frame has).

        :func:`_log_all` gives it every transform of the bag first, so a frame's entity
        path is its whole chain up to ``map`` even where a /tf names a child before the
        /tf_static that holds its parent's parent (the fixed joints) has come.
        """
        for t in msg.transforms:
            self.parents.setdefault((ns, t.child_frame_id.strip('/')), t.header.frame_id.strip('/'))

    def _frame(self, ns: str, child: str, parent: str) -> str:
        """Entity path of frame ``child`` under its parent's (the bag's tree, else ``parent``), fixed at first sight."""
        key = (ns, child.strip('/'))
        if key not in self.frames:
            self.parents.setdefault(key, parent.strip('/'))
            self.frames[key] = self._frame_path(ns, key[1])
        return self.frames[key]

    def _frame_path(self, ns: str, frame: str, seen: Tuple[str, ...] = ()) -> str:
        if frame in ('', 'map'):
            return _under('world', ns, 'tf')
        if (ns, frame) in self.frames:
            return self.frames[(ns, frame)]
        parent = self.parents.get((ns, frame))
        if parent is None or parent in seen:      # a root of its own (or a loop, cut): under the map
            return f'{_under("world", ns, "tf")}/{_safe(frame)}'
        return f'{self._frame_path(ns, parent, seen + (frame,))}/{_safe(frame)}'


def _safe(frame: str) -> str:
    """Return a frame id as one entity path part (a '/' in a frame id is not a level)."""
    return re.sub(r'[^A-Za-z0-9_\-.]', '_', frame) or '_'


def blueprint(namespaces=('',)):
    """Return the viewer's layout: the 3D scene beside the loads, the CPG outputs and the steering log.

    ``namespaces``: the robot sets of the bag ('' for one without a namespace).
    """
    import rerun.blueprint as rrb

    def under(root, path):
        return [f'+ /{_under(root, ns, path)}/**' for ns in namespaces]
    return rrb.Blueprint(
        rrb.Horizontal(
            rrb.Spatial3DView(name='crossing', origin='/world'),
            rrb.Vertical(rrb.TimeSeriesView(name='loads (N)', origin='/plots', contents=under('plots', 'load')),
                         rrb.TimeSeriesView(name='CPG rhythmic outputs x (rad)', origin='/plots',
                                            contents=under('plots', 'cpg')),
                         rrb.TextLogView(name='steering', origin='/log')),
            column_shares=[3, 2]),
        collapse_panels=True)


def no_analytics_env(env=None) -> Dict[str, str]:
    """Return ``env`` (default: this process's environment) with Rerun's usage analytics off.

    Rerun's viewer and SDK send anonymous usage events to its servers unless
    opted out; they stay off where ``CI`` is set (re_analytics, 0.46), unless
    ``FORCE_RERUN_ANALYTICS`` forces them. Nothing of a view leaves the machine.
    """
    env = dict(os.environ if env is None else env)
    env['CI'] = env.get('CI') or '1'
    env.pop('FORCE_RERUN_ANALYTICS', None)
    return env


def _log_all(rec, messages, summary: ViewSummary) -> None:
    logger = _Logger(rec)
    wall = bool(messages) and messages[0].timestamp_ns > WALL_CLOCK_NS
    for m in messages:                           # the tf tree first: each frame's entity path is its chain
        ns, name = split_topic(m.topic)
        if name in ('tf', 'tf_static') and not isinstance(m.message, bytes):
            with contextlib.suppress(AttributeError):
                logger.know_tree(ns, m.message)
    for m in messages:
        ns, name = split_topic(m.topic)
        if isinstance(m.message, bytes):         # a type without a Jazzy definition
            summary.skipped.append(f'{m.topic}: no definition of {m.msgtype}')
            continue
        if wall:
            rec.set_time(TIMELINE, timestamp=m.timestamp_ns * 1e-9)
        else:
            rec.set_time(TIMELINE, duration=m.timestamp_ns * 1e-9)
        try:
            logger.handle(ns, name, m.message)
        except (ValueError, AttributeError, IndexError) as error:   # a message it cannot draw: the others still
            summary.skipped.append(f'{m.topic} at {m.timestamp_ns * 1e-9:.3f} s: {error}')
            continue
        summary.drawn[m.topic] = summary.drawn.get(m.topic, 0) + 1


def write_rrd(bag: Union[str, Path], rrd: Union[str, Path]) -> ViewSummary:
    """Read ``bag`` and write its scene to the Rerun recording ``rrd``; BagError for a bag that cannot be read.

    Turns Rerun's usage analytics off in this process (:func:`no_analytics_env`) before it loads rerun.
    """
    os.environ.update(no_analytics_env())
    os.environ.pop('FORCE_RERUN_ANALYTICS', None)
    import rerun as rr
    rrd = Path(rrd)
    summary = ViewSummary(rrd)
    topics = bag_info(bag)['topics']
    wanted = sorted(t for t in topics if split_topic(t)[1])
    summary.not_drawn = sorted(set(topics) - set(wanted))
    messages = list(read_bag(bag, wanted)) if wanted else []    # all read first: a bad bag makes no file
    rec = rr.RecordingStream(APPLICATION_ID, recording_id=f'{APPLICATION_ID}:{Path(bag).resolve()}')
    tmp = rrd.with_name(f'.{rrd.name}.{os.getpid()}.tmp')
    namespaces = sorted({split_topic(m.topic)[0] for m in messages}) or ['']
    try:
        rec.save(tmp, default_blueprint=blueprint(namespaces))
        _log_all(rec, messages, summary)
        rec.flush()
        rec.disconnect()
        os.replace(tmp, rrd)
    finally:
        tmp.unlink(missing_ok=True)
    summary.duration_s = (messages[-1].timestamp_ns - messages[0].timestamp_ns) * 1e-9 if messages else 0.0
    return summary


# --- serving ------------------------------------------------------------------------
def rerun_executable() -> Path:
    """Return the ``rerun`` viewer binary of the rerun-sdk wheel (rerun_cli's; the console script wraps it)."""
    import rerun_cli
    return Path(rerun_cli.__file__).parent / 'rerun'


def free_port(host: str = '127.0.0.1') -> int:
    """Return a TCP port free on ``host`` now (the kernel's choice)."""
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as s:
        s.bind((host, 0))
        return s.getsockname()[1]


def _listening(host: str, port: int) -> bool:
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as s:
        s.settimeout(0.5)
        return s.connect_ex((host, port)) == 0


class ServeError(Exception):
    """The viewer server did not start; the message is one line."""


class RerunServer:
    """``rerun --bind HOST --serve-web --web-viewer-port W --port G FILE``, in a process group of its own.

    :meth:`start` returns once both ports accept connections (or raises
    ServeError with the end of the server's log); :meth:`stop` ends it
    (SIGINT, then SIGKILL after ``timeout``). Also a context manager.
    """

    def __init__(self, rrd: Union[str, Path], web_port: int = 0, grpc_port: int = 0, host: str = '127.0.0.1',
                 log: Optional[Union[str, Path]] = None):
        self.rrd, self.host = Path(rrd), host
        self.web_port = web_port or free_port(host)
        self.grpc_port = grpc_port or free_port(host)
        self.log = Path(log) if log else self.rrd.with_name(self.rrd.stem + '.serve.log')
        self.process: Optional[subprocess.Popen] = None

    @property
    def url(self) -> str:
        """Return the web viewer's address, opening the served recording."""
        proxy = f'rerun+http://{self.host}:{self.grpc_port}/proxy'
        return f'http://{self.host}:{self.web_port}/?url={proxy}'

    def command(self) -> List[str]:
        return [str(rerun_executable()), '--bind', self.host, '--serve-web', '--web-viewer-port',
                str(self.web_port), '--port', str(self.grpc_port), str(self.rrd)]

    def start(self, timeout: float = 30.0) -> 'RerunServer':
        with open(self.log, 'wb') as out:
            self.process = subprocess.Popen(self.command(), stdin=subprocess.DEVNULL, stdout=out,
                                            stderr=subprocess.STDOUT, start_new_session=True,
                                            env=no_analytics_env())
        deadline = time.monotonic() + timeout
        while not (_listening(self.host, self.web_port) and _listening(self.host, self.grpc_port)):
            if self.process.poll() is not None or time.monotonic() > deadline:
                self.stop()
                tail = self.log.read_text(errors='replace').strip().splitlines()[-1:] or ['(no output)']
                raise ServeError(f'rerun did not serve {self.rrd} on {self.host}:{self.web_port}: {tail[0]}')
            time.sleep(0.1)
        return self

    def wait(self) -> int:
        """Wait until the server ends; return its exit status."""
        return self.process.wait()

    def stop(self, timeout: float = 5.0) -> None:
        """Stop the server and wait for it; stopping again does nothing."""
        if self.process is None or self.process.poll() is not None:
            return
        for sig, wait_s in ((signal.SIGINT, timeout), (signal.SIGKILL, timeout)):
            try:
                os.killpg(self.process.pid, sig)
            except ProcessLookupError:
                break
            try:
                self.process.wait(wait_s)
                break
            except subprocess.TimeoutExpired:
                continue

    def __enter__(self) -> 'RerunServer':
        return self.start()

    def __exit__(self, *exc) -> None:
        self.stop()
