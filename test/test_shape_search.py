"""The GaitShape search (analysis.shape_search): its score, its strategy, its log and its command line."""
import json

import pytest

pytestmark = pytest.mark.timeout(180)

MET = {'fell': False, 'speed_mps': 0.08, 'drift': 0.02, 'two_plus_down_share': 0.97, 'slip_median_mps': 0.01,
       'slip_share': 0.2, 'clipped_share': 0.0, 'torque_cap_share': 0.03}


def test_the_score_is_zero_when_every_target_is_met_and_grows_with_each_shortfall():
    from aco_crawl.analysis.shape_search import objective, target_score
    assert target_score(MET) == 0.0
    assert objective(MET) == pytest.approx(0.2 * 0.2)
    assert target_score({**MET, 'slip_share': 0.35}) == pytest.approx(0.4)
    assert target_score({**MET, 'speed_mps': 0.025}) == pytest.approx(0.5)
    assert target_score({**MET, 'torque_cap_share': 0.15}) == pytest.approx(0.5)
    assert target_score({**MET, 'clipped_share': 0.01}) == pytest.approx(2.0)
    assert target_score({**MET, 'fell': True}) >= 10.0
    worse = [target_score({**MET, 'slip_median_mps': m}) for m in (0.02, 0.03, 0.05)]
    assert worse[0] == 0.0 and worse[0] < worse[1] < worse[2]


def test_synchrony_is_scored_only_when_asked_and_only_for_a_gait_with_in_phase_pairs():
    from aco_crawl.analysis.shape_search import target_score
    apart = {**MET, 'pair_synchrony': 0.1}
    assert target_score(apart) == 0.0                                 # not asked
    assert target_score(apart, synchrony=0.5) == pytest.approx(0.8)   # (0.5 - 0.1) / 0.5
    assert target_score({**MET, 'pair_synchrony': 0.6}, synchrony=0.5) == 0.0
    assert target_score({**MET, 'pair_synchrony': None}, synchrony=0.5) == 0.0   # the walk: no pairs


def synthetic(shapes):
    """Both starts of each shape: the slipping share a bowl around stance 0.8, swing 1.5 (no physics)."""
    out = []
    for s in shapes:
        slip = 0.1 + (s['stance'] - 0.8) ** 2 + (s['swing'] - 1.5) ** 2
        out.append({'trial_start': {**MET, 'slip_share': slip}, 'nodes_start': {**MET, 'slip_share': slip + 0.01}})
    return out


def test_the_strategy_finds_the_bottom_of_a_bowl_and_logs_every_trial(tmp_path):
    from aco_crawl.analysis.shape_search import ShapeSearch
    log = tmp_path / 'search.jsonl'
    with open(log, 'w') as stream:
        search = ShapeSearch({'stance': 0.1, 'swing': 0.1}, {'stance': 1.2, 'swing': 1.0}, synthetic, log=stream)
        best, score = search.run(150)
    assert abs(best['stance'] - 0.8) < 0.08 and abs(best['swing'] - 1.5) < 0.08, best
    assert search.best_missed == 0.0 and score < 0.2 * 0.12
    rows = [json.loads(line) for line in log.read_text().splitlines()]
    assert len(rows) == search.trials == 150
    assert min(r['score'] for r in rows) == score
    assert rows[0]['shape'] == {'stance': 1.2, 'swing': 1.0} and rows[0]['targets_missed_by'] > 0.0


def test_a_step_stays_inside_the_levers_bounds():
    from aco_crawl.analysis.shape_search import ShapeSearch
    search = ShapeSearch({'linear_stance': 5.0}, {'linear_stance': 1.0}, synthetic, seed=3)
    values = {search._propose()['linear_stance'] for _ in range(50)}
    assert min(values) >= 0.0 and max(values) <= 1.0 and len(values) > 2


def test_a_search_goes_on_from_its_log():
    from aco_crawl.analysis.shape_search import ShapeSearch
    rows = [{'shape': {'stance': 1.0, 'swing': 1.0}, 'score': 0.5},
            {'shape': {'stance': 0.9, 'swing': 1.4}, 'score': 0.1, 'targets_missed_by': 0.0},
            {'shape': {'amplitude': 0.9}, 'score': 0.01}]                 # another search's levers: not taken
    search = ShapeSearch({'stance': 0.1, 'swing': 0.1}, {'stance': 1.2, 'swing': 1.0}, synthetic)
    search.resume(rows)
    assert search.trials == 3 and search.best == {'stance': 0.9, 'swing': 1.4} and search.best_score == 0.1
    search.run(3)
    assert search.trials == 6 and search.best_score <= 0.1      # no evaluation of the start again


@pytest.mark.parametrize('argv, message', [
    (['--levers', 'nope=0.1'], 'not a GaitShape field: nope'),
    (['--levers', 'stance'], "'stance' is not name=step"),
    (['--levers', 'stance=-1'], "'stance=-1' is not name=step"),
    (['--levers', ','], 'no levers given'),
    (['--levers', 'stance=0.1', '--trials', '0'], '--trials and --workers must be >= 1'),
    (['--levers', 'stance=0.1', '--seconds', '1'], '--seconds in [4, 600]'),
    (['--levers', 'stance=0.1', '--friction', 'ice'], '--friction must be numbers'),
    (['--levers', 'stance=0.1', '--friction', '0.4,-1'], 'each coefficient must be in (0, 4]'),
    (['--levers', 'stance=0.1', '--synchrony', '2'], '--synchrony must be in [0, 1]'),
    (['--levers', 'stance=0.1', '--start', '[1]'], '--start: must be a JSON object'),
    (['--levers', 'stance=0.1', '--start', '{"nope": 1}'], '--start: not a GaitShape field: nope'),
])
def test_bad_arguments_get_one_line_and_status_2(argv, message, usage_error):
    from aco_crawl.analysis.shape_search import main
    usage_error(main, argv, message)


def test_a_log_that_is_not_a_search_log_is_refused(tmp_path, usage_error):
    from aco_crawl.analysis.shape_search import main
    log = tmp_path / 'other.jsonl'
    log.write_text('{"a": 1}\n')
    usage_error(main, ['--levers', 'stance=0.1', '--log', str(log)], 'is not a search log')
    assert log.read_text() == '{"a": 1}\n'                      # nothing written to it


def test_a_real_search_crawls_both_starts_and_resumes(tmp_path, capsys):
    from aco_crawl.analysis.shape_search import main
    log = tmp_path / 'trot.jsonl'
    argv = ['--gait', 'trot', '--levers', 'stance=0.05', '--trials', '2', '--seconds', '5', '--workers', '1',
            '--log', str(log), '--friction', '0.4']
    assert main(argv) == 0
    rows = [json.loads(line) for line in log.read_text().splitlines()]
    assert len(rows) == 2
    crawls = ('trial_start', 'nodes_start', 'trial_start friction 0.4', 'nodes_start friction 0.4')
    for row in rows:
        for crawl in crawls:
            assert not row[crawl]['fell'] and row[crawl]['speed_mps'] > 0.03, row
    assert len({json.dumps(rows[0][crawl], sort_keys=True) for crawl in crawls}) == 4     # four different crawls
    assert main(argv[:5] + ['1'] + argv[6:]) == 0                 # one more trial, from the log
    assert len(log.read_text().splitlines()) == 3
    assert 'best after 3 trials' in capsys.readouterr().out
