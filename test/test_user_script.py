"""The user script of the docs (docs/examples/cross_board.py) runs as a user would run it: a whole crossing.

On the corner board its goal is walled in at 2 s (config/scenarios/corner4x3_goal_walled.yaml): the
script sees TRAPPED, sends a new goal through the public API, and the robot reaches that one.
"""
import subprocess
import sys
from pathlib import Path

import pytest

from aco_crawl.bag import bag_info
from aco_crawl.environment import ros_env

SCRIPT = Path(__file__).resolve().parents[1] / 'docs' / 'examples' / 'cross_board.py'
pytestmark = [pytest.mark.timeout(240), pytest.mark.crossing]


def test_the_docs_script_reacts_to_trapped_with_a_new_goal_and_reaches_it(tmp_path):
    out = tmp_path / 'run'
    done = subprocess.run([sys.executable, str(SCRIPT), 'corner4x3', '--scenario', 'corner4x3_goal_walled',
                           '--fallback-goal', '1,0', '--out', str(out), '--timeout', '150'],
                          env=ros_env(), capture_output=True, text=True, timeout=220)
    lines = done.stdout.splitlines()
    assert done.returncode == 0, (done.stdout[-2000:], done.stderr[-2000:])
    assert any(' TRAPPED ' in line for line in lines)
    assert 'trapped: going for [1, 0] instead' in lines
    assert lines[-1].startswith('REACHED: cell [1, 0] (goal [1, 0])') and '0 collisions' in lines[-1]
    assert bag_info(out / 'bag')['topics']['/odom']['count'] > 0
