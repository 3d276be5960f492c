"""A campaign's crossings from its specs: boards (files, folders, names, a generator) x scenarios x gaits x seeds.

A board spec is one of

- a board file (a text map or a map_server YAML) or a name in config/boards (``board8``);
- a folder: every board file in it (``*.txt``, ``*.yaml``, ``*.yml``), by name;
- the generator ``random:WxH:K:N``: N random W x H boards with K obstacles, start
  lower-left (0, 0), goal upper-right (W - 1, H - 1), board k drawn with
  ``random.Random(BOARD_SEED + k)`` and drawn again until the goal is reachable under
  the robot's move rules (strict corners, 90 degree heading limit, heading east at the
  start: ``planning.exact``). ``random:8x8:5:N`` gives bench/bench_crossing.py's boards.

:func:`expand` checks every combination as a crossing would (``crossing.resolve_crossing``:
BoardError with one line, before anything starts) and returns one :class:`Task` per
crossing, named ``BOARD[-SCENARIO]-GAIT-cCELL-sSEED`` (DIR/runs/NAME holds its artefacts).
A scenario whose ``map:`` names another board is not combined with that board.
No rclpy and no Dask here.
"""
import random
import re
from dataclasses import asdict, dataclass, field, replace
from pathlib import Path
from typing import Any, Dict, Iterable, List, Optional, Sequence, Tuple

from aco_crawl.crossing import CROSSING_CELL_M, BoardError, resolve_crossing
from aco_crawl.planning.board import YAML_SUFFIXES
from aco_crawl.planning.grid import MapError

#: Random board k is drawn with random.Random(BOARD_SEED + k) (bench/bench_crossing.py's boards since issue 9).
BOARD_SEED = 1000
#: The generator's spec: random:WxH:K:N.
GENERATOR = re.compile(r'^random:(\d+)x(\d+):(\d+):(\d+)$')
#: Files of a folder that are boards.
BOARD_SUFFIXES = ('.txt',) + YAML_SUFFIXES
#: Wall s a crossing may take before it ends TIMED_OUT (an 8x8 board takes 2-5 minutes of one core).
DEFAULT_TIMEOUT_S = 600.0
#: The heading limit (degrees) and corner rule the generator checks a board's goal against.
HEADING_LIMIT_DEG, CORNER_RULE = 90.0, 'strict'


@dataclass(frozen=True)
class Task:
    """One crossing of a campaign, as plain data (it crosses to a Dask worker as :meth:`to_dict`).

    ``board`` and ``scenario`` are names (config/boards, config/scenarios) or absolute
    paths; ``board_text`` and ``scenario_text`` carry a file's content to a worker on
    which the path does not exist. ``gait`` None is params.yaml's. ``repeatable`` is
    passed to CrossingRun (campaign.run.cross).
    ``extra`` is for a task function other than campaign.run.cross (the benchmark's).
    """

    name: str
    board: str
    board_label: str
    seed: int = 0
    scenario: Optional[str] = None
    gait: Optional[str] = None
    cell: float = CROSSING_CELL_M
    timeout_s: float = DEFAULT_TIMEOUT_S
    board_text: Optional[str] = None
    scenario_text: Optional[str] = None
    repeatable: bool = False
    extra: Dict[str, Any] = field(default_factory=dict)

    @property
    def scenario_label(self) -> str:
        return scenario_label(self.scenario)

    @property
    def gait_label(self) -> str:
        return self.gait or default_gait()

    def to_dict(self) -> Dict[str, Any]:
        return asdict(self)

    @classmethod
    def from_dict(cls, values: Dict[str, Any]) -> 'Task':
        return cls(**values)


def scenario_label(scenario: Optional[str]) -> str:
    """Return the name a scenario goes by in names, rows and groups ('none' for no scenario)."""
    if not scenario:
        return 'none'
    name = Path(scenario).name
    return name[:-5] if name.endswith('.yaml') else name


def default_gait() -> str:
    """Return cpg_gait's gait as config/params.yaml sets it (the gait of a crossing given none)."""
    import yaml

    from aco_crawl.paths import config_dir
    try:
        params = yaml.safe_load((config_dir() / 'params.yaml').read_text())
        return str(params['cpg_gait']['ros__parameters']['gait'])
    except (OSError, KeyError, TypeError):
        return 'trot'


# --- the generator -----------------------------------------------------------------------------
def random_board(k: int, width: int = 8, height: int = 8, obstacles: int = 5):
    """Return (grid, obstacles, optimum moves, boards refused) of random board ``k``: solvable from heading east.

    ``random.Random(BOARD_SEED + k)`` samples ``obstacles`` cells other than start (0, 0)
    and goal (width - 1, height - 1), again until ``planning.exact`` finds the goal
    reachable under strict corners and a 90 degree heading limit from heading east.
    """
    import numpy as np

    from aco_crawl.planning.exact import optimum_steps
    from aco_crawl.planning.grid import Grid, MoveRules
    start, goal = (0, 0), (width - 1, height - 1)
    rules = MoveRules(CORNER_RULE, HEADING_LIMIT_DEG)
    rng = random.Random(BOARD_SEED + k)
    cells = [(x, y) for y in range(height) for x in range(width) if (x, y) not in (start, goal)]
    refused = 0
    while True:
        drawn = sorted(rng.sample(cells, obstacles))
        occ = np.zeros((height, width), dtype=bool)
        for x, y in drawn:
            occ[y, x] = True
        grid = Grid(occ, start=start, goal=goal)
        optimum = optimum_steps(grid, start, goal, rules, start_heading_deg=0.0)
        if optimum is not None:
            return grid, drawn, optimum, refused
        refused += 1


def random_board_text(k: int, width: int = 8, height: int = 8, obstacles: int = 5) -> str:
    """Return random board ``k`` as a text map, with a comment line saying what it is."""
    grid, _, optimum, _ = random_board(k, width, height, obstacles)
    return (f'; random {width}x{height} board {k} (seed {BOARD_SEED + k}), {obstacles} obstacles, '
            f'optimum {optimum} moves\n' + grid.to_text())


def parse_generator(spec: str) -> Optional[Tuple[int, int, int, int]]:
    """Return (width, height, obstacles, count) of a ``random:WxH:K:N`` spec, None if it is not one.

    BoardError for a generator spec whose numbers cannot make boards.
    """
    if not spec.startswith('random:'):
        return None
    match = GENERATOR.match(spec)
    if not match:
        raise BoardError(f'{spec}: a generator is random:WxH:K:N (e.g. random:8x8:5:20)')
    width, height, obstacles, count = (int(v) for v in match.groups())
    if width < 2 or height < 2:
        raise BoardError(f'{spec}: a board needs at least 2x2 cells')
    if obstacles > width * height - 2:
        raise BoardError(f'{spec}: {obstacles} obstacles do not fit in {width}x{height} cells beside start and goal')
    if obstacles > (width * height - 2) // 2:
        raise BoardError(f'{spec}: at most {(width * height - 2) // 2} obstacles on {width}x{height} '
                         'cells (more leave few boards with a way through)')
    if count < 1:
        raise BoardError(f'{spec}: N must be at least 1')
    return width, height, obstacles, count


# --- boards ----------------------------------------------------------------------------------
@dataclass(frozen=True)
class Board:
    """A board of a campaign: its label, what a crossing loads (a name or an absolute path), its text."""

    label: str
    board: str
    text: Optional[str] = None


def boards_of(spec: str, boards_dir: Optional[Path] = None) -> List[Board]:
    """Return the boards of one spec (a file, a folder, a name in config/boards or a generator).

    A generator's boards are written as text maps into ``boards_dir`` (the campaign's
    DIR/boards). BoardError with one line for a spec that gives no board.
    """
    from aco_crawl.paths import board_path
    generator = parse_generator(spec)
    if generator is not None:
        width, height, obstacles, count = generator
        if boards_dir is None:
            raise BoardError(f'{spec}: a generator needs a folder for its boards')
        boards_dir.mkdir(parents=True, exist_ok=True)
        out = []
        for k in range(count):
            label = f'random{width}x{height}_{obstacles}-{k}'
            path = boards_dir / f'{label}.txt'
            text = random_board_text(k, width, height, obstacles)
            if not path.is_file() or path.read_text() != text:
                path.write_text(text)
            out.append(Board(label, str(path.resolve()), text))
        return out
    path = Path(spec)
    if path.is_dir():
        files = sorted(p for p in path.iterdir() if p.is_file() and p.suffix.lower() in BOARD_SUFFIXES)
        if not files:
            raise BoardError(f'{spec}: a folder without boards (*.txt, *.yaml)')
        return [_board_file(p) for p in files]
    if path.is_file():
        return [_board_file(path)]
    if board_path(spec).is_file():
        return [Board(Path(spec).stem, spec)]                # a name: it resolves on every worker
    raise BoardError(f'{spec}: neither a board file, a folder of boards, a board in config/boards '
                     'nor a generator random:WxH:K:N')


def _board_file(path: Path) -> Board:
    """Return a board file's Board: a text map carries its text, a YAML map its path only."""
    text = None if path.suffix.lower() in YAML_SUFFIXES else path.read_text()
    return Board(path.stem, str(path.resolve()), text)


def _scenario_map(scenario: str) -> Optional[Path]:
    """Return the board a scenario was written for (its ``map:``), None when it names none."""
    from aco_crawl.paths import board_path
    from aco_crawl.planning.scenario import load_scenario, scenario_path
    try:
        events = load_scenario(scenario_path(scenario))
    except MapError as error:
        raise BoardError(str(error)) from None
    if events.map is None:
        return None
    return (Path(events.map) if Path(events.map).is_file() else board_path(events.map)).resolve()


def _scenario_ref(scenario: str) -> Tuple[str, Optional[str]]:
    """Return (what a crossing loads, the file's text or None) of a scenario: a name stays a name."""
    from aco_crawl.paths import config_dir
    path = Path(scenario)
    if path.is_file() and path.resolve().parent != (config_dir() / 'scenarios').resolve():
        return str(path.resolve()), path.read_text()
    return scenario, None


# --- the expansion -------------------------------------------------------------------------------
def expand(specs: Sequence[str], seeds: int = 1, scenarios: Sequence[str] = (), gaits: Sequence[str] = (),
           cells: Sequence[float] = (CROSSING_CELL_M,), timeout_s: float = DEFAULT_TIMEOUT_S,
           boards_dir: Optional[Path] = None, repeatable: bool = False) -> List[Task]:
    """Return the campaign's tasks: every board x scenario x gait x cell x seed 0..seeds-1, checked.

    No scenario means one crossing without one; no gait, params.yaml's. A scenario
    written for another board (its ``map:``) is not combined with it; one that fits
    none of the boards is a BoardError, as is any board, cell or scenario a crossing
    would refuse (``crossing.resolve_crossing``), or a gait cpg_gait does not know.
    """
    from aco_crawl.locomotion.cpg import GAITS
    if seeds < 1:
        raise BoardError(f'--seeds must be at least 1, not {seeds}')
    if not specs:
        raise BoardError('no board: give a board file, a folder, a name in config/boards or random:WxH:K:N')
    for gait in gaits:
        if gait not in GAITS:
            raise BoardError(f'unknown gait {gait!r}: one of {", ".join(GAITS)}')
    boards = [board for spec in specs for board in boards_of(spec, boards_dir)]
    boards = _unique_labels(boards)
    scenario_maps = {s: _scenario_map(s) for s in scenarios}
    tasks: List[Task] = []
    used = {s: False for s in scenarios}
    for board in boards:
        board_file = _resolved_board(board.board)
        for scenario in list(scenarios) or [None]:
            if scenario is not None and scenario_maps[scenario] not in (None, board_file):
                continue
            for cell in cells:
                try:
                    resolve_crossing(board.board, scenario=scenario, cell=cell)
                except BoardError as error:
                    raise BoardError(f'{board.label}: {error}' if board.label not in str(error) else str(error)) \
                        from None
                if scenario is not None:
                    used[scenario] = True
                ref, text = _scenario_ref(scenario) if scenario else (None, None)
                for gait in list(gaits) or [None]:
                    for seed in range(seeds):
                        task = Task('', board.board, board.label, seed, ref, gait, float(cell), timeout_s,
                                    board.text, text, repeatable)
                        tasks.append(replace(task, name=task_name(task)))
    unused = [s for s, fits in used.items() if not fits]
    if unused:
        raise BoardError(f'scenario {unused[0]} was written for {scenario_maps[unused[0]].stem}, '
                         'which is not among the boards')
    return tasks


def _resolved_board(board: str) -> Path:
    from aco_crawl.planning.board import map_file
    return map_file(board).resolve()


def _unique_labels(boards: Iterable[Board]) -> List[Board]:
    """Return the boards once each, a second board of one name labelled -2, a third -3 ..."""
    out: List[Board] = []
    seen: Dict[str, str] = {}
    for board in boards:
        if any(b.board == board.board for b in out):
            continue
        label, n = board.label, 1
        while label in seen:
            n += 1
            label = f'{board.label}-{n}'
        seen[label] = board.board
        out.append(replace(board, label=label))
    return out


def task_name(task: Task) -> str:
    """Return the crossing's name: ``BOARD[-SCENARIO]-GAIT-cCELL-sSEED``, safe as a folder name."""
    parts = [task.board_label] + ([task.scenario_label] if task.scenario else []) \
        + [task.gait_label, f'c{task.cell:g}', f's{task.seed}']
    return re.sub(r'[^A-Za-z0-9_.+-]', '_', '-'.join(parts))
