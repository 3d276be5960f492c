"""The design of the thesis's ACO parameter study (§2.6): environments, sweeps, figures, claims and runs.

Thesis §2.6 runs the colony on three 18×18 environments (start top left, goal
bottom right), 10 runs per setting, and plots the solution length against the
number of ants, the number of generations, α and β, one figure per sweep. The
text gives each sweep's environment and fixed values; the figures' x values are
not in the text, so the values below are chosen to span what the text discusses
(up to 200 ants and 200 generations, "α, β bigger than 1", 1 ≤ α, β ≤ 4).

* ``sweeps`` / ``FIGURES``: one sweep per thesis figure (Fig. 2.4 plots the
  standard deviation of Fig. 2.2's runs, so it shares that sweep).
* ``THESIS_CLAIMS``: the results the thesis text reports; under preset thesis
  the setting of each is also run with one improvement at a time switched back on
  (sweep label ``<figure>+<improvement>``), so the report can say which
  improvement closes the gap to the optimum.
* ``tasks``: every (sweep point, preset, run) of the study, seed = run index.

The study uses the default ``grid.MoveRules()`` (strict corner rule, 90° turn
limit); the presets only switch the planner's improvements (aco.THESIS_OVERRIDES).
"""
from __future__ import annotations

import itertools
from dataclasses import dataclass
from typing import Dict, List, Optional, Sequence, Tuple

from aco_crawl.planning.aco import AcoParams
from aco_crawl.planning.grid import MoveRules

ENVIRONMENTS = ('env1', 'env2', 'env3')
PRESET_CHOICES = ('thesis', 'default')   # aco.PRESETS in the study's order, the thesis first
THESIS_RUNS = 10          # §2.6: "for each set of parameters values we performed 10 different runs"
QUICK_RUNS = 3
RULES = MoveRules()       # the study's move rules: the robot's defaults

# x values of the sweeps (full study / --quick)
ANTS = (5, 10, 20, 50, 100, 150, 200)
GENERATIONS = (10, 20, 30, 50, 80, 100, 150, 200)
FACTORS = (0.0, 0.5, 1.0, 2.0, 3.0, 4.0, 5.0)            # α or β
GRID_FACTORS = (1.0, 2.0, 3.0, 4.0)                      # Fig. 2.14: 1 ≤ α, β ≤ 4
GRID_GENERATIONS = (10, 20, 50, 100)                     # Fig. 2.14: "for increasing number of generations"
QUICK = {'ants': (5, 20, 50), 'generations': (10, 20, 40), 'factors': (0.5, 1.0, 3.0),
         'grid_factors': (1.0, 2.0), 'grid_generations': (10, 40)}


@dataclass(frozen=True)
class Sweep:
    """The runs behind one thesis figure: a product of axes on one environment, other values fixed."""

    figure: str                                    # thesis figure number, '2.2'
    env: str
    caption: str                                   # the thesis caption, shortened
    axes: Tuple[Tuple[str, Tuple[float, ...]], ...]
    fixed: Tuple[Tuple[str, float], ...]

    @property
    def parameter(self) -> str:
        """Return the parameter on the x axis, the first axis."""
        return self.axes[0][0]

    def points(self) -> List[Dict[str, float]]:
        """Return the AcoParams overrides of every setting, axes varied, in a fixed order."""
        names = [name for name, _ in self.axes]
        out = []
        for combo in itertools.product(*(values for _, values in self.axes)):
            point = dict(self.fixed)
            point.update(zip(names, combo))
            out.append({k: (int(v) if k in ('ants', 'generations') else float(v)) for k, v in point.items()})
        return out

    def describe_fixed(self) -> str:
        return ', '.join(f'{SYMBOLS.get(k, k)} = {number_text(v)}' for k, v in self.fixed)


@dataclass(frozen=True)
class Figure:
    """One thesis figure: which sweep it plots and how ('mean', 'std' or 'grid')."""

    number: str
    sweep: str
    kind: str
    caption: str

    @property
    def filename(self) -> str:
        return f'fig{self.number.replace(".", "_")}.png'


SYMBOLS = {'ants': 'ants', 'generations': 'generations', 'alpha': 'α', 'beta': 'β'}
AXIS_LABELS = {'ants': 'ants per generation', 'generations': 'generations',
               'alpha': 'α (pheromone factor)', 'beta': 'β (heuristic factor)'}


def number_text(value: float) -> str:
    """Return a parameter value as the report and the figures print it: 2, 0.5, 100."""
    return f'{value:g}'


def sweeps(quick: bool = False) -> List[Sweep]:
    """Return the sweeps of thesis §2.6, one per figure, with the fixed values the text gives."""
    q = QUICK if quick else {'ants': ANTS, 'generations': GENERATIONS, 'factors': FACTORS,
                             'grid_factors': GRID_FACTORS, 'grid_generations': GRID_GENERATIONS}
    one = 1.0
    return [
        # §2.6.1 environment 1
        Sweep('2.2', 'env1', 'increasing ants', (('ants', q['ants']),),
              (('generations', 50), ('alpha', one), ('beta', one))),
        Sweep('2.3', 'env1', 'increasing generations', (('generations', q['generations']),),
              (('ants', 20), ('alpha', one), ('beta', one))),
        Sweep('2.5', 'env1', 'various values of α', (('alpha', q['factors']),),
              (('ants', 20), ('generations', 100), ('beta', one))),
        Sweep('2.6', 'env1', 'various values of β', (('beta', q['factors']),),
              (('ants', 20), ('generations', 100), ('alpha', one))),
        # §2.6.2 environment 2
        Sweep('2.8', 'env2', 'increasing generations, 20 ants', (('generations', q['generations']),),
              (('ants', 20), ('alpha', one), ('beta', one))),
        Sweep('2.9', 'env2', 'increasing generations, 100 ants', (('generations', q['generations']),),
              (('ants', 100), ('alpha', one), ('beta', one))),
        Sweep('2.10', 'env2', 'different values of α', (('alpha', q['factors']),),
              (('ants', 20), ('generations', 50), ('beta', one))),
        Sweep('2.11', 'env2', 'different values of β', (('beta', q['factors']),),
              (('ants', 20), ('generations', 50), ('alpha', one))),
        # §2.6.3 environment 3
        Sweep('2.13', 'env3', 'increasing generations, 100 ants', (('generations', q['generations']),),
              (('ants', 100), ('alpha', one), ('beta', one))),
        Sweep('2.14', 'env3', 'combinations of α and β, 20 ants',
              (('alpha', q['grid_factors']), ('beta', q['grid_factors']), ('generations', q['grid_generations'])),
              (('ants', 20),)),
        # the text gives no fixed values for Fig. 2.15: those of Fig. 2.13 and §2.6.4's 100 generations
        Sweep('2.15', 'env3', 'increasing ants (best of the runs)', (('ants', q['ants']),),
              (('generations', 100), ('alpha', one), ('beta', one))),
    ]


FIGURES = (
    Figure('2.2', '2.2', 'mean', 'Increasing ants at the first environment'),
    Figure('2.3', '2.3', 'mean', 'Increasing generations at the first environment'),
    Figure('2.4', '2.2', 'std', 'Variance of the solution found for increasing ants at the first environment'),
    Figure('2.5', '2.5', 'mean', 'Solutions found for various values of alpha at the first environment'),
    Figure('2.6', '2.6', 'mean', 'Solutions found for various values of beta at the first environment'),
    Figure('2.8', '2.8', 'mean', 'Length of solutions for increasing generations, 20 ants, environment 2'),
    Figure('2.9', '2.9', 'mean', 'Length of solutions for increasing generations, 100 ants, environment 2'),
    Figure('2.10', '2.10', 'mean', 'Length of solutions for different values of alpha, environment 2'),
    Figure('2.11', '2.11', 'mean', 'Length of solutions for different values of beta, environment 2'),
    Figure('2.13', '2.13', 'mean', 'Length of solutions for increasing generations, 100 ants, environment 3'),
    Figure('2.14', '2.14', 'grid', 'Different combinations of alpha and beta, environment 3'),
    Figure('2.15', '2.15', 'mean', 'Length of solutions for increasing ants, environment 3'),
)


@dataclass(frozen=True)
class Claim:
    """A result the thesis text reports, and the sweep point it belongs to (the last x value)."""

    env: str
    figure: str
    thesis_steps: float
    quote: str


# Thesis §2.6: the optimal path lengths (steps) of environments 1-3, which the boards reproduce.
THESIS_OPTIMA = {'env1': 21, 'env2': 32, 'env3': 34}

# What thesis §2.6 reports in its text (the plateau of each curve, read at its largest x value).
THESIS_CLAIMS = (
    Claim('env1', '2.2', 28, '"it nearly stabilizes to 28 steps" (50 generations, α = β = 1)'),
    Claim('env1', '2.3', 30, '"it stabilizes at almost 30 steps" (20 ants, α = β = 1)'),
    Claim('env2', '2.8', 47, '"it stabilizes at about 47 steps" (20 ants)'),
    Claim('env2', '2.9', 41, '"a better solution of almost 41 steps" (100 ants)'),
    Claim('env3', '2.13', 40, '"a relatively good solution (around 40 steps)" (100 ants)'),
)


@dataclass(frozen=True)
class Task:
    order: int
    sweep: str
    env: str
    preset: str
    point: Tuple[Tuple[str, float], ...]
    run: int

    @property
    def seed(self) -> int:
        return self.run

    def params(self) -> AcoParams:
        return AcoParams.from_preset(self.preset, **dict(self.point))


# Ablation at each reported setting and at the same setting cut to EARLY_GENERATIONS
# generations (how fast, not only how far): the thesis rules with one improvement switched
# on, and the defaults with one switched off.
NONE, ALL = 'none', 'all'           # variants: the thesis rules as they are / every improvement (defaults)
OFF = '-'                           # '-<improvement>': the defaults with that improvement off
EARLY_GENERATIONS = 20


def improvements() -> Tuple[str, ...]:
    """Return the planner switches preset thesis turns off (aco.THESIS_OVERRIDES)."""
    return AcoParams.improvement_fields()


def one_on_variants() -> Tuple[str, ...]:
    return (NONE,) + improvements() + (ALL,)


def one_off_variants() -> Tuple[str, ...]:
    return (ALL,) + tuple(OFF + name for name in improvements())


def ablation_variants(presets: Sequence[str] = PRESET_CHOICES) -> Tuple[str, ...]:
    """Return the ablation variants the presets allow.

    The thesis rules and each improvement on over them (preset thesis), the defaults
    and each improvement off (preset default).
    """
    out: Tuple[str, ...] = ()
    if 'thesis' in presets:
        out += (NONE,) + improvements()
    if 'default' in presets:
        out += one_off_variants()
    return out


def variant_params(variant: str) -> Tuple[str, dict]:
    """(preset, overrides) of an ablation variant."""
    if variant in (NONE, ALL):
        return ('thesis' if variant == NONE else 'default'), {}
    if variant.startswith(OFF):
        name = variant[len(OFF):]
        return 'default', {name: getattr(AcoParams.from_preset('thesis'), name)}
    return 'thesis', {variant: getattr(AcoParams(), variant)}


def ablation_label(figure: str, variant: str, early: bool = False) -> str:
    """Return the sweep label of an ablation run: '<figure>+<variant>', '<figure>@<generations>+<variant>'."""
    return f'{figure}{f"@{EARLY_GENERATIONS}" if early else ""}+{variant}'


def ablation_budgets(point: dict) -> Tuple[bool, ...]:
    """Return (False,) or (False, True): the reported setting, and its early cut if it runs longer."""
    return (False, True) if point['generations'] > EARLY_GENERATIONS else (False,)


def tasks(selected: Sequence[Sweep], presets: Sequence[str], runs: int) -> List[Task]:
    """Every run of the study, in report order.

    The setting of each thesis claim in ``selected`` is also run under every
    ablation variant the presets allow (``ablation_variants``), at the reported
    generations and cut to EARLY_GENERATIONS.
    """
    out: List[Task] = []

    def add(label: str, env: str, preset: str, point: dict) -> None:
        for run in range(runs):
            out.append(Task(len(out), label, env, preset, tuple(point.items()), run))

    for sweep in selected:
        for preset in presets:
            for point in sweep.points():
                add(sweep.figure, sweep.env, preset, point)
    named = {s.figure: s for s in selected}
    for claim in THESIS_CLAIMS:
        if claim.figure not in named:
            continue
        last = named[claim.figure].points()[-1]
        for early in ablation_budgets(last):
            point = dict(last, generations=EARLY_GENERATIONS) if early else last
            for variant in ablation_variants(presets):
                preset, switch = variant_params(variant)
                add(ablation_label(claim.figure, variant, early), claim.env, preset, dict(point, **switch))
    return out


_GRIDS: Dict[str, object] = {}
_OPTIMA: Dict[str, int] = {}


def board(env: str):
    """Return the environment's grid (loaded once per process)."""
    if env not in _GRIDS:
        from aco_crawl.paths import board_path
        from aco_crawl.planning.grid import load_map
        _GRIDS[env] = load_map(board_path(env))
    return _GRIDS[env]


def optimum(env: str) -> int:
    """Return the fewest moves from S to G under the study's move rules (exact search)."""
    if env not in _OPTIMA:
        from aco_crawl.planning.exact import optimum_steps
        grid = board(env)
        _OPTIMA[env] = optimum_steps(grid, grid.start, grid.goal, RULES)
    return _OPTIMA[env]


def select_sweeps(quick: bool, only: Optional[Sequence[str]] = None) -> List[Sweep]:
    """Return the sweeps to run: all, or those behind the figures named in ``only`` ('2.4' runs sweep 2.2)."""
    every = sweeps(quick)
    if not only:
        return every
    known = {f.number: f.sweep for f in FIGURES}
    unknown = [n for n in only if n not in known]
    if unknown:
        raise ValueError(f'no thesis figure {unknown[0]!r} in the study (figures: {", ".join(known)})')
    wanted = {known[n] for n in only}
    return [s for s in every if s.figure in wanted]
