"""Plan a path on a map with the ant colony (thesis chapter 2) and print it.

MAP is a text map (. free, # obstacle, S start, G goal; first line = top row), a
map_server YAML, or the name of a board in config/boards (board8, env3), as for
``aco-crawl demo --board`` and ``grid_publisher map:=``. Cells are X,Y with X the column and Y the row from the bottom.
Without --json the map is printed with the path drawn as * and a summary line.
Exit status: 0 path found, 3 no path, 2 bad input.
"""
import argparse

from aco_crawl.commands import cell_arg, finite_arg

NO_PATH = 3


def _count(text: str) -> int:
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f'not an integer: {text!r}') from None
    if value <= 0:
        raise argparse.ArgumentTypeError(f'must be a positive integer, not {value}')
    return value


def add_arguments(parser: argparse.ArgumentParser) -> None:
    from aco_crawl.planning.aco_choices import OBJECTIVES, PRESETS
    from aco_crawl.planning.grid import CORNER_RULES, DEFAULT_MAX_TURN_DEG

    parser.add_argument('map', metavar='MAP', help='text map or map_server YAML, or a board name in config/boards')
    parser.add_argument('--start', type=cell_arg, metavar='X,Y', help='start cell (default: the S marker)')
    parser.add_argument('--goal', type=cell_arg, metavar='X,Y', help='goal cell (default: the G marker)')
    parser.add_argument('--seed', type=int, default=0, metavar='N', help='random seed (default 0)')
    parser.add_argument('--ants', type=_count, metavar='N', help='ants per generation (default 100)')
    parser.add_argument('--generations', type=_count, metavar='N', help='generations (default 100)')
    parser.add_argument('--alpha', type=finite_arg, metavar='A', help='pheromone factor α (default 2)')
    parser.add_argument('--beta', type=finite_arg, metavar='B', help='heuristic factor β (default 1)')
    parser.add_argument('--q0', type=finite_arg, metavar='Q', help='greedy-choice probability q0 (default 0.5)')
    parser.add_argument('--rho', type=finite_arg, metavar='R', help='evaporation factor ρ (default 0.1)')
    parser.add_argument('--tau0', type=finite_arg, metavar='T', help='initial pheromone τ0 (default 10)')
    parser.add_argument('--corner-rule', choices=CORNER_RULES, default=CORNER_RULES[0],
                        help='diagonal past an obstacle: strict refuses if either side is one, '
                             'seed only if both are (default strict)')
    parser.add_argument('--max-turn', type=finite_arg, default=DEFAULT_MAX_TURN_DEG, metavar='DEG',
                        help=f'largest turn per step in degrees (default {DEFAULT_MAX_TURN_DEG:g}: '
                             'not the 3 squares behind)')
    parser.add_argument('--start-heading', type=finite_arg, metavar='DEG',
                        help='heading at the start, degrees counter-clockwise from +x (default: any)')
    parser.add_argument('--objective', choices=OBJECTIVES, default=OBJECTIVES[0],
                        help='minimise the number of moves (thesis) or the Euclidean length')
    parser.add_argument('--time-limit', type=finite_arg, metavar='S', help='planning time limit in seconds')
    parser.add_argument('--preset', choices=PRESETS, default=PRESETS[0],
                        help="'thesis' switches every improvement over the thesis off")
    parser.add_argument('--json', action='store_true', help='print one JSON object instead of the map')
    parser.add_argument('--plot', metavar='PNG', help='also draw the map with the path, the colony\'s pheromone '
                                                      'and the convergence history into this PNG file')


OVERRIDES = {'ants': 'ants', 'generations': 'generations', 'alpha': 'alpha', 'beta': 'beta', 'q0': 'q0',
             'rho': 'rho', 'tau0': 'tau0', 'time_limit': 'time_limit_s'}


def run(args) -> int:
    import json
    from dataclasses import replace

    from aco_crawl.commands import InputError
    from aco_crawl.planning import aco
    from aco_crawl.planning.endpoints import ENDPOINT_ERRORS
    from aco_crawl.planning.board import map_file
    from aco_crawl.planning.grid import MapError, MoveRules, load_map

    try:
        path = map_file(args.map)
        grid = load_map(path)
    except MapError as error:
        raise InputError(str(error)) from None
    start = args.start if args.start is not None else grid.start
    goal = args.goal if args.goal is not None else grid.goal
    if start is None or goal is None:
        missing = 'start' if start is None else 'goal'
        raise InputError(f'no {missing}: give --{missing} X,Y or put an '
                         f'{"S" if missing == "start" else "G"} in the map')
    overrides = {name: getattr(args, flag) for flag, name in OVERRIDES.items() if getattr(args, flag) is not None}
    overrides['objective'] = args.objective
    try:
        params = aco.AcoParams.from_preset(args.preset, **overrides)
        params.validate()
        rules = MoveRules(args.corner_rule, args.max_turn)
    except ValueError as error:
        raise InputError(str(error)) from None

    aco.warm_up()           # compiling / loading the kernels is start-up, not planning
    result = aco.plan(grid, start, goal, params, rules, args.start_heading, args.seed)
    if result.reason in ENDPOINT_ERRORS:
        raise InputError(result.message)
    if args.plot:
        _plot(grid, result, args)
    if args.json:
        print(json.dumps(result.to_json(), allow_nan=False))
    else:
        print(replace(grid, start=start, goal=goal).to_text(result.path), end='')
        if result.found:
            print(f'{result.message}; {result.elapsed_s * 1000:.1f} ms, seed {args.seed}')
        else:
            print(f'no path ({result.reason}): {result.message}')
    return 0 if result.found else NO_PATH


def _plot(grid, result, args) -> None:
    from aco_crawl.analysis.plan_plot import plot_plan
    from aco_crawl.commands import InputError
    from aco_crawl.planning.exact import optimum_steps
    from aco_crawl.planning.board import map_file
    from aco_crawl.planning.grid import MoveRules
    path = map_file(args.map)
    optimum = None
    if result.found and args.objective == 'steps':
        optimum = optimum_steps(grid, result.path[0], result.path[-1], MoveRules(args.corner_rule, args.max_turn),
                                args.start_heading)
    title = (f'{path.name}: {result.message}' if result.found else f'{path.name}: no path ({result.reason})')
    from aco_crawl.scene import pheromone_values
    pheromone = (None if result.pheromone is None
                 else pheromone_values(result.pheromone, grid.width, grid.height, grid.occupied))
    try:
        plot_plan(grid, result.path, result.history_best, result.history_mean, args.plot, title, optimum,
                  pheromone)
    except OSError as error:
        raise InputError(f'cannot write --plot {args.plot}: {error.strerror or error}') from None
