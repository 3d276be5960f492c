"""A campaign's report: report.md (success rates with Wilson 95 % intervals, the failures) and its plots.

From results.csv's rows (campaign.results), written into the campaign's folder DIR:

- ``report.md``: the success rate and its interval overall and per gait, scenario
  and cell size (and per board when there are few), the outcomes, the wall and
  simulated time per crossing, and every failure with its outcome, reason, attempts
  and run folder;
- ``plots/success_by_group.png``: the rate of every group with its interval;
- ``plots/times.png``: the distribution of wall s and simulated s per crossing;
- ``plots/failed/NAME.png``: each failed crossing's board with the path taken,
  drawn from its bag by ``analysis.bag_report.plot_board`` (the first MAX_FAILED_PLOTS).

:func:`format_table` is the final table on the terminal.
"""
import statistics
import time
from pathlib import Path
from typing import Any, Dict, List, Mapping, Optional, Sequence, Tuple

from aco_crawl.campaign.results import GROUPS, Rate, by_group, is_success, rate_of

#: Failed crossings whose board is drawn with the path taken.
MAX_FAILED_PLOTS = 12
#: Boards listed one by one in the report up to this many.
MAX_BOARD_ROWS = 40
GROUP_TITLES = {'gait': 'gait', 'scenario': 'scenario', 'cell_m': 'cell size (m)', 'board': 'board'}


def _pct(value: Optional[float]) -> str:
    return '-' if value is None else f'{100 * value:.1f} %'


def _interval(rate: Rate) -> str:
    low, high = rate.interval
    return f'{100 * low:.1f}-{100 * high:.1f} %'


def group_lines(rows: Sequence[Mapping[str, Any]], keys: Sequence[str] = GROUPS) -> List[Tuple[str, str, Rate]]:
    """Return (group, value, Rate) for every value of every group key, overall first."""
    lines = [('all', '', rate_of(rows))]
    for key in keys:
        for value, rate in by_group(rows, key).items():
            lines.append((key, value, rate))
    return lines


def format_table(rows: Sequence[Mapping[str, Any]]) -> str:
    """Return the final table: successes, rate and Wilson 95 % interval overall and per group."""
    lines = [f'{"group":10s} {"value":24s} {"n":>5s} {"ok":>5s} {"rate":>8s}  {"95 % CI (Wilson)":>16s}']
    for key, value, rate in group_lines(rows):
        lines.append(f'{key:10s} {value[:24]:24s} {rate.n:5d} {rate.successes:5d} {_pct(rate.rate):>8s}  '
                     f'{_interval(rate):>16s}')
    return '\n'.join(lines)


def _stats(values: Sequence[float]) -> str:
    if not values:
        return '-'
    return (f'median {statistics.median(values):.1f}, mean {statistics.fmean(values):.1f}, '
            f'min {min(values):.1f}, max {max(values):.1f}')


def _relative(path: Optional[str], out: Path) -> str:
    if not path:
        return '-'
    try:
        return str(Path(path).resolve().relative_to(out.resolve()))
    except ValueError:
        return path


def write_report(out: Path, rows: Sequence[Mapping[str, Any]], meta: Optional[Mapping[str, Any]] = None,
                 plots: bool = True) -> Path:
    """Write DIR/report.md (and its plots unless ``plots`` is False) from the rows; return its path."""
    out = Path(out)
    meta = dict(meta or {})
    drawn = write_plots(out, rows) if plots else {}
    overall = rate_of(rows)
    text = ['# Campaign report', '',
            f'{overall.n} crossings, written {time.strftime("%Y-%m-%d %H:%M")}'
            + ''.join(f'; {key} {value}' for key, value in meta.items()) + '.', '',
            f'**Success (REACHED): {overall.text()}.** The interval is Wilson\'s 95 % score interval; every '
            'outcome but REACHED is a failure.', '']
    keys = list(GROUPS) + (['board'] if len({r['board'] for r in rows}) <= MAX_BOARD_ROWS else [])
    text += ['| group | value | crossings | successes | rate | 95 % interval |', '|---|---|---:|---:|---:|---|']
    for key, value, rate in group_lines(rows, keys):
        text.append(f'| {GROUP_TITLES.get(key, key)} | {value} | {rate.n} | {rate.successes} | {_pct(rate.rate)} | '
                    f'{_interval(rate)} |')
    outcomes: Dict[str, int] = {}
    for row in rows:
        outcomes[row['outcome']] = outcomes.get(row['outcome'], 0) + 1
    text += ['', '## Outcomes', '', ', '.join(f'{name} {count}' for name, count in sorted(outcomes.items())) or '-']
    walls = [r['wall_s'] for r in rows if r.get('wall_s') is not None]
    sims = [r['sim_s'] for r in rows if r.get('sim_s') is not None]
    retried = [r for r in rows if (r.get('attempts') or 1) > 1]
    text += ['', '## Time per crossing', '', f'- wall s: {_stats(walls)}; total {sum(walls):.0f} s',
             f'- simulated s: {_stats(sims)}; total {sum(sims):.0f} s',
             f'- crossings run more than once (a worker died, or the crossing could not run): {len(retried)}']
    if 'times' in drawn:
        text += ['', f'![wall and simulated s]({drawn["times"]})']
    if 'success' in drawn:
        text += ['', f'![success by group]({drawn["success"]})']
    failures = [r for r in rows if not is_success(r['outcome'])]
    text += ['', f'## Failures ({len(failures)})', '']
    if failures:
        text += ['| crossing | outcome | attempts | reason | run folder |', '|---|---|---:|---|---|']
        for row in failures:
            reason = str(row.get('reason') or '').replace('|', '/').replace('\n', ' ')
            text.append(f'| {row["name"]} | {row["outcome"]} | {row.get("attempts") or 1} | {reason} | '
                        f'{_relative(row.get("dir"), out)} |')
        for name, image in drawn.get('failed', {}).items():
            text += ['', f'### {name}', '', f'![{name}: the board and the path taken]({image})']
    else:
        text.append('None.')
    path = out / 'report.md'
    path.write_text('\n'.join(text) + '\n')
    return path


def write_plots(out: Path, rows: Sequence[Mapping[str, Any]]) -> Dict[str, Any]:
    """Draw the plots into DIR/plots; return {'success', 'times': relative path, 'failed': {name: path}}."""
    if not rows:
        return {}
    import matplotlib
    matplotlib.use('Agg')
    import matplotlib.pyplot as plt
    folder = Path(out) / 'plots'
    folder.mkdir(parents=True, exist_ok=True)
    drawn: Dict[str, Any] = {}
    lines = group_lines(rows)
    fig, ax = plt.subplots(figsize=(max(6.0, 0.7 * len(lines) + 2), 4.5))
    labels = [f'{k}\n{v}' if v else k for k, v, _ in lines]
    rates = [r.rate or 0.0 for _, _, r in lines]
    low = [r.rate - r.interval[0] if r.rate is not None else 0.0 for _, _, r in lines]
    high = [r.interval[1] - r.rate if r.rate is not None else 0.0 for _, _, r in lines]
    ax.bar(range(len(lines)), rates, color=['tab:blue'] + ['tab:green'] * (len(lines) - 1), alpha=0.8)
    ax.errorbar(range(len(lines)), rates, yerr=[low, high], fmt='none', ecolor='k', capsize=4)
    for i, (_, _, r) in enumerate(lines):
        ax.text(i, 1.02, f'{r.successes}/{r.n}', ha='center', fontsize=8)
    ax.set_xticks(range(len(lines)), labels, fontsize=8)
    ax.set_ylim(0, 1.1)
    ax.set_ylabel('success rate (REACHED), Wilson 95 % interval')
    ax.set_title(f'{len(rows)} crossings')
    fig.tight_layout()
    fig.savefig(folder / 'success_by_group.png', dpi=100)
    plt.close(fig)
    drawn['success'] = 'plots/success_by_group.png'
    walls = [r['wall_s'] for r in rows if r.get('wall_s') is not None]
    sims = [r['sim_s'] for r in rows if r.get('sim_s') is not None]
    if walls or sims:
        fig, axes = plt.subplots(1, 2, figsize=(10, 4))
        for ax, values, what in ((axes[0], walls, 'wall s'), (axes[1], sims, 'simulated s')):
            if values:
                ax.hist(values, bins=min(20, max(len(values), 1)), color='tab:blue', alpha=0.8)
            ax.set_xlabel(f'{what} per crossing')
            ax.set_ylabel('crossings')
        fig.tight_layout()
        fig.savefig(folder / 'times.png', dpi=100)
        plt.close(fig)
        drawn['times'] = 'plots/times.png'
    failed: Dict[str, str] = {}
    for row in [r for r in rows if not is_success(r['outcome'])][:MAX_FAILED_PLOTS]:
        image = _failed_board(folder / 'failed', row)
        if image is not None:
            failed[row['name']] = str(image.relative_to(Path(out)))
    if failed:
        drawn['failed'] = failed
    return drawn


def _failed_board(folder: Path, row: Mapping[str, Any]) -> Optional[Path]:
    """Draw a failed crossing's board and path from its bag; None when it has no readable bag."""
    from aco_crawl.analysis.bag_report import load_run, plot_board
    from aco_crawl.bag import BagError
    bag = Path(row.get('dir') or '') / 'bag'
    if not row.get('dir') or not bag.is_dir():
        return None
    folder.mkdir(parents=True, exist_ok=True)
    image = folder / f'{row["name"]}.png'
    try:
        plot_board(load_run(bag), image)
    except (BagError, OSError, ValueError, IndexError):
        return None
    return image
