"""analysis.bag_report and ``aco-crawl analyze`` on a small synthetic bag of real, rclpy-serialized messages."""
import math

import numpy as np
import pytest
from builtin_interfaces.msg import Time
from geometry_msgs.msg import PoseStamped, WrenchStamped
from nav_msgs.msg import OccupancyGrid, Odometry, Path
from rclpy.serialization import serialize_message
from std_msgs.msg import Float64MultiArray, MultiArrayDimension, String, UInt32

from aco_crawl import cli
from aco_crawl.analysis.bag_report import CPG_FIELDS, PLOT_FILES, analyze, load_run, summarize
from aco_crawl.bag import BagError, BagWriter
from aco_crawl.locomotion.icub import LIMB_LOAD
from aco_crawl.nodes.cpg_gait import STATE_FIELDS
from aco_crawl.msgs.diagnostics import ground_truth_array
from aco_crawl.msgs.scene import pheromone_to_msg
from aco_crawl.planning.grid import Grid

LATCHED = [{'history': 'keep_last', 'depth': 1, 'reliability': 'reliable', 'durability': 'transient_local'}]
TYPES = {'/map': 'nav_msgs/msg/OccupancyGrid', '/planned_path': 'nav_msgs/msg/Path',
         '/odom': 'nav_msgs/msg/Odometry', '/cpg_state': 'std_msgs/msg/Float64MultiArray',
         '/steering_state': 'std_msgs/msg/String', '/planner_convergence': 'std_msgs/msg/Float64MultiArray',
         '/collision_count': 'std_msgs/msg/UInt32', '/pheromone': 'nav_msgs/msg/OccupancyGrid',
         '/diagnostics': 'diagnostic_msgs/msg/DiagnosticArray',
         **{f'/load/{limb}': 'geometry_msgs/msg/WrenchStamped' for limb in LIMB_LOAD}}
LATCHED_TOPICS = ('/map', '/planned_path', '/steering_state', '/planner_convergence', '/collision_count',
                  '/pheromone')
SAMPLES = 100                        # /odom, /cpg_state and each load at 10 Hz from t = 0.5 s
NEW_OBSTACLE = (2, 1)                # appears at t = 5 s


def ns(seconds):
    return int(round(seconds * 1e9))


def stamp(seconds):
    return Time(sec=int(seconds), nanosec=int(round((seconds % 1) * 1e9)))


def board(blocked):
    grid = OccupancyGrid()
    grid.header.frame_id = 'map'
    grid.info.width, grid.info.height, grid.info.resolution = 4, 3, 1.0
    data = [0] * 12
    for x, y in blocked:
        data[y * 4 + x] = 100
    grid.data = data
    return grid


def path(cells):
    msg = Path()
    msg.header.frame_id = 'map'
    for x, y in cells:
        pose = PoseStamped()
        pose.pose.position.x, pose.pose.position.y = x + 0.5, y + 0.5
        msg.poses.append(pose)
    return msg


def pheromone(blocked, tau_on_path, path_cells):
    """Return a /pheromone as aco_planner publishes it: τ 1 everywhere, ``tau_on_path`` on the path's cells."""
    grid = Grid(np.zeros((3, 4), bool)).with_occupied(blocked, True)
    tau = np.ones(12)
    for x, y in path_cells:
        tau[y * 4 + x] = tau_on_path
    return pheromone_to_msg(grid, tau, stamp(0.0))


def cpg_state(t):
    """Return a /cpg_state as cpg_gait publishes it: [cell][field] with the node's layout labels."""
    msg = Float64MultiArray()
    msg.layout.dim = [MultiArrayDimension(label='cell:LA,RA,LL,RL', size=4, stride=4 * len(STATE_FIELDS)),
                      MultiArrayDimension(label='field:' + ','.join(STATE_FIELDS), size=len(STATE_FIELDS),
                                          stride=len(STATE_FIELDS))]
    phase = 2 * math.pi * 0.6 * t
    msg.data = [float(math.sin(phase + cell * math.pi)) if field == 'x' else
                float(math.cos(phase + cell * math.pi)) if field == 'z' else float(cell)
                for cell in range(4) for field in STATE_FIELDS]
    return msg


def run_messages(with_cpg=True, with_loads=True, with_planner=True):
    """Return (topic, t s, message) of a short crossing: a map change at 5 s, a replan, 2.5 m straight along y = 0.5."""
    out = [('/map', 0.0, board([(1, 2)])), ('/steering_state', 0.1, String(data='IDLE')),
           ('/steering_state', 0.2, String(data='PLANNING')), ('/collision_count', 0.0, UInt32(data=0)),
           ('/map', 5.0, board([(1, 2), NEW_OBSTACLE])),
           ('/map', 7.0, board([(1, 2), NEW_OBSTACLE])),                     # republished: no change
           ('/steering_state', 0.6, String(data='FOLLOWING')), ('/steering_state', 5.0, String(data='REPLANNING')),
           ('/steering_state', 5.3, String(data='FOLLOWING')), ('/steering_state', 10.4, String(data='REACHED'))]
    if with_planner:
        out += [('/planned_path', 0.5, path([(0, 0), (1, 0), (2, 0), (3, 0)])),
                ('/planned_path', 5.2, path([(1, 0), (2, 0), (3, 0)])),
                ('/planner_convergence', 0.5, Float64MultiArray(data=[math.nan, 5.0, 4.0, 3.0, 3.0])),
                ('/planner_convergence', 5.2, Float64MultiArray(data=[3.0, 2.0, 2.0])),
                ('/pheromone', 0.5, pheromone([(1, 2)], 4.0, [(0, 0), (1, 0), (2, 0), (3, 0)])),
                ('/pheromone', 5.2, pheromone([(1, 2), NEW_OBSTACLE], 10.0, [(1, 0), (2, 0), (3, 0)]))]
    for i in range(SAMPLES):
        t = 0.5 + 0.1 * i
        odom = Odometry()
        odom.header.stamp, odom.header.frame_id = stamp(t), 'map'
        odom.pose.pose.position.x, odom.pose.pose.position.y = 0.5 + 2.5 * i / (SAMPLES - 1), 0.5
        odom.pose.pose.orientation.w = 1.0
        out.append(('/odom', t, odom))
        if with_cpg:
            out.append(('/cpg_state', t, cpg_state(t)))
        if with_loads:
            for k, limb in enumerate(LIMB_LOAD):            # diagonal pairs LA+RL, RA+LL alternate every 0.5 s
                wrench = WrenchStamped()
                wrench.header.stamp = stamp(t)
                wrench.wrench.force.z = 150.0 if (k in (0, 3)) == (i // 5 % 2 == 0) else 2.0
                out.append((f'/load/{limb}', t, wrench))
    out.append(('/diagnostics', 10.0, ground_truth_array({'two_plus_down_share': 0.97, 'clipped_share': 0.0},
                                                         False, stamp(10.0))))
    return sorted(out, key=lambda m: m[1])


def write_run_bag(path, **kinds):
    messages = run_messages(**kinds)
    with BagWriter(path) as writer:
        for topic in dict.fromkeys(topic for topic, _, _ in messages):
            writer.add_topic(topic, TYPES[topic], LATCHED if topic in LATCHED_TOPICS else None)
        for topic, t, msg in messages:
            writer.write(topic, ns(t), serialize_message(msg))
    return path


@pytest.fixture(scope='module')
def run_bag(tmp_path_factory):
    return write_run_bag(tmp_path_factory.mktemp('run') / 'bag')


def test_the_bag_loads_into_arrays_with_the_counts_written(run_bag):
    run = load_run(run_bag)
    assert len(run.maps) == 3 and len(run.paths) == 2 and len(run.convergence) == 2 and len(run.pheromone) == 2
    assert run.odom_xy.shape == (SAMPLES, 2) and run.odom_t[0] == pytest.approx(0.5)
    assert run.cpg.shape == (SAMPLES, 4, len(STATE_FIELDS)) and run.cpg_fields == STATE_FIELDS
    assert run.cpg[0, 2, STATE_FIELDS.index('m')] == 2.0                  # [sample, cell, field]
    assert sorted(run.loads) == sorted(LIMB_LOAD) and all(len(t) == SAMPLES for t, _ in run.loads.values())
    assert [state for _, state in run.states] == ['IDLE', 'PLANNING', 'FOLLOWING', 'REPLANNING', 'FOLLOWING',
                                                  'REACHED']
    assert run.paths[1].t == pytest.approx(5.2) and run.paths[0].xy.tolist()[0] == [0.5, 0.5]
    assert run.diagnostics['two_plus_down_share'] == 0.97 and run.diagnostics['fallen'] is False
    assert run.collisions == 0


def test_the_trajectory_length_is_the_odometry_path(run_bag):
    assert load_run(run_bag).trajectory_length_m == pytest.approx(2.5)


def test_the_map_change_is_found_once_with_its_cell_and_time(run_bag):
    (change,) = load_run(run_bag).map_changes()
    assert change.t == pytest.approx(5.0) and change.added == [NEW_OBSTACLE] and change.removed == []


def test_the_footfall_thresholds_the_loads_into_alternating_diagonal_pairs(run_bag):
    times, down = load_run(run_bag).footfall()
    assert len(times) == SAMPLES
    assert down[0].tolist() == [True, False, False, True] and down[5].tolist() == [False, True, True, False]


def test_the_convergence_keeps_the_generation_best_and_gives_the_best_so_far(run_bag):
    first, second = load_run(run_bag).convergence
    assert np.isnan(first.best[0]) and first.best_so_far.tolist() == [math.inf, 5.0, 4.0, 3.0, 3.0]
    assert second.best_so_far.tolist() == [3.0, 2.0, 2.0]


def test_the_pheromone_grids_are_read_as_0_to_100_with_obstacles_minus_1(run_bag):
    first, last = load_run(run_bag).pheromone
    assert first.t == pytest.approx(0.5) and first.values.shape == (3, 4) and first.extent == (0.0, 4.0, 0.0, 3.0)
    assert first.values[0].tolist() == [100, 100, 100, 100] and first.values[1, 0] == 25 and first.values[2, 1] == -1
    assert last.values[1, 2] == -1 and last.values[0, 0] == 10 and last.values[0, 1] == 100


def test_the_summary_tells_outcome_replans_plans_and_distance(run_bag):
    summary = summarize(load_run(run_bag))
    assert summary['outcome'] == 'REACHED' and summary['final_state'] == 'REACHED'
    assert summary['replans'] == 1 and summary['plans'] == 2 and summary['planned_cells'] == 4
    assert summary['trajectory_length_m'] == pytest.approx(2.5) and summary['map_changes'] == 1
    assert summary['collisions'] == 0 and summary['convergence'] == [3.0, 2.0]


def test_every_plot_is_written_and_not_empty(run_bag, tmp_path):
    report = analyze(run_bag, tmp_path / 'plots')
    assert set(report.plots) == set(PLOT_FILES) and report.notes == []
    for name, file in PLOT_FILES.items():
        png = tmp_path / 'plots' / file
        assert report.plots[name] == png and png.stat().st_size > 5000
        assert png.read_bytes()[:8] == b'\x89PNG\r\n\x1a\n'


def test_a_bag_without_cpg_state_loads_or_planner_still_draws_the_board(tmp_path):
    bag = write_run_bag(tmp_path / 'bag', with_cpg=False, with_loads=False, with_planner=False)
    report = analyze(bag, tmp_path / 'plots')
    assert list(report.plots) == ['board'] and (tmp_path / 'plots' / 'board.png').stat().st_size > 5000
    assert report.notes == ['gait.png skipped: no /cpg_state or /load/* messages in the bag',
                            'convergence.png skipped: no /planner_convergence messages in the bag',
                            'pheromone.png skipped: no /pheromone messages in the bag']
    assert report.run.cpg.shape == (0, 4, len(CPG_FIELDS)) and report.summary['plans'] == 0


def test_the_fallback_cpg_fields_are_the_nodes(run_bag):
    assert CPG_FIELDS == STATE_FIELDS


def test_aco_crawl_analyze_prints_the_summary_and_the_plots(run_bag, tmp_path, capsys):
    assert cli.main(['analyze', str(run_bag), '--out', str(tmp_path)]) == 0
    out = capsys.readouterr().out
    assert 'outcome REACHED' in out and '1 replan' in out
    assert 'board.png, gait.png, convergence.png, pheromone.png' in out
    assert 'trunk 2.50 m' in out


def test_a_missing_bag_exits_2_with_one_line(tmp_path, capsys):
    assert cli.main(['analyze', str(tmp_path / 'no_bag')]) == 2
    err = capsys.readouterr().err
    assert err.count('\n') == 1 and 'no bag at' in err


def test_an_unreadable_bag_exits_2_with_one_line(tmp_path, capsys):
    (tmp_path / 'broken').mkdir()
    (tmp_path / 'broken' / 'broken.mcap').write_bytes(b'not an mcap file')
    assert cli.main(['analyze', str(tmp_path / 'broken'), '--out', str(tmp_path / 'plots')]) == 2
    err = capsys.readouterr().err
    assert err.count('\n') == 1 and 'metadata.yaml is missing' in err and 'aco_crawl.bag repair' in err
    with pytest.raises(BagError):
        load_run(tmp_path / 'broken')
