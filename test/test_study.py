"""The parameter study (thesis §2.6) through `aco-crawl study`.

It writes one CSV row per run, the figures and a report whose numbers are those of the
CSV; bad input exits 2; Ctrl-C keeps the finished runs.
"""
import csv
import io
import os
import signal
import statistics
import subprocess
import sys
import time
from dataclasses import fields
from pathlib import Path

import pytest

from aco_crawl.analysis import study
from aco_crawl.cli import main
from aco_crawl.commands.study import ProgressBar
from aco_crawl.planning.aco import AcoParams

REPO = Path(__file__).resolve().parent.parent
pytestmark = pytest.mark.timeout(120)


@pytest.fixture(scope='module')
def quick(tmp_path_factory):
    """One quick study (both presets, one process), shared by the tests that read its output."""
    out = tmp_path_factory.mktemp('study')
    capture = pytest.MonkeyPatch()
    stderr = out / 'stderr.txt'
    with open(stderr, 'w') as stream:
        capture.setattr(sys, 'stderr', stream)
        status = main(['study', '--quick', '--jobs', '1', '--out', str(out)])
        capture.undo()
    return {'out': out, 'status': status, 'stderr': stderr.read_text()}


def csv_rows(path):
    with open(path, newline='') as f:
        return list(csv.DictReader(f))


def markdown_table(report: str, heading: str):
    """Return the rows (lists of cells) of the first table after ``heading``."""
    lines = report[report.index(heading):].splitlines()
    start = next(i for i, line in enumerate(lines) if line.startswith('|'))
    table = []
    for line in lines[start:]:
        if not line.startswith('|'):
            break
        table.append([cell.strip() for cell in line.strip('|').split('|')])
    return table[2:]          # without the header and the --- line


def summary(values):
    """Compute here, from the CSV cells, what the report prints for a setting."""
    steps = [float(v) for v in values]
    return f'{statistics.mean(steps):.1f} ± {statistics.stdev(steps):.1f} (best {min(steps):.0f})'


@pytest.mark.timeout(110)
def test_quick_study_exits_0_and_draws_a_progress_bar(quick):
    assert quick['status'] == 0
    assert 'study [' in quick['stderr'] and '100%' in quick['stderr']


def test_results_csv_has_one_row_per_run_and_a_column_per_parameter(quick):
    rows = csv_rows(quick['out'] / 'results.csv')
    expected = study.tasks(study.select_sweeps(quick=True), study.PRESET_CHOICES, study.QUICK_RUNS)
    assert len(rows) == len(expected)
    header = list(rows[0])
    for name in [f.name for f in fields(AcoParams)] + ['environment', 'seed', 'best_steps',
                                                       'mean_generation_best_steps', 'best_generation',
                                                       'elapsed_s']:
        assert name in header
    assert {r['preset'] for r in rows} == {'thesis', 'default'}
    assert {r['environment'] for r in rows} == {'env1', 'env2', 'env3'}
    assert [(r['sweep'], r['preset'], r['run']) for r in rows] == \
        [(t.sweep, t.preset, str(t.run)) for t in expected]


def test_no_run_beats_the_optimum_and_every_default_run_finds_a_path(quick):
    optimum = {'env1': 21, 'env2': 32, 'env3': 34}
    for row in csv_rows(quick['out'] / 'results.csv'):
        assert int(row['optimum_steps']) == optimum[row['environment']]
        if row['found'] == 'True':
            assert int(row['best_steps']) >= optimum[row['environment']]
        else:
            assert row['preset'] == 'thesis' and row['best_steps'] == ''


def test_the_boards_optima_are_the_thesis_optima_and_the_report_says_so(quick):
    for env in study.ENVIRONMENTS:
        assert study.optimum(env) == study.THESIS_OPTIMA[env], env
    report = (quick['out'] / 'report.md').read_text()
    assert "their optima are the thesis's 21/32/34" in report


def test_report_counts_the_runs_without_a_path(quick):
    rows = csv_rows(quick['out'] / 'results.csv')
    sweeps = [r for r in rows if r['preset'] == 'thesis' and '+' not in r['sweep']]
    failed = sum(r['found'] == 'False' for r in sweeps)
    total = len(sweeps)
    report = (quick['out'] / 'report.md').read_text()
    assert f'{failed} of {total} runs under the thesis rules found no path' in report


def switches_on(row):
    """Return the improvements a row has on (a boolean true, or a non-zero number such as restart_after)."""
    def on(text):
        return text == 'True' or (text not in ('True', 'False') and float(text) != 0.0)
    return {name for name in AcoParams.improvement_fields() if on(row[name])}


def test_thesis_preset_rows_carry_the_thesis_switches(quick):
    for row in csv_rows(quick['out'] / 'results.csv'):
        if '+' in row['sweep']:
            continue
        expected = set(AcoParams.improvement_fields()) if row['preset'] == 'default' else set()
        assert switches_on(row) == expected, row['sweep']


def test_ablation_runs_switch_exactly_one_improvement_on_or_off(quick):
    rows = [r for r in csv_rows(quick['out'] / 'results.csv') if '+' in r['sweep']]
    every = set(AcoParams.improvement_fields())
    early = f'@{study.EARLY_GENERATIONS}'
    assert {r['sweep'] for r in rows} == {f'{c.figure}{cut}+{v}' for c in study.THESIS_CLAIMS
                                          for cut in ('', early) for v in study.ablation_variants()}
    for row in rows:
        figure, variant = row['sweep'].split('+')
        if variant == 'all':
            assert row['preset'] == 'default' and switches_on(row) == every
        elif variant.startswith('-'):
            assert row['preset'] == 'default' and switches_on(row) == every - {variant[1:]}
        else:
            assert row['preset'] == 'thesis'
            assert switches_on(row) == (set() if variant == 'none' else {variant})
        if figure.endswith(early):
            assert int(row['generations']) == study.EARLY_GENERATIONS


def test_report_ablation_tables_are_computed_from_the_csv(quick):
    rows = csv_rows(quick['out'] / 'results.csv')
    report = (quick['out'] / 'report.md').read_text()
    for title, variants in (('One on over the thesis rules', study.one_on_variants()),
                            ('One off from the defaults', study.one_off_variants())):
        for budget, cut in (('at the reported settings', ''),
                            (f'cut to {study.EARLY_GENERATIONS} generations', f'@{study.EARLY_GENERATIONS}')):
            table = markdown_table(report, f'### {title}, {budget}')
            assert [row[0].split()[0] for row in table] == [c.figure for c in study.THESIS_CLAIMS]
            for row in table:
                figure = row[0].split()[0]
                assert len(row) == 1 + len(variants)
                for variant, cell in zip(variants, row[1:]):
                    at = [r['best_steps'] for r in rows if r['sweep'] == f'{figure}{cut}+{variant}']
                    assert cell == summary(at), (title, budget, figure, variant)


def test_thesis_only_study_runs_no_default_preset(tmp_path):
    study.run_study(tmp_path, quick=True, runs=2, jobs=1, presets=('thesis',), only=['2.9'])
    rows = csv_rows(tmp_path / 'results.csv')
    assert {r['preset'] for r in rows} == {'thesis'}
    assert 'not run' in (tmp_path / 'report.md').read_text()


def test_each_thesis_figure_has_a_small_png(quick):
    for figure in study.FIGURES:
        png = quick['out'] / figure.filename
        data = png.read_bytes()
        assert data[:8] == b'\x89PNG\r\n\x1a\n', figure.number
        assert len(data) < 150_000, figure.number


def test_report_thesis_table_is_computed_from_the_csv(quick):
    rows = csv_rows(quick['out'] / 'results.csv')
    report = (quick['out'] / 'report.md').read_text()
    table = markdown_table(report, '## Thesis against ours')
    claims = {c.figure: c for c in study.THESIS_CLAIMS}
    assert [row[1] for row in table] == list(claims)
    for env, figure, _, thesis, optimum, ours_thesis, ours_default in table:
        sweep = next(s for s in study.sweeps(quick=True) if s.figure == figure)
        last = max(float(r[sweep.parameter]) for r in rows if r['sweep'] == figure)
        at = [r for r in rows if r['sweep'] == figure and float(r[sweep.parameter]) == last]
        assert ours_thesis == summary(r['best_steps'] for r in at if r['preset'] == 'thesis')
        assert ours_default == summary(r['best_steps'] for r in at if r['preset'] == 'default')
        assert thesis == f'≈ {claims[figure].thesis_steps:g}' and env == claims[figure].env
        assert optimum == at[0]['optimum_steps']


def test_report_figure_tables_are_computed_from_the_csv(quick):
    rows = csv_rows(quick['out'] / 'results.csv')
    report = (quick['out'] / 'report.md').read_text()
    for number, parameter in (('2.3', 'generations'), ('2.10', 'alpha')):
        table = markdown_table(report, f'### Fig. {number}:')
        for value, ours_thesis, ours_default in table:
            at = [r for r in rows if r['sweep'] == number and float(r[parameter]) == float(value)]
            assert ours_thesis == summary(r['best_steps'] for r in at if r['preset'] == 'thesis')
            assert ours_default == summary(r['best_steps'] for r in at if r['preset'] == 'default')


def test_report_explanation_quotes_the_csv(quick):
    rows = csv_rows(quick['out'] / 'results.csv')
    report = (quick['out'] / 'report.md').read_text()
    longest = [r for r in rows if r['sweep'] == '2.9' and r['preset'] == 'thesis'
               and r['generations'] == max((r['generations'] for r in rows if r['sweep'] == '2.9'), key=int)]
    mean_ant = statistics.mean(float(r['mean_ant_steps']) for r in longest)
    assert f'{mean_ant:.1f} for Fig. 2.9' in report
    assert f': {len(rows)} runs ({study.QUICK_RUNS} per setting' in report


def test_generation_sweep_runs_share_seeds_so_more_generations_never_end_worse(quick):
    # under the thesis rules nothing depends on the generation count (no restarts), so
    # with shared seeds a longer run continues the shorter one
    rows = [r for r in csv_rows(quick['out'] / 'results.csv') if r['sweep'] == '2.8']
    for preset in ('thesis',):
        for run in {r['run'] for r in rows}:
            mine = sorted((int(r['generations']), int(r['colony_steps'])) for r in rows
                          if r['preset'] == preset and r['run'] == run)
            steps = [s for _, s in mine]
            assert steps == sorted(steps, reverse=True), (preset, run, mine)


@pytest.mark.timeout(60)
def test_parallel_study_gives_the_serial_results(tmp_path):
    serial = study.run_study(tmp_path / 'one', quick=True, runs=2, jobs=1, only=['2.9'])
    parallel = study.run_study(tmp_path / 'two', quick=True, runs=2, jobs=2, only=['2.9'])

    def key(path):
        return [(r['preset'], r['generations'], r['run'], r['best_steps'], r['best_generation'])
                for r in csv_rows(path)]
    assert key(serial['csv']) == key(parallel['csv'])
    variants = len(study.ablation_variants())
    # presets × values × runs, then the ablation: variants × (reported setting, early cut) × runs
    assert len(csv_rows(serial['csv'])) == 2 * 3 * 2 + variants * 2 * 2


@pytest.mark.parametrize('jobs', [1, 2])
def test_interrupted_run_keeps_the_rows_it_finished(tmp_path, jobs):
    todo = study.tasks(study.select_sweeps(quick=True, only=['2.2']), ('thesis',), 3)

    def stop_after_four(done, total):
        if done == 4:
            raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        study.execute(todo, tmp_path / 'results.csv', jobs, stop_after_four)
    kept = study.read_rows(tmp_path / 'results.csv')
    assert len(kept) == 4 and all(r['found'] for r in kept)


@pytest.mark.timeout(90)
def test_ctrl_c_stops_the_workers_and_exits_130(tmp_path):
    out = tmp_path / 'full'
    env = dict(os.environ, PYTHONPATH=str(REPO))
    # As from a terminal: SIGINT not ignored in the child (a child inherits an ignored signal, and a test
    # run earlier in this process, e.g. on a pytest-xdist worker, may have left SIGINT ignored).
    previous = signal.signal(signal.SIGINT, signal.default_int_handler)
    try:
        proc = subprocess.Popen([sys.executable, '-m', 'aco_crawl.cli', 'study', '--jobs', '2', '--out', str(out)],
                                cwd=REPO, env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                                start_new_session=True)
    finally:
        signal.signal(signal.SIGINT, previous)
    try:
        deadline = time.monotonic() + 60
        while not ((out / 'results.csv').exists() and len(csv_rows(out / 'results.csv')) >= 20):
            if time.monotonic() > deadline or proc.poll() is not None:
                pytest.fail(f'the study wrote no 20 rows in 60 s (status {proc.poll()})')
            time.sleep(0.2)
        os.killpg(proc.pid, signal.SIGINT)     # what a terminal's Ctrl-C does: the whole group
        try:                                   # seconds alone; once over 20 s on two loaded workers
            _, stderr = proc.communicate(timeout=60)
        except subprocess.TimeoutExpired:
            os.killpg(proc.pid, signal.SIGKILL)
            _, stderr = proc.communicate()
            pytest.fail('the study did not stop within 60 s of Ctrl-C; its stderr ends: '
                        + stderr.decode()[-1500:])
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)
            proc.wait()
    assert proc.returncode == 130
    assert 'interrupted' in stderr.decode() and 'Traceback' not in stderr.decode()
    with pytest.raises(ProcessLookupError):     # no worker outlives the command
        os.killpg(proc.pid, 0)
    kept = csv_rows(out / 'results.csv')
    assert len(kept) >= 20 and all(r['best_steps'] for r in kept)
    assert not (out / 'report.md').exists()


@pytest.mark.parametrize('argv, message', [
    (['--runs', '0'], 'must be a positive integer'),
    (['--jobs', '-1'], 'must be a positive integer'),
    (['--only', '2.7'], "no thesis figure '2.7'"),
    (['--only', ','], 'at least one figure'),
])
def test_bad_input_is_one_line_on_stderr_and_exit_2(tmp_path, capsys, argv, message):
    assert main(['study', '--quick', '--out', str(tmp_path / 'out')] + argv) == 2
    err = capsys.readouterr().err
    assert message in err and len(err.strip().splitlines()) == 1
    assert not (tmp_path / 'out' / 'results.csv').exists()


@pytest.mark.parametrize('argv, message', [
    (['--jobs', 'two'], 'invalid int value'),
    (['--preset', 'fast'], 'invalid choice'),
])
def test_bad_options_are_a_one_line_usage_error_and_exit_2(tmp_path, capsys, argv, message):
    with pytest.raises(SystemExit) as stop:
        main(['study', '--quick', '--out', str(tmp_path / 'out')] + argv)
    assert stop.value.code == 2
    err = capsys.readouterr().err
    assert message in err and len(err.strip().splitlines()) == 1
    assert not (tmp_path / 'out').exists()


def test_missing_out_is_a_usage_error(capsys):
    with pytest.raises(SystemExit) as stop:
        main(['study', '--quick'])
    assert stop.value.code == 2 and '--out' in capsys.readouterr().err


def test_out_that_is_a_file_is_bad_input(tmp_path, capsys):
    target = tmp_path / 'file.txt'
    target.write_text('x')
    assert main(['study', '--quick', '--out', str(target)]) == 2
    err = capsys.readouterr().err
    assert 'not a folder' in err and len(err.strip().splitlines()) == 1


def test_report_variance_note_quotes_the_csv_standard_deviations(quick):
    rows = [r for r in csv_rows(quick['out'] / 'results.csv') if r['sweep'] == '2.2' and r['preset'] == 'thesis']
    ants = sorted({int(r['ants']) for r in rows})
    std = {a: statistics.stdev(float(r['best_steps']) for r in rows if int(r['ants']) == a) for a in ants}
    report = (quick['out'] / 'report.md').read_text()
    assert f'({std[ants[0]]:.2f} at {ants[0]} ants, {std[ants[-1]]:.2f} at {ants[-1]} ants)' in report


def test_first_best_generation_is_where_the_generation_best_first_equals_the_run_best():
    nan = float('nan')
    assert study.first_best_generation([nan, 40.0, 35.0, 36.0, 35.0]) == 2
    assert study.first_best_generation([nan, nan]) == -1


def test_first_best_generation_never_follows_the_planner_best_generation(quick):
    for row in csv_rows(quick['out'] / 'results.csv'):
        if row['found'] == 'True':
            assert 0 <= int(row['first_best_generation']) <= int(row['best_generation'])


class _Terminal:
    """A stream that says it is a terminal."""

    def __init__(self):
        self.text = ''

    def isatty(self):
        return True

    def write(self, text):
        self.text += text

    def flush(self):
        pass


def test_progress_bar_redraws_in_place_on_a_terminal_and_prints_lines_otherwise(monkeypatch):
    terminal = _Terminal()
    monkeypatch.setattr(sys, 'stderr', terminal)
    bar = ProgressBar()                 # stderr, the stream the study command draws on
    bar(0, 10)
    bar(10, 10)
    assert bar.tty and terminal.text.startswith('\r') and terminal.text.count('\n') == 1
    log = io.StringIO()
    plain = ProgressBar(log)
    for done in range(11):
        plain(done, 10)
    assert not plain.tty and '\r' not in log.getvalue() and len(log.getvalue().splitlines()) == 11
