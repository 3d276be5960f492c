"""A board as every part loads it: a map file (a path or a name in config/boards) and its scenario.

The same loader serves grid_publisher (which publishes it), the crossing's checks
(``crossing.resolve_crossing``) and ``aco-crawl plan``: a board name that works in
one works in all. Errors are ``MapError`` with one line.
"""
from dataclasses import replace
from pathlib import Path
from typing import Tuple

from aco_crawl.paths import board_path
from aco_crawl.planning.grid import Grid, MapError, load_map
from aco_crawl.planning.scenario import Scenario, load_scenario, scenario_path

#: Suffixes of a map_server map, which brings its own cell size.
YAML_SUFFIXES = ('.yaml', '.yml')


def map_file(name: str) -> Path:
    """Return the file of a map: a path, or a board name in config/boards; MapError if neither exists."""
    path = Path(name) if Path(name).is_file() else board_path(name)
    if not path.is_file():
        raise MapError(f'map {name!r} not found (neither a file nor a board in config/boards)')
    return path


def load_board(map_name: str, resolution: float, frame_id: str, scenario: str) -> Tuple[Path, Grid, Scenario]:
    """Load the map and its scenario; MapError with one line if they do not fit.

    ``resolution`` is the cell size (m) of a text map (a map_server YAML brings its
    own). A scenario whose ``map:`` names another map than ``map_name`` is refused.
    """
    if not frame_id:
        raise MapError("frame_id must not be empty (a /map needs a frame, e.g. 'map')")
    path = map_file(map_name)
    grid = load_map(path)
    events = load_scenario(scenario_path(scenario)) if scenario else Scenario(())
    if events.map is not None:
        written_for = Path(events.map) if Path(events.map).is_file() else board_path(events.map)
        if written_for.resolve() != path.resolve():
            raise MapError(f'scenario {scenario!r} was written for map {events.map!r}, not {map_name!r}')
    events.check(grid, scenario)
    if path.suffix.lower() not in YAML_SUFFIXES:
        grid = replace(grid, resolution=resolution)
    return path, replace(grid, frame_id=frame_id), events
