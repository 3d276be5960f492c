"""aco-crawl view: a bag as a Rerun recording, served on 127.0.0.1 and drawn by a real browser (headless Chromium).

The bag is written here with aco_crawl.bag.BagWriter from rclpy messages (the run's
tf2_msgs/TFMessage serialised by rosbags' typestore, the tf route's by rclpy: tf2_msgs is
a ROS 2 install's or the one make venv builds). The browser test opens the served viewer in Debian's chromium
(``apt-get install chromium``; .ci/run installs it) over the DevTools protocol
on a pipe (``--remote-debugging-pipe``: no websocket client, no debugging port),
with every host name but 127.0.0.1 unresolvable, and reads the screenshot's pixels.
"""
import base64
import fcntl
import io
import json
import os
import re
import select
import shutil
import signal
import subprocess
import sys
import tempfile
import time
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
from builtin_interfaces.msg import Time
from geometry_msgs.msg import WrenchStamped
from nav_msgs.msg import Odometry
from rclpy.serialization import serialize_message
from std_msgs.msg import String

from aco_crawl import cli, scene
from aco_crawl.analysis import rerun_view
from aco_crawl.bag import BagWriter, read_bag, typestore
from aco_crawl.msgs.conversions import grid_to_msg, path_to_msg
from aco_crawl.planning.grid import MoveRules, parse_text_map

CHROMIUM = Path('/usr/bin/chromium')
BOARD = parse_text_map("""
......
.##..#
....#.
#.....
""")
RESOLUTION = 0.5
LIMBS = ('l_hand', 'r_hand', 'l_knee', 'r_knee')
SECOND = 1_000_000_000
#: Bounds (s): the viewer's first frame with the scene (about 30 s here; 2 shared cores), a DevTools answer.
VIEWER_TIMEOUT_S = 150.0
CDP_TIMEOUT_S = 60.0


def _grid_msg(grid):
    return grid_to_msg(replace(grid, resolution=RESOLUTION), Time())


def _path_msg(cells):
    return path_to_msg(replace(BOARD, resolution=RESOLUTION), cells, Time())


def _tf_bytes(t_s, x):
    """Return a CDR tf2_msgs/TFMessage: map -> odom (identity), odom -> base_link at x."""
    store = typestore()
    types = store.types
    Time, Header = types['builtin_interfaces/msg/Time'], types['std_msgs/msg/Header']
    Vector3, Quaternion = types['geometry_msgs/msg/Vector3'], types['geometry_msgs/msg/Quaternion']
    Transform, Stamped = types['geometry_msgs/msg/Transform'], types['geometry_msgs/msg/TransformStamped']
    stamp = Time(sec=int(t_s), nanosec=int((t_s % 1) * 1e9))

    def transform(parent, child, tx):
        return Stamped(header=Header(stamp=stamp, frame_id=parent), child_frame_id=child,
                       transform=Transform(translation=Vector3(x=tx, y=0.0, z=0.0),
                                           rotation=Quaternion(x=0.0, y=0.0, z=0.0, w=1.0)))
    msg = types['tf2_msgs/msg/TFMessage'](transforms=[transform('map', 'odom', 0.0),
                                                      transform('odom', 'base_link', x)])
    return bytes(store.serialize_cdr(msg, 'tf2_msgs/msg/TFMessage'))


PATH_CELLS = [(1, 0), (2, 0), (3, 0), (3, 1), (3, 2), (4, 3), (5, 3)]
NEW_OBSTACLE = (5, 0)


def write_run_bag(path):
    """Write a 4 s crossing's bag: two /map (an obstacle added at 2 s), two plans, 10 Hz odometry and loads."""
    with BagWriter(path) as bag:
        for topic, msgtype in (('/map', 'nav_msgs/msg/OccupancyGrid'), ('/planned_path', 'nav_msgs/msg/Path'),
                               ('/odom', 'nav_msgs/msg/Odometry'), ('/steering_state', 'std_msgs/msg/String'),
                               ('/tf', 'tf2_msgs/msg/TFMessage'), ('/cmd_vel', 'geometry_msgs/msg/Twist'),
                               *((f'/load/{limb}', 'geometry_msgs/msg/WrenchStamped') for limb in LIMBS)):
            bag.add_topic(topic, msgtype)
        bag.write('/map', 0, serialize_message(_grid_msg(BOARD)))
        bag.write('/steering_state', 0, serialize_message(String(data='PLANNING')))
        bag.write('/planned_path', SECOND // 10, serialize_message(_path_msg(PATH_CELLS)))
        for i in range(40):
            t = i * SECOND // 10
            x = 0.75 + 0.02 * i
            odom = Odometry()
            odom.header.frame_id, odom.child_frame_id = 'map', 'base_link'
            odom.pose.pose.position.x, odom.pose.pose.position.y, odom.pose.pose.position.z = x, 0.25 + 0.005 * i, 0.3
            odom.pose.pose.orientation.w = 1.0
            bag.write('/odom', t, serialize_message(odom))
            bag.write('/tf', t, _tf_bytes(t / SECOND, x))
            for k, limb in enumerate(LIMBS):
                load = WrenchStamped()
                load.header.frame_id = limb
                load.wrench.force.z = 80.0 + 60.0 * np.sin(0.7 * i + k)
                bag.write(f'/load/{limb}', t, serialize_message(load))
            state = 'FOLLOWING' if i < 20 else 'REPLANNING' if i < 22 else 'FOLLOWING'
            bag.write('/steering_state', t + 1, serialize_message(String(data=state)))
        changed = BOARD.with_occupied([NEW_OBSTACLE])
        bag.write('/map', 2 * SECOND, serialize_message(_grid_msg(changed)))
        bag.write('/planned_path', 2 * SECOND + SECOND // 10, serialize_message(_path_msg(PATH_CELLS[3:])))
    return path


def test_the_bags_paths_are_legal_on_its_boards():
    changed = BOARD.with_occupied([NEW_OBSTACLE])
    assert MoveRules().path_problem(BOARD, PATH_CELLS) is None
    assert MoveRules().path_problem(changed, PATH_CELLS[3:]) is None and not BOARD.occupied[NEW_OBSTACLE[::-1]]


@pytest.fixture(scope='module')
def run_bag(tmp_path_factory):
    return write_run_bag(tmp_path_factory.mktemp('run') / 'bag')


# --- what is logged (a stand-in for the recording stream: no file, no viewer) ---------------
class Recorder:
    """Collect a RecordingStream's calls: (time, entity, archetype, static)."""

    def __init__(self):
        self.time, self.calls = None, []

    def set_time(self, timeline, duration=None, timestamp=None):
        self.time = duration if duration is not None else timestamp

    def log(self, entity, archetype, static=False):
        self.calls.append((None if static else self.time, entity, archetype, static))

    def at(self, entity):
        return [(t, a) for t, e, a, s in self.calls if e == entity and not s]


@pytest.fixture(scope='module')
def logged(run_bag):
    rec = Recorder()
    summary = rerun_view.ViewSummary(Path('x.rrd'))
    rerun_view._log_all(rec, list(read_bag(run_bag, ['/map', '/planned_path', '/odom', '/steering_state', '/tf',
                                                     *(f'/load/{limb}' for limb in LIMBS)])), summary)
    return rec, summary


def _values(batch):
    return batch.as_arrow_array().to_pylist()


def test_the_board_is_drawn_again_when_the_map_changes(logged):
    rec, _ = logged
    obstacles = rec.at('world/board/obstacles')
    assert [t for t, _ in obstacles] == [0.0, 2.0]
    first, second = (_values(a.centers) for _, a in obstacles)
    assert len(first) == len(BOARD.obstacles()) and len(second) == len(first) + 1
    centre = ((NEW_OBSTACLE[0] + 0.5) * RESOLUTION, (NEW_OBSTACLE[1] + 0.5) * RESOLUTION, scene.BOX_HEIGHT / 2)
    assert centre not in [tuple(c) for c in first] and any(np.allclose(c, centre) for c in second)
    assert len(_values(rec.at('world/board/floor')[0][1].centers)) == BOARD.width * BOARD.height
    assert len(_values(rec.at('world/board/walls')[0][1].centers)) == 4


def test_each_plan_replaces_the_path_line(logged):
    rec, _ = logged
    paths = rec.at('world/planned_path')
    assert [t for t, _ in paths] == pytest.approx([0.1, 2.1])
    (strip,) = _values(paths[1][1].strips)
    assert [tuple(round(v / RESOLUTION - 0.5) for v in p[:2]) for p in strip] == PATH_CELLS[3:]


def test_the_trunk_follows_odometry_and_leaves_a_trail(logged):
    rec, _ = logged
    trunk = rec.at('world/trunk')
    assert len(trunk) == 40
    assert _values(trunk[-1][1].translation) == [pytest.approx([0.75 + 0.02 * 39, 0.25 + 0.005 * 39, 0.3])]
    (points,) = _values(rec.at('world/trail')[-1][1].strips)
    assert len(points) > 10 and points[0] == pytest.approx([0.75, 0.25, 0.3])


def test_loads_are_plotted_per_limb_and_steering_logs_each_change(logged):
    rec, summary = logged
    for limb in LIMBS:
        assert len(rec.at(f'plots/load/{limb}')) == 40
    steering = rec.at('log/steering')
    assert [_values(a.text)[0] for _, a in steering] == ['PLANNING', 'FOLLOWING', 'REPLANNING', 'FOLLOWING']
    assert [t for t, _ in steering] == pytest.approx([0.0, 1e-9, 2.0 + 1e-9, 2.2 + 1e-9], abs=1e-12)
    assert summary.skipped == []


def test_tf_frames_nest_as_the_tree_under_the_map(logged):
    rec, _ = logged
    assert len(rec.at('world/tf/odom')) == 40
    base = rec.at('world/tf/odom/base_link')
    assert _values(base[-1][1].translation) == [pytest.approx([0.75 + 0.02 * 39, 0, 0])]


def test_the_robots_link_markers_become_its_meshes_at_their_poses_and_the_pheromone_tiles(tmp_path):
    from aco_crawl.msgs import scene as scene_msgs
    model = scene.robot_model()
    markers = scene_msgs.RobotMarkers(model)
    bag = tmp_path / 'bag'
    tau = np.full(BOARD.width * BOARD.height, 0.5)                  # 5 % of the largest: not drawn
    tau[:3] = 10.0                                                    # three cells the ants marked
    with BagWriter(bag) as writer:
        writer.add_topic('/robot_markers', 'visualization_msgs/msg/MarkerArray')
        writer.add_topic('/pheromone', 'nav_msgs/msg/OccupancyGrid')
        writer.write('/pheromone', 0, serialize_message(scene_msgs.pheromone_to_msg(BOARD, tau, Time())))
        for k in range(2):
            frames = model.link_matrices(scene.matrix_of((1.0 + k, 0.5, 0.35), (0, 0, 0, 1)), {})
            writer.write('/robot_markers', (k + 1) * 10**9, serialize_message(
                markers.update(frames, Time(sec=k), 'map', trail=[(0, 0, 0), (1, 0, 0)])))
    rec = Recorder()
    summary = rerun_view.ViewSummary(Path('x.rrd'))
    rerun_view._log_all(rec, list(read_bag(bag)), summary)
    assert summary.skipped == [] and summary.drawn == {'/robot_markers': 2, '/pheromone': 1}
    links = sorted({e for _, e, _, s in rec.calls if e.startswith('world/robot/') and not s})
    assert len(links) == len(model.visuals)                           # the trail marker is not a link
    meshes = [a for _, e, a, s in rec.calls if s and e.endswith('/mesh') and type(a).__name__ == 'Asset3D']
    assert len(meshes) == sum(1 for v in model.visuals if v.mesh)     # each mesh logged once
    root = next(v for v in model.visuals if v.link == scene.ROOT_LINK)
    poses = [pose for visual, pose in model.visual_poses(model.link_matrices(
        scene.matrix_of((2.0, 0.5, 0.35), (0, 0, 0, 1)), {})) if visual is root]
    entity = f'world/robot/link_{model.visuals.index(root)}'
    assert _values(rec.at(entity)[-1][1].translation) == [pytest.approx(poses[0][0])]
    (tiles,) = [a for _, a in rec.at('world/pheromone')]
    free_marked = sum(1 for i in range(3) if not BOARD.occupied[0, i])
    assert len(_values(tiles.centers)) == free_marked


def test_with_tf_the_urdfs_visuals_hang_under_their_links_frames(tmp_path):
    # a bag of scene_publisher's links tf: /robot_description, /tf_static once, /tf (rclpy's TFMessage)
    from tf2_msgs.msg import TFMessage
    from aco_crawl.msgs import scene as scene_msgs
    model = scene.robot_model()
    bag = tmp_path / 'bag'
    with BagWriter(bag) as writer:
        writer.add_topic('/robot_description', 'std_msgs/msg/String')
        writer.add_topic('/tf', 'tf2_msgs/msg/TFMessage')
        writer.add_topic('/tf_static', 'tf2_msgs/msg/TFMessage')
        writer.write('/robot_description', 0, serialize_message(String(data=scene.robot_description())))
        for k in range(2):
            base = scene.matrix_of((1.0 + k, 0.5, 0.35), (0, 0, 0, 1))
            moving, static = scene_msgs.link_transforms(model, 'map', base, {'r_knee': -1.0}, Time(sec=k))
            writer.write('/tf', (k + 1) * SECOND, serialize_message(TFMessage(transforms=moving)))
            if k == 0:          # after the first /tf, as in a crossing's bag: the fixed joints' parents come late
                writer.write('/tf_static', SECOND, serialize_message(TFMessage(transforms=static)))
    rec = Recorder()
    summary = rerun_view.ViewSummary(Path('x.rrd'))
    rerun_view._log_all(rec, list(read_bag(bag)), summary)
    assert summary.skipped == [] and summary.drawn == {'/robot_description': 1, '/tf_static': 1, '/tf': 2}
    drawn = [(e, type(a).__name__) for _, e, a, st in rec.calls if st and '/visual_' in e
             and type(a).__name__ in ('Asset3D', 'Boxes3D')]
    assert len(drawn) == len(model.visuals)                           # every visual once
    assert all(e.startswith(f'world/tf/odom/base_link/{scene.ROOT_LINK}/') for e, _ in drawn)    # one tree
    assert sum(kind == 'Asset3D' for _, kind in drawn) == sum(1 for v in model.visuals if v.mesh)
    root = next(v for v in model.visuals if v.link == scene.ROOT_LINK)
    entity = f'world/tf/odom/base_link/{scene.ROOT_LINK}/visual_0'   # map is world/tf; REP 105's tree under it
    (origin,) = [a for _, e, a, st in rec.calls if st and e == entity and type(a).__name__ == 'Transform3D']
    assert _values(origin.translation) == [pytest.approx(scene.pose_of(root.origin)[0])]
    assert _values(rec.at('world/tf/odom/base_link')[-1][1].translation) == [pytest.approx([2.0, 0.5, 0.35])]


@pytest.mark.parametrize('topic, split', [
    ('/map', ('', 'map')), ('/r1/odom', ('r1', 'odom')), ('/r1/load/l_hand', ('r1', 'load/l_hand')),
    ('/load/r_knee', ('', 'load/r_knee')), ('/cmd_vel', ('', '')), ('/tf_static', ('', 'tf_static'))])
def test_topics_are_drawn_by_name_under_any_namespace(topic, split):
    assert rerun_view.split_topic(topic) == split


# --- the command, no serving ---------------------------------------------------------
def test_view_no_serve_writes_run_rrd_next_to_the_bag(run_bag, tmp_path, capsys):
    bag = tmp_path / 'bag'
    shutil.copytree(run_bag, bag)
    assert cli.main(['view', str(bag), '--no-serve']) == 0
    out = capsys.readouterr().out
    rrd = tmp_path / 'run.rrd'
    assert rrd.read_bytes()[:3] == b'RRF' and f'wrote {rrd} ' in out
    assert '/odom 40' in out and '/map 2' in out
    assert [p.name for p in tmp_path.iterdir() if p.name.startswith('.')] == []


def test_view_rrd_option_chooses_the_file(run_bag, tmp_path):
    assert cli.main(['view', str(run_bag / 'bag.mcap'), '--no-serve', '--rrd', str(tmp_path / 'a' / 'b.rrd')]) == 0
    assert (tmp_path / 'a' / 'b.rrd').stat().st_size > 1000


def test_view_of_no_bag_is_one_line_and_exit_2(tmp_path, capsys):
    assert cli.main(['view', str(tmp_path / 'none'), '--no-serve']) == 2
    err = capsys.readouterr().err
    assert err == f'aco-crawl view: error: no bag at {tmp_path / "none"}\n'


def test_view_of_an_unreadable_bag_is_one_line_and_exit_2(run_bag, tmp_path, capsys):
    bag = tmp_path / 'bag'
    shutil.copytree(run_bag, bag)
    (bag / 'metadata.yaml').unlink()
    assert cli.main(['view', str(bag), '--no-serve']) == 2
    err = capsys.readouterr().err
    assert err.count('\n') == 1 and 'metadata.yaml is missing' in err and 'repair' in err
    assert not (tmp_path / 'run.rrd').exists()


# --- in a real browser ---------------------------------------------------------------
class Chromium:
    """Headless Chromium driven over the DevTools protocol on its pipe (fds 3 and 4, NUL-separated JSON)."""

    FLAGS = ('--headless=new', '--no-sandbox', '--use-gl=angle', '--use-angle=swiftshader',
             '--enable-unsafe-swiftshader', '--disable-background-networking', '--disable-component-update',
             '--disable-sync', '--no-first-run', '--remote-debugging-pipe', '--window-size=1280,720',
             '--host-resolver-rules=MAP * ~NOTFOUND, EXCLUDE 127.0.0.1')

    def __init__(self, log_path):
        to_chrome, from_chrome = os.pipe(), os.pipe()
        # Chromium reads fd 3 and writes fd 4: moved there by bash, from fds above 9 that nothing else uses.
        ours = [fcntl.fcntl(fd, fcntl.F_DUPFD_CLOEXEC, 10) for fd in (to_chrome[0], from_chrome[1])]
        for fd in (to_chrome[0], from_chrome[1]):
            os.close(fd)
        self.profile = tempfile.mkdtemp(prefix='aco_crawl_chromium_')
        a, b = ours
        with open(log_path, 'wb') as log:
            self.process = subprocess.Popen(
                ['bash', '-c', f'exec 3<&{a} 4>&{b} {a}<&- {b}>&-; exec "$@"', 'bash', str(CHROMIUM),
                 *self.FLAGS, f'--user-data-dir={self.profile}', 'about:blank'],
                pass_fds=ours, stdin=subprocess.DEVNULL, stdout=log, stderr=log, start_new_session=True)
        for fd in ours:
            os.close(fd)
        self.write, self.read = to_chrome[1], from_chrome[0]
        self.buffer, self.next_id = b'', 0

    def send(self, method, params=None, session=None, timeout=CDP_TIMEOUT_S):
        self.next_id += 1
        message = {'id': self.next_id, 'method': method, 'params': params or {}}
        if session:
            message['sessionId'] = session
        os.write(self.write, json.dumps(message).encode() + b'\0')
        deadline = time.monotonic() + timeout
        while True:
            while b'\0' in self.buffer:
                raw, _, self.buffer = self.buffer.partition(b'\0')
                reply = json.loads(raw)
                if reply.get('id') == self.next_id:
                    if 'error' in reply:
                        raise RuntimeError(f'{method}: {reply["error"]}')
                    return reply['result']
            left = deadline - time.monotonic()
            if left <= 0:
                raise TimeoutError(f'no answer to {method} in {timeout} s')
            if select.select([self.read], [], [], left)[0]:
                chunk = os.read(self.read, 1 << 20)
                if not chunk:
                    raise RuntimeError(f'chromium closed its pipe (exit status {self.process.poll()})')
                self.buffer += chunk

    def open(self, url):
        """Open ``url`` in a new tab; return the tab's session id."""
        target = self.send('Target.createTarget', {'url': url})['targetId']
        return self.send('Target.attachToTarget', {'targetId': target, 'flatten': True})['sessionId']

    def screenshot(self, session):
        """Return a PNG of the tab."""
        return base64.b64decode(self.send('Page.captureScreenshot', {'format': 'png'}, session)['data'])

    def close(self):
        try:
            self.send('Browser.close', timeout=10)
        except (OSError, RuntimeError, TimeoutError):
            pass
        try:
            self.process.wait(10)
        except subprocess.TimeoutExpired:
            os.killpg(self.process.pid, signal.SIGKILL)
            self.process.wait(10)
        for fd in (self.write, self.read):
            os.close(fd)
        shutil.rmtree(self.profile, ignore_errors=True)


def scene_pixels(png):
    """Measure the 3D view's area of a screenshot: obstacle-coloured pixels, path-coloured pixels, distinct colours."""
    from PIL import Image
    image = np.asarray(Image.open(io.BytesIO(png)).convert('RGB')).astype(int)
    h, w, _ = image.shape
    view = image[int(0.08 * h):int(0.9 * h), :int(0.58 * w)]        # below the top bar, left of the plots
    r, g, b = view[..., 0], view[..., 1], view[..., 2]
    obstacle = (r > 90) & (r > 2 * g) & (g > b) & (r - b > 60)   # BOX_COLOUR (0.75, 0.3, 0.2) however lit
    path = (g > 120) & (g > 2 * r) & (g > 2 * b)                  # the planned path's green
    colours = len(np.unique(view.reshape(-1, 3) // 8, axis=0))
    return {'obstacle': float(obstacle.mean()), 'path': int(path.sum()), 'colours': colours}


def drawn(pixels):
    """Whether the 3D view shows the board: boxes, the path, shading (not a blank page or the loading logo)."""
    return pixels['obstacle'] > 0.01 and pixels['path'] > 50 and pixels['colours'] > 40


def capture_view(url, out_png, log_path, timeout=VIEWER_TIMEOUT_S):
    """Open ``url`` in headless Chromium and write a screenshot once the scene is drawn; return its pixel figures.

    Fails with the last screenshot's figures (kept at ``out_png``) if the scene is not drawn within ``timeout``.
    """
    if not os.access(CHROMIUM, os.X_OK):
        pytest.fail(f'{CHROMIUM} is missing: apt-get install -y chromium (.ci/run does)', pytrace=False)
    browser = Chromium(log_path)
    try:
        session = browser.open(url)
        deadline = time.monotonic() + timeout
        while True:
            png = browser.screenshot(session)
            pixels = scene_pixels(png)
            if drawn(pixels) or time.monotonic() > deadline:
                Path(out_png).write_bytes(png)
                break
            time.sleep(3.0)
    finally:
        browser.close()
    assert drawn(pixels), f'no scene drawn within {timeout:.0f} s: {pixels} (screenshot {out_png})'
    return pixels


def listeners(pid):
    """Return the 'address:port' of every TCP socket listening in the process ``pid`` (ss -tlnp)."""
    out = subprocess.run(['ss', '-tlnpH'], capture_output=True, text=True, timeout=10, check=True).stdout
    return sorted(line.split()[3] for line in out.splitlines() if f'pid={pid},' in line)


def test_the_served_view_draws_the_scene_in_headless_chromium_on_loopback_only(run_bag, tmp_path):
    web_port, grpc_port = rerun_view.free_port(), rerun_view.free_port()
    command = [sys.executable, '-m', 'aco_crawl.cli', 'view', str(run_bag), '--rrd', str(tmp_path / 'run.rrd'),
               '--web-port', str(web_port), '--port', str(grpc_port)]
    view = subprocess.Popen(command, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True,
                            start_new_session=True)
    try:
        lines = []
        deadline = time.monotonic() + 60
        while time.monotonic() < deadline and select.select([view.stdout], [], [], deadline - time.monotonic())[0]:
            lines.append(view.stdout.readline())
            if lines[-1].startswith('serving') or not lines[-1]:
                break
        url = re.search(r'open (\S+)', lines[-1]).group(1)
        assert url == f'http://127.0.0.1:{web_port}/?url=rerun+http://127.0.0.1:{grpc_port}/proxy'
        children = subprocess.run(['pgrep', '-P', str(view.pid)], capture_output=True, text=True).stdout.split()
        (server,) = [int(pid) for pid in children]
        assert listeners(server) == sorted([f'127.0.0.1:{web_port}', f'127.0.0.1:{grpc_port}'])
        pixels = capture_view(url, tmp_path / 'view.png', tmp_path / 'chromium.log')
        assert pixels['colours'] > 40
        view.send_signal(signal.SIGINT)
        assert view.wait(20) == 0
        assert listeners(server) == [] and not Path(f'/proc/{server}').exists()
    finally:
        if view.poll() is None:
            os.killpg(view.pid, signal.SIGKILL)
            view.wait(10)
        view.stdout.close()
