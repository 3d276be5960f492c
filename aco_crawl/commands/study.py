"""Run the thesis's ACO parameter study (§2.6, Figures 2.2–2.15) and write results.csv, figures and report.md.

Every sweep of thesis §2.6 (ants, generations, α, β on env1–3 and the α×β grid
on env3), 10 runs per setting, under preset thesis, the improved defaults, or
both, over --jobs processes; with preset thesis also each reported setting with
one improvement at a time switched on. Progress goes to stderr. Ctrl-C stops the workers;
the runs finished so far stay in DIR/results.csv. --quick runs a small slice
(fewer values, 3 runs) in well under two minutes.
Exit status: 0 done, 2 bad input, 130 interrupted.
"""
import argparse
import os
import sys
import time

INTERRUPTED = 130
BOTH = 'both'           # --preset both: every preset of the planner


def _cores() -> int:
    """Return the cores this process may run on."""
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:          # not on Linux
        return os.cpu_count() or 1


def add_arguments(parser: argparse.ArgumentParser) -> None:
    from aco_crawl.planning.aco_choices import PRESETS

    parser.add_argument('--out', required=True, metavar='DIR', help='output folder (created if missing)')
    parser.add_argument('--quick', action='store_true',
                        help='a small slice: 3 values per sweep, 3 runs, for tests (well under 2 minutes)')
    parser.add_argument('--runs', type=int, metavar='N',
                        help='runs per setting (default 10 as in the thesis, 3 with --quick)')
    parser.add_argument('--jobs', type=int, default=_cores(), metavar='N',
                        help='worker processes (default: the number of cores)')
    parser.add_argument('--preset', choices=PRESETS + (BOTH,), default=BOTH,
                        help="planner preset: 'thesis' (the thesis's rules), 'default' (improvements on) "
                             "or 'both' (default)")
    parser.add_argument('--only', metavar='FIG[,FIG...]',
                        help='only the sweeps behind these thesis figures, e.g. 2.2,2.13')


class ProgressBar:
    """A plain-text progress bar on a stream: redrawn in place on a terminal, a line per 10% otherwise."""

    WIDTH = 30

    def __init__(self, stream=None):
        self.stream = stream if stream is not None else sys.stderr
        self.tty = hasattr(self.stream, 'isatty') and self.stream.isatty()
        self.t0 = time.perf_counter()
        self.last_draw = 0.0
        self.last_decile = -1

    def __call__(self, done: int, total: int) -> None:
        now = time.perf_counter()
        decile = 10 * done // max(total, 1)
        if self.tty:
            if done < total and now - self.last_draw < 0.1:
                return
        elif decile == self.last_decile:
            return
        self.last_draw, self.last_decile = now, decile
        elapsed = now - self.t0
        left = elapsed / done * (total - done) if done else 0.0
        filled = self.WIDTH * done // max(total, 1)
        line = (f'study [{"#" * filled}{"." * (self.WIDTH - filled)}] {done}/{total} runs '
                f'{100 * done // max(total, 1):3d}%  {elapsed:.0f} s, ~{left:.0f} s left')
        self.stream.write(('\r' + line + ('\n' if done >= total else '')) if self.tty else line + '\n')
        self.stream.flush()


def run(args) -> int:
    from pathlib import Path

    from aco_crawl.analysis import study
    from aco_crawl.commands import InputError, writable_folder

    for name in ('runs', 'jobs'):
        value = getattr(args, name)
        if value is not None and value < 1:
            raise InputError(f'--{name} must be a positive integer, not {value}')
    out = Path(args.out)
    only = [part.strip() for part in args.only.split(',') if part.strip()] if args.only else None
    if args.only is not None and not only:
        raise InputError('--only needs at least one figure number, e.g. 2.2')
    try:
        study.select_sweeps(args.quick, only)
    except ValueError as error:
        raise InputError(str(error)) from None
    writable_folder(out, f'--out {args.out}')
    presets = study.PRESET_CHOICES if args.preset == BOTH else (args.preset,)
    command = ' '.join(['aco-crawl study'] + (['--quick'] if args.quick else [])
                       + ([f'--runs {args.runs}'] if args.runs else []) + [f'--jobs {args.jobs}']
                       + ([f'--preset {args.preset}'] if args.preset != BOTH else [])
                       + ([f'--only {",".join(only)}'] if only else []) + [f'--out {args.out}'])
    try:
        summary = study.run_study(out, quick=args.quick, runs=args.runs, jobs=args.jobs, presets=presets,
                                  only=only, progress=ProgressBar(), command=command)
    except KeyboardInterrupt:
        kept = len(study.read_rows(out / 'results.csv')) if (out / 'results.csv').exists() else 0
        print(f'\ninterrupted: {kept} finished runs kept in {out / "results.csv"}', file=sys.stderr)
        return INTERRUPTED
    print(f'{summary["runs"]} runs in {summary["wall_s"]:.1f} s: {summary["csv"]}, {summary["report"]}, '
          f'{len(summary["figures"])} figure{"s" if len(summary["figures"]) != 1 else ""} in {out}')
    return 0
