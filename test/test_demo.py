"""aco-crawl demo end to end on config/boards/corner4x3.txt: seven node processes, the outcome, the run folder.

The corner board at the crossing's 1.2 m cells: S at (0, 1), G at (2, 2), one
90 degree turn; about 30 simulated s, 25 wall s.
"""
import json

import pytest

from aco_crawl import cli
from aco_crawl.bag import bag_info
from aco_crawl.paths import board_path

pytestmark = pytest.mark.timeout(240)
BOARD = str(board_path('corner4x3'))
NODES = ('grid_publisher', 'aco_planner', 'simulator', 'cpg_gait', 'steering', 'recorder', 'scene_publisher')


def test_demo_on_the_corner_board_reaches_the_goal_without_a_collision_and_fills_the_run_folder(tmp_path, capsys):
    out = tmp_path / 'run'
    status = cli.main(['demo', '--board', BOARD, '--out', str(out), '--json', '--gif',
                       '--timeout', '150'])
    captured = capsys.readouterr()
    summary = json.loads(captured.out.strip().splitlines()[-1])
    assert status == 0, (summary, captured.err[-3000:])
    assert summary['outcome'] == 'REACHED' and summary['reached_goal']
    assert summary['collisions'] == 0
    assert summary['final_cell'] == summary['goal_cell'] == [2, 2]
    assert summary['planned_cells'] == 4 and summary['trajectory_length_m'] > 2.0
    # the 90 degree corner is turned on the spot; one plan holds from start to goal
    assert 'TURNING' in summary['states'] and summary['states'][-1] == 'REACHED'
    assert 'TRAPPED' not in summary['states'] and 'REPLANNING' not in summary['states']
    assert json.loads((out / 'summary.json').read_text()) == summary
    info = bag_info(out / 'bag')
    for topic in ('/odom', '/cmd_vel', '/map', '/steering_state'):
        assert info['topics'][topic]['count'] > 0, topic
    # the scene (issue 18): the model, the board in 3D, the robot's links, the colony
    assert {topic: info['topics'][topic]['count'] for topic in ('/robot_description', '/board_markers',
                                                                '/pheromone')} == \
        {'/robot_description': 1, '/board_markers': 1, '/pheromone': 1}
    # the links as /tf (scene_publisher's links auto: tf2_msgs is importable, a ROS 2 install's or the
    # one make venv builds): the moving joints at 10 Hz of wall time, nominally, the fixed ones latched
    # once; /robot_markers then holds the trunk's trail alone
    assert info['topics']['/tf']['type'] == info['topics']['/tf_static']['type'] == 'tf2_msgs/msg/TFMessage'
    assert info['topics']['/tf']['count'] >= 2 * summary['wall_s']
    assert info['topics']['/tf_static']['count'] == 1
    assert info['topics']['/robot_markers']['count'] > 0
    assert all(code == 0 for code in summary['exit_codes'].values()), summary['exit_codes']
    for node in NODES:
        log = (out / f'{node}.log').read_text()
        assert log, node
        # each node's last messages acknowledged at its stop (config/fastdds.xml: with Fast DDS's 3 s
        # heartbeat the simulator's /odom and the gait's /joint_commands ran out of the 2 s budget)
        assert 'had not acknowledged' not in log, (node, log[-1000:])
    assert 'REACHED' in captured.err                     # the progress lines
    for plot in ('board.png', 'gait.png', 'convergence.png', 'pheromone.png'):    # aco-crawl analyze of the bag
        assert (out / 'plots' / plot).stat().st_size > 0, plot
    # aco-crawl view of the bag: the links' meshes hang under the /tf frames (/robot_description)
    from aco_crawl.analysis import rerun_view
    view = rerun_view.write_rrd(out / 'bag', tmp_path / 'run.rrd')
    assert view.skipped == [], view.skipped[:5]
    assert {'/tf', '/tf_static', '/robot_description'} <= set(view.drawn)
    from PIL import Image
    with Image.open(out / 'crossing.gif') as gif:        # the board from above, 2 frames per simulated s
        assert gif.size == (480, 360)
        assert gif.n_frames >= 2 * summary['sim_s'] - 5, (gif.n_frames, summary['sim_s'])


def test_demo_with_the_start_on_an_obstacle_is_bad_input_in_one_line(tmp_path, capsys):
    status = cli.main(['demo', '--board', BOARD, '--start', '1,2', '--out', str(tmp_path)])
    err = capsys.readouterr().err
    assert status == 2
    assert err == 'aco-crawl demo: error: the start cell [1, 2] is an obstacle\n'
    assert not any(tmp_path.iterdir())                   # nothing started, nothing written


def test_demo_with_an_unknown_gait_is_bad_input_in_one_line(tmp_path, capsys):
    with pytest.raises(SystemExit) as exit_:
        cli.main(['demo', '--board', BOARD, '--gait', 'moonwalk', '--out', str(tmp_path)])
    err = capsys.readouterr().err
    assert exit_.value.code == 2 and "argument --gait: invalid choice: 'moonwalk'" in err.splitlines()[-1]
    assert not any(tmp_path.iterdir())


@pytest.mark.parametrize('out', ['/sys/aco_crawl_demo', '/sys/kernel'])
def test_demo_into_a_folder_it_cannot_create_or_write_is_bad_input_in_one_line(out, capsys):
    status = cli.main(['demo', '--board', BOARD, '--out', out])      # sysfs: no new folders, no files
    err = capsys.readouterr().err
    assert status == 2 and len(err.strip().splitlines()) == 1, err
    assert err.startswith('aco-crawl demo: error: cannot ') and f'run folder {out}' in err


def test_demo_live_on_a_port_in_use_is_bad_input_in_one_line_before_any_node_starts(tmp_path, capsys):
    import socket
    with socket.socket() as taken:
        taken.bind(('127.0.0.1', 0))
        taken.listen()
        port = taken.getsockname()[1]
        status = cli.main(['demo', '--board', BOARD, '--live', '--port', str(port), '--out', str(tmp_path / 'run')])
    err = capsys.readouterr().err
    assert status == 2 and len(err.strip().splitlines()) == 1, err
    assert err.startswith(f'aco-crawl demo: error: --live: cannot listen on 127.0.0.1:{port}: ') and '--port' in err
    assert not (tmp_path / 'run').exists()


def test_demo_refuses_cells_the_crawling_robot_does_not_fit(tmp_path, capsys):
    status = cli.main(['demo', '--board', BOARD, '--cell', '0.05', '--out', str(tmp_path / 'run')])
    err = capsys.readouterr().err
    assert status == 2
    assert err.startswith('aco-crawl demo: error: a crossing needs cells of 1.2 to 100 m, not 0.05 m')
    assert not (tmp_path / 'run').exists()


def test_demo_takes_a_domain_and_refuses_one_out_of_range(capsys):
    from aco_crawl.commands import demo
    parser = cli.build_parser()
    assert parser.parse_args(['demo', '--domain', '42']).domain == 42
    assert parser.parse_args(['demo']).domain is None          # a private one from the process id
    with pytest.raises(SystemExit) as stop:
        parser.parse_args(['demo', '--domain', str(demo.MAX_DOMAIN_ID + 1)])
    assert stop.value.code == 2 and 'must be between 0 and 101' in capsys.readouterr().err


@pytest.mark.crossing                                # a demo as a process: the tiers read only in-process ones
def test_demo_view_serves_the_runs_bag_in_rerun_until_ctrl_c_and_keeps_the_crossings_status(tmp_path):
    # the goal walled in at 2 s: a short crossing, TRAPPED (exit 3) about 5 simulated s later
    import os
    import re
    import select
    import signal
    import subprocess
    import sys
    import time
    import urllib.request
    from aco_crawl.environment import ros_env
    out = tmp_path / 'run'
    demo = subprocess.Popen([sys.executable, '-m', 'aco_crawl.cli', 'demo', '--board', BOARD, '--scenario',
                             'corner4x3_goal_walled', '--no-plots', '--json', '--view', '--out', str(out)],
                            env=ros_env(), stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            start_new_session=True)
    try:
        lines, deadline = [], time.monotonic() + 150
        while time.monotonic() < deadline and select.select([demo.stderr], [], [], deadline - time.monotonic())[0]:
            lines.append(demo.stderr.readline())
            if lines[-1].startswith('serving on 127.0.0.1') or not lines[-1]:
                break
        assert lines and lines[-1].startswith('serving on 127.0.0.1'), ''.join(lines[-20:])
        url = re.search(r'open (\S+)', lines[-1]).group(1)
        assert url.startswith('http://127.0.0.1:')
        with urllib.request.urlopen(url, timeout=10) as page:         # the web viewer, from the wheel
            assert page.status == 200 and b'<html' in page.read().lower()
        assert (out / 'run.rrd').stat().st_size > 0
        demo.send_signal(signal.SIGINT)
        stdout, _ = demo.communicate(timeout=30)
    finally:
        if demo.poll() is None:
            os.killpg(demo.pid, signal.SIGKILL)
            demo.wait(10)
    assert demo.returncode == 3                      # TRAPPED: the crossing's status, not the viewer's
    summary = json.loads(stdout.strip().splitlines()[-1])
    assert summary['outcome'] == 'TRAPPED' and summary == json.loads((out / 'summary.json').read_text())
