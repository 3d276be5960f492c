"""`aco-crawl plan`: its output and exit statuses (0 found, 3 none, 2 bad input).

Run in this process through cli.main; one test runs the installed `aco-crawl` entry
point as a real subprocess.
"""
import json
import os
import subprocess
import sys
from pathlib import Path
from typing import NamedTuple

import pytest

from aco_crawl.cli import main
from aco_crawl.planning.grid import MoveRules, parse_text_map

ROOT = Path(__file__).resolve().parents[1]
SCRIPT = ROOT / '.venv' / 'bin' / 'aco-crawl'
COMMAND = [str(SCRIPT)] if SCRIPT.exists() else [sys.executable, '-m', 'aco_crawl.cli']

MAP = '''
S....#....
.##..#.##.
.#...#..#.
.#.###..#.
.........G
'''
WALLED = '''
S..#....
...#....
...#...G
'''


class Run(NamedTuple):
    returncode: int
    stdout: str
    stderr: str


@pytest.fixture
def aco_crawl(capsys):
    """`aco-crawl plan ARGS` through cli.main in this process: exit status and output."""
    def run(*args):
        status = main(['plan', *map(str, args)])
        out, err = capsys.readouterr()
        return Run(status, out, err)
    return run


@pytest.fixture
def argparse_exit(capsys):
    """`aco-crawl plan ARGS` that argparse ends (a usage error, --help): its exit status and output."""
    def run(*args):
        with pytest.raises(SystemExit) as stop:
            main(['plan', *map(str, args)])
        out, err = capsys.readouterr()
        return Run(stop.value.code, out, err)
    return run


@pytest.fixture
def map_file(tmp_path):
    def write(text, name='map.txt'):
        path = tmp_path / name
        path.write_text(text)
        return path
    return write


def test_prints_the_map_with_the_path_and_a_summary(aco_crawl, map_file):
    proc = aco_crawl(map_file(MAP), '--ants', 20, '--generations', 20)
    assert proc.returncode == 0, proc.stderr
    lines = proc.stdout.splitlines()
    assert lines[0].startswith('S') and lines[4].endswith('G') and '*' in proc.stdout
    assert 'steps' in lines[-1] and len(lines) == 6


def test_json_output_is_one_object_with_a_legal_path(aco_crawl, map_file):
    proc = aco_crawl(map_file(MAP), '--json', '--seed', 3, '--ants', 20, '--generations', 15)
    assert proc.returncode == 0, proc.stderr
    data = json.loads(proc.stdout)
    for key in ('found', 'path', 'steps', 'length', 'generations', 'elapsed_s', 'history'):
        assert key in data
    grid = parse_text_map(MAP)
    path = [tuple(c) for c in data['path']]
    assert path[0] == grid.start and path[-1] == grid.goal
    assert MoveRules().path_problem(grid, path) is None
    assert data['steps'] == len(path) - 1 and data['generations'] == 15
    assert len(data['history']['best']) == len(data['history']['mean']) == 15


def test_same_seed_same_output(aco_crawl, map_file):
    path = map_file(MAP)
    runs = [json.loads(aco_crawl(path, '--json', '--seed', 9, '--preset', 'thesis').stdout) for _ in range(2)]
    assert runs[0]['path'] == runs[1]['path'] and runs[0]['history'] == runs[1]['history']


def test_explicit_start_and_goal_override_the_markers(aco_crawl, map_file):
    proc = aco_crawl(map_file(MAP), '--start', '0,0', '--goal', '9,4', '--json', '--objective', 'length',
                     '--corner-rule', 'seed', '--max-turn', 135, '--start-heading', 90)
    data = json.loads(proc.stdout)
    assert proc.returncode == 0 and data['path'][0] == [0, 0] and data['path'][-1] == [9, 4]
    assert data['objective'] == 'length'


def test_no_path_exits_3(aco_crawl, map_file):
    proc = aco_crawl(map_file(WALLED))
    assert proc.returncode == 3 and 'NO_VALID_PATH' in proc.stdout
    proc = aco_crawl(map_file(WALLED), '--json')
    assert proc.returncode == 3 and json.loads(proc.stdout)['found'] is False


def one_line_error(run):
    return (run.returncode == 2 and run.stdout == '' and len(run.stderr.strip().splitlines()) == 1
            and 'Traceback' not in run.stderr and 'error' in run.stderr)


@pytest.mark.parametrize('text, args', [
    (None, []),                                   # unreadable: missing file
    ('', []),                                     # empty
    ('S..\n..\n..G\n', []),                       # ragged
    ('S.x\n..G\n', []),                           # unknown character
    ('...\n...\n', []),                           # neither S nor --start
    (MAP, ['--start', '20,1']), (MAP, ['--goal', '1,-1']),      # outside
    (MAP, ['--start', '1,3']), (MAP, ['--goal', '5,4']),        # on an obstacle
    (MAP, ['--rho', '0']), (MAP, ['--q0', '1.2']), (MAP, ['--tau0', '-1']),
    (MAP, ['--time-limit', '-1']), (MAP, ['--max-turn', '270']),
])
def test_bad_input_is_one_line_and_exit_2(aco_crawl, map_file, tmp_path, text, args):
    path = tmp_path / 'missing.txt' if text is None else map_file(text)
    run = aco_crawl(path, *args)
    assert one_line_error(run), run


@pytest.mark.parametrize('args', [
    ['--ants', '0'], ['--generations', '-5'], ['--ants', '2.5'], ['--alpha', 'nan'], ['--start-heading', 'inf'],
    ['--start', '1;2'], ['--goal', '1,2,3'], ['--start', 'a,b'],
    ['--corner-rule', 'loose'], ['--preset', 'best'], ['--objective', 'time'],
])
def test_bad_options_are_a_one_line_usage_error_and_exit_2(argparse_exit, map_file, args):
    run = argparse_exit(map_file(MAP), *args)
    assert one_line_error(run), run


def test_binary_file_is_bad_input(aco_crawl, tmp_path):
    path = tmp_path / 'map.txt'
    path.write_bytes(b'\xff\xfe\x00S..G')
    assert one_line_error(aco_crawl(path))


def test_map_server_yaml_maps_are_accepted(aco_crawl, tmp_path):
    # 4x3 PGM: white free (254), black occupied (0); start and goal as cells
    rows = [[254, 254, 254, 254], [254, 0, 0, 254], [254, 254, 254, 254]]
    (tmp_path / 'm.pgm').write_bytes(b'P5\n4 3\n255\n' + bytes(v for row in rows for v in row))
    (tmp_path / 'm.yaml').write_text('image: m.pgm\nresolution: 0.5\norigin: [0, 0, 0]\n'
                                     'negate: 0\noccupied_thresh: 0.65\nfree_thresh: 0.196\n')
    proc = aco_crawl(tmp_path / 'm.yaml', '--start', '0,0', '--goal', '3,2', '--json')
    assert proc.returncode == 0, proc.stderr
    path = json.loads(proc.stdout)['path']
    assert [1, 1] not in path and [2, 1] not in path


def test_the_thesis_board_plans(aco_crawl):
    proc = aco_crawl(ROOT / 'config' / 'boards' / 'board8.txt', '--json')
    assert proc.returncode == 0, proc.stderr
    assert json.loads(proc.stdout)['found']


def test_help_lists_every_option(monkeypatch, argparse_exit):
    monkeypatch.setenv('COLUMNS', '200')
    run = argparse_exit('--help')
    assert run.returncode == 0
    for flag in ('--start', '--goal', '--seed', '--ants', '--generations', '--alpha', '--beta', '--q0',
                 '--rho', '--tau0', '--corner-rule', '--max-turn', '--start-heading', '--objective',
                 '--time-limit', '--preset', '--json'):
        assert flag in run.stdout, flag


def test_plot_writes_the_map_and_convergence_png(aco_crawl, map_file, tmp_path):
    out = tmp_path / 'plan.png'
    result = aco_crawl(map_file(MAP), '--plot', out)
    assert result.returncode == 0, result.stderr
    assert out.read_bytes()[:8] == b'\x89PNG\r\n\x1a\n'
    bad = aco_crawl(map_file(MAP), '--plot', tmp_path / 'missing' / 'plan.png')
    assert bad.returncode == 2 and bad.stderr.count('\n') == 1 and 'cannot write --plot' in bad.stderr


def test_the_aco_crawl_entry_point_exits_0_found_3_no_path_2_bad_input(map_file):
    def status(*args):
        proc = subprocess.run(COMMAND + ['plan', *map(str, args)], capture_output=True, text=True, timeout=120,
                              env=dict(os.environ, COLUMNS='200'))
        return proc.returncode, proc.stdout, proc.stderr
    code, out, err = status(map_file(MAP), '--ants', 20, '--generations', 20)
    assert code == 0 and 'steps' in out.splitlines()[-1], err
    code, out, _ = status(map_file(WALLED, 'walled.txt'))
    assert code == 3 and 'NO_VALID_PATH' in out
    code, out, err = status(map_file(MAP), '--rho', 0)
    assert code == 2 and out == '' and len(err.strip().splitlines()) == 1 and 'Traceback' not in err


def test_a_board_name_works_as_in_demo_and_grid_publisher(capsys):
    from aco_crawl import cli
    assert cli.main(['plan', 'board8', '--ants', '20', '--generations', '10', '--json']) == 0
    result = json.loads(capsys.readouterr().out)
    assert result['found'] and result['path'][0] == [0, 0] and result['path'][-1] == [7, 7]
