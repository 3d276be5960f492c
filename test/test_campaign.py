"""The campaign without a cluster: specs into tasks, the generator's boards, Wilson's interval, resume, the report."""
import csv
import json
import math
from pathlib import Path

import pytest

from aco_crawl import cli
from aco_crawl.campaign import results, spec
from aco_crawl.campaign.report import format_table, write_report
from aco_crawl.campaign.results import ResultsFile, Z_95, pending, rate_of, row_of, summary_of, wilson
from aco_crawl.campaign.run import domain_id, materialise
from aco_crawl.crossing import BoardError


# --- specs into tasks ---------------------------------------------------------------------------------
def test_a_board_name_seeds_and_gaits_expand_to_one_named_task_each(tmp_path):
    tasks = spec.expand(['corner4x3'], seeds=2, gaits=['walk', 'trot'], boards_dir=tmp_path)
    assert [t.name for t in tasks] == ['corner4x3-walk-c1.2-s0', 'corner4x3-walk-c1.2-s1',
                                       'corner4x3-trot-c1.2-s0', 'corner4x3-trot-c1.2-s1']
    assert {t.board for t in tasks} == {'corner4x3'}          # a name: every worker resolves it
    assert all(t.board_text is None and t.scenario is None for t in tasks)


def test_repeatable_reaches_every_task_from_the_command_line():
    args = cli.build_parser().parse_args(['campaign', 'corner4x3', '--seeds', '2', '--repeatable'])
    assert args.repeatable
    tasks = spec.expand(['corner4x3'], seeds=2, repeatable=args.repeatable)
    assert [t.repeatable for t in tasks] == [True, True]
    assert not spec.expand(['corner4x3'])[0].repeatable


def test_without_a_gait_the_task_names_params_yaml_gait():
    (task,) = spec.expand(['corner4x3'])
    assert task.gait is None and task.gait_label == spec.default_gait() == 'trot'


def test_every_cell_size_is_a_task_and_a_cell_a_crossing_refuses_is_one_line():
    assert [t.cell for t in spec.expand(['corner4x3'], cells=[1.2, 1.5])] == [1.2, 1.5]
    with pytest.raises(BoardError, match='1.2 to 100 m, not 0.5 m'):
        spec.expand(['corner4x3'], cells=[0.5])


def test_a_folder_gives_its_boards_in_name_order_carrying_their_text(tmp_path):
    (tmp_path / 'b.txt').write_text('S..\n..G\n')
    (tmp_path / 'a.txt').write_text('S.G\n...\n')
    (tmp_path / 'notes.md').write_text('not a board\n')
    tasks = spec.expand([str(tmp_path)])
    assert [t.board_label for t in tasks] == ['a', 'b']
    assert tasks[0].board == str((tmp_path / 'a.txt').resolve()) and tasks[0].board_text == 'S.G\n...\n'


def test_the_same_board_twice_is_one_board_and_two_of_one_name_are_told_apart(tmp_path):
    (tmp_path / 'x').mkdir()
    (tmp_path / 'corner4x3.txt').write_text('S.G\n...\n')
    tasks = spec.expand(['corner4x3', 'corner4x3', str(tmp_path / 'corner4x3.txt')])
    assert [t.name for t in tasks] == ['corner4x3-trot-c1.2-s0', 'corner4x3-2-trot-c1.2-s0']


def test_a_scenario_goes_with_the_board_it_was_written_for_only():
    tasks = spec.expand(['board8', 'corner4x3'], scenarios=['board8_drop'])
    assert [t.name for t in tasks] == ['board8-board8_drop-trot-c1.2-s0']
    with pytest.raises(BoardError, match='board8_drop was written for board8'):
        spec.expand(['corner4x3'], scenarios=['board8_drop'])


@pytest.mark.parametrize('bad, message', [
    ('random:8x8:5', 'random:WxH:K:N'), ('random:8x8:40:3', 'at most 31 obstacles'),
    ('random:8x8:5:0', 'N must be at least 1'), ('no_such_board', 'neither a board file'),
])
def test_a_spec_that_gives_no_board_is_one_line(bad, message, tmp_path):
    with pytest.raises(BoardError, match=message):
        spec.expand([bad], boards_dir=tmp_path)


def test_a_board_path_missing_on_a_worker_is_written_from_its_text(tmp_path):
    task = spec.Task('t', '/nowhere/b.txt', 'b', board_text='S.G\n')
    local = materialise(task, tmp_path / 'board')
    assert Path(local.board).read_text() == 'S.G\n' and Path(local.board).name == 'b.txt'
    assert materialise(spec.Task('t', 'corner4x3', 'corner4x3'), tmp_path).board == 'corner4x3'


def test_a_task_crosses_to_a_worker_as_a_plain_dict_and_back():
    (task,) = spec.expand(['corner4x3'], gaits=['walk'])
    assert spec.Task.from_dict(json.loads(json.dumps(task.to_dict()))) == task


# --- the generator: bench_crossing's boards ---------------------------------------------------------------
#: Random boards 0-2 as bench/bench_crossing.py drew them (its random_board before it moved here).
BENCH_BOARDS = {0: ([(1, 6), (2, 6), (3, 5), (4, 3), (7, 0)], 8), 1: ([(1, 6), (3, 6), (4, 0), (4, 7), (5, 1)], 7),
                2: ([(2, 4), (2, 7), (3, 3), (7, 1), (7, 4)], 9)}


@pytest.mark.parametrize('k', sorted(BENCH_BOARDS))
def test_random_8x8_5_board_k_is_bench_crossings_board_k(k):
    grid, obstacles, optimum, refused = spec.random_board(k)
    assert (obstacles, optimum) == BENCH_BOARDS[k]
    assert (grid.start, grid.goal) == ((0, 0), (7, 7))


def test_the_generator_writes_its_boards_as_text_maps_start_lower_left_goal_upper_right(tmp_path):
    tasks = spec.expand(['random:8x8:5:3'], boards_dir=tmp_path)
    assert [t.board_label for t in tasks] == ['random8x8_5-0', 'random8x8_5-1', 'random8x8_5-2']
    lines = Path(tasks[2].board).read_text().splitlines()
    assert lines[1:] == ['..#....G', '........', '........', '..#....#', '...#....', '........', '.......#',
                         'S.......']
    assert tasks[2].board_text == Path(tasks[2].board).read_text()


# --- Wilson's interval ------------------------------------------------------------------------------------
def test_wilson_at_no_success_and_at_every_success_has_its_closed_form():
    n, z2 = 10, Z_95 ** 2
    assert wilson(0, n) == (0.0, pytest.approx(z2 / (n + z2)))
    assert wilson(n, n) == (pytest.approx(n / (n + z2)), pytest.approx(1.0))


def test_wilson_holds_the_rate_itself_at_every_count():
    # rounding put 10/10's top at 1 - 1e-16, and the report's error bars raised on the negative length
    outside = [(k, n) for n in range(1, 301) for k in range(n + 1) if not wilson(k, n)[0] <= k / n <= wilson(k, n)[1]]
    assert outside == []


def test_wilson_of_7_in_10_is_the_score_interval():
    p, n, z = 0.7, 10, Z_95
    centre = (p + z * z / (2 * n)) / (1 + z * z / n)
    half = z / (1 + z * z / n) * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n))
    assert wilson(7, 10) == (pytest.approx(centre - half), pytest.approx(centre + half))
    assert wilson(7, 10) == (pytest.approx(0.3968, abs=1e-4), pytest.approx(0.8922, abs=1e-4))


def test_wilson_is_symmetric_in_successes_and_failures():
    low, high = wilson(3, 17)
    assert wilson(14, 17) == (pytest.approx(1 - high), pytest.approx(1 - low))


def test_wilson_of_no_crossing_says_nothing():
    assert wilson(0, 0) == (0.0, 1.0)
    assert rate_of([]).rate is None


def test_only_reached_is_a_success():
    outcomes = ['REACHED', 'COLLIDED', 'TRAPPED', 'TIMED_OUT', 'NODE_DIED', results.ERROR, results.WORKER_DIED]
    assert [results.is_success(o) for o in outcomes] == [True] + [False] * 6


# --- results.csv and --resume -----------------------------------------------------------------------------
def _row(name, outcome, gait='trot', seed=0, **more):
    task = spec.Task(name, 'corner4x3', 'corner4x3', seed=seed, gait=gait)
    return row_of(task, {'outcome': outcome, 'reached_goal': outcome == 'REACHED', 'collisions': 0, 'replans': 1,
                         'sim_s': 30.0, 'wall_s': 40.0, 'dir': f'/x/runs/{name}', **more}, attempts=1)


def test_rows_read_back_as_they_were_written(tmp_path):
    file = ResultsFile(tmp_path / 'results.csv')
    file.append(_row('a', 'REACHED', reason=None))
    file.append(_row('b', 'TRAPPED', reason='no path to the goal, for 5 s'))
    rows = file.read()
    assert [(r['name'], r['outcome'], r['success'], r['sim_s'], r['seed'], r['reason']) for r in rows] == [
        ('a', 'REACHED', True, 30.0, 0, None), ('b', 'TRAPPED', False, 30.0, 0, 'no path to the goal, for 5 s')]
    with open(tmp_path / 'results.csv', newline='') as handle:
        assert tuple(next(csv.reader(handle))) == results.COLUMNS


def test_resume_leaves_only_the_tasks_without_a_row():
    tasks = spec.expand(['corner4x3'], seeds=3)
    assert [t.seed for t in pending(tasks, [_row(tasks[1].name, 'TRAPPED')])] == [0, 2]


def _campaign_with_rows(tmp_path, outcomes):
    out = tmp_path / 'campaign'
    out.mkdir()
    file = ResultsFile(out / 'results.csv')
    for seed, outcome in enumerate(outcomes):
        file.append(_row(f'corner4x3-trot-c1.2-s{seed}', outcome, seed=seed))
    return out


def test_a_resumed_campaign_whose_rows_are_all_there_runs_nothing_and_reports_them(tmp_path, capsys):
    out = _campaign_with_rows(tmp_path, ['REACHED', 'TRAPPED', 'REACHED'])
    status = cli.main(['campaign', 'corner4x3', '--seeds', '3', '--out', str(out), '--resume', '--json',
                       '--no-plots'])
    assert status == 0
    captured = capsys.readouterr()
    assert 'all 3 crossings have a row' in captured.err
    result = json.loads(captured.out.strip().splitlines()[-1])
    assert [(r['seed'], r['outcome']) for r in result['runs']] == [(0, 'REACHED'), (1, 'TRAPPED'), (2, 'REACHED')]
    assert result['summary']['successes'] == 2 and result['summary']['crossings'] == 3
    assert result['summary']['wilson95'] == [round(v, 4) for v in wilson(2, 3)]
    assert (out / 'report.md').is_file()


def test_a_campaign_folder_with_results_is_refused_without_resume(tmp_path, capsys):
    out = _campaign_with_rows(tmp_path, ['REACHED'])
    assert cli.main(['campaign', 'corner4x3', '--out', str(out)]) == 2
    assert '--resume' in capsys.readouterr().err


@pytest.mark.parametrize('argv, message', [
    (['nosuch'], 'neither a board file'), (['corner4x3', '--gait', 'gallop'], 'invalid choice'),
    (['corner4x3', '--cell', '0.5'], 'not 0.5 m'), (['corner4x3', '--seeds', '0'], 'between 1'),
    (['corner4x3', '--address', 'tcp://127.0.0.1:1', '--workers', '2'], '--workers is for the local cluster'),
    (['corner4x3', '--shared-out'], '--shared-out is for --address'),
    (['corner4x3', '--address', 'not an address'], 'tcp://HOST:PORT'),
])
def test_bad_input_is_one_line_and_exit_2(argv, message, tmp_path, capsys):
    with pytest.raises(SystemExit) if argv[-2:-1] in (['--gait'], ['--seeds'], ['--address']) else _nothing():
        status = cli.main(['campaign', *argv, '--out', str(tmp_path / 'c')])
        assert status == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 or err[-1].startswith('aco-crawl campaign: error')
    assert message in err[-1]


class _nothing:
    def __enter__(self):
        return self

    def __exit__(self, *exc):
        return False


# --- the report ----------------------------------------------------------------------------------------
def test_the_report_gives_each_groups_rate_and_interval_and_lists_every_failure(tmp_path):
    rows = [_row(f'walk-{i}', 'REACHED' if i < 7 else 'TRAPPED', gait='walk', seed=i) for i in range(10)] \
        + [_row(f'trot-{i}', 'REACHED' if i < 1 else results.WORKER_DIED, seed=i) for i in range(2)]
    text = write_report(tmp_path, rows, plots=False).read_text()
    assert '**Success (REACHED): 8/12 = 66.7 % (95 % CI 39.1-86.2 %).**' in text
    low, high = wilson(7, 10)
    assert f'| gait | walk | 10 | 7 | 70.0 % | {100 * low:.1f}-{100 * high:.1f} % |' in text
    assert '| gait | trot | 2 | 1 | 50.0 % |' in text
    assert '## Failures (4)' in text
    assert '| trot-1 | WORKER_DIED | 1 |' in text and '/x/runs/walk-9 |' in text
    assert 'REACHED 8, TRAPPED 3, WORKER_DIED 1' in text
    assert wilson(8, 12) == (pytest.approx(0.3906, abs=1e-4), pytest.approx(0.8619, abs=1e-4))


def test_a_campaign_where_every_crossing_succeeds_has_its_report_and_plots(tmp_path):
    rows = [_row(f'trot-{i}', 'REACHED', seed=i) for i in range(10)]      # 10/10: the top of its interval is 1
    text = write_report(tmp_path, rows).read_text()
    assert '10/10 = 100.0 %' in text
    assert (tmp_path / 'plots' / 'success_by_group.png').stat().st_size > 0


def test_the_final_table_and_the_summary_count_the_same():
    rows = [_row('a', 'REACHED'), _row('b', 'COLLIDED'), _row('c', 'REACHED', gait='walk')]
    table = format_table(rows).splitlines()
    assert table[1].split()[:5] == ['all', '3', '2', '66.7', '%']
    summary = summary_of(rows)
    assert summary['groups']['gait']['trot'] == {'crossings': 2, 'successes': 1, 'success_rate': 0.5,
                                                 'wilson95': [round(v, 4) for v in wilson(1, 2)]}
    assert summary['outcomes'] == {'REACHED': 2, 'COLLIDED': 1}


# --- ROS domain ids ----------------------------------------------------------------------------------------
def test_two_crossings_on_one_machine_hold_two_domain_ids_and_a_third_finds_none(tmp_path):
    with domain_id((5, 6), tmp_path) as a, domain_id((5, 6), tmp_path) as b:
        assert {a, b} == {5, 6}
        with pytest.raises(RuntimeError, match='every ROS domain id of 5-6 is held'):
            with domain_id((5, 6), tmp_path):
                pass


def test_the_domain_id_used_longest_ago_is_taken_first(tmp_path):
    with domain_id((5, 6, 7), tmp_path) as first:
        pass
    with domain_id((5, 6, 7), tmp_path) as second:
        pass
    with domain_id((5, 6, 7), tmp_path) as third:
        pass
    with domain_id((5, 6, 7), tmp_path) as fourth:
        pass
    assert (first, second, third, fourth) == (5, 6, 7, 5)
