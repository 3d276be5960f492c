"""Scenario files: obstacle changes at given times (thesis §4.2's dynamic obstacles), no ROS.

A scenario is a YAML file::

    # config/scenarios/board8_block.yaml
    map: board8            # optional: the board it was written for (name or path);
                           #   a grid publisher refuses the scenario on another map
    events:
      - time: 4.0          # seconds after the grid publisher started (node clock,
        add: [[3, 4]]      #   simulated time under use_sim_time)
      - time: 9.5
        remove: [[3, 4]]
        toggle: [[5, 5], [6, 5]]

Cells are ``[x, y]`` map cells (x column, y row from the bottom). ``add`` makes
cells obstacles, ``remove`` frees them, ``toggle`` flips them. Events are applied
in time order.
"""
from __future__ import annotations

import math
import reprlib
from dataclasses import dataclass
from pathlib import Path
from typing import List, Optional, Tuple

from .grid import Cell, Grid, MapError, read_yaml

ACTIONS = ('add', 'remove', 'toggle')
#: Values quoted in messages are cut short: a YAML file of a few hundred bytes can alias a list
#: of a billion items (each alias level multiplies), whose full repr would never end.
_SHORT = reprlib.Repr()
_SHORT.maxlevel, _SHORT.maxlist, _SHORT.maxdict, _SHORT.maxstring, _SHORT.maxother = 2, 4, 4, 40, 40


def _short(value) -> str:
    """Return a repr of ``value`` bounded in length whatever its size (reprlib)."""
    return _SHORT.repr(value)


@dataclass(frozen=True)
class ObstacleEvent:
    """Obstacle changes due at ``time_s`` seconds after start."""

    time_s: float
    add: Tuple[Cell, ...] = ()
    remove: Tuple[Cell, ...] = ()
    toggle: Tuple[Cell, ...] = ()

    def apply(self, grid: Grid) -> Grid:
        """Return the grid after this event; raise MapError for a cell outside the map."""
        grid = grid.with_occupied(self.add, True).with_occupied(self.remove, False)
        for cell in self.toggle:
            grid = grid.toggled(cell)
        return grid

    def cells(self) -> Tuple[Cell, ...]:
        return self.add + self.remove + self.toggle


@dataclass(frozen=True)
class Scenario:
    events: Tuple[ObstacleEvent, ...]
    map: Optional[str] = None

    def check(self, grid: Grid, source: str = 'scenario') -> None:
        """Raise MapError if an event names a cell outside ``grid``."""
        for event in self.events:
            for cell in event.cells():
                if not grid.in_bounds(cell):
                    raise MapError(f'{source}: event at {event.time_s:g} s names cell {list(cell)}, '
                                   f'outside the {grid.width}x{grid.height} map')


def _cells(value, where: str) -> Tuple[Cell, ...]:
    if value is None:
        return ()
    if not isinstance(value, list):
        raise MapError(f'{where}: expected a list of [x, y] cells')
    cells: List[Cell] = []
    for item in value:
        if (not isinstance(item, (list, tuple)) or len(item) != 2
                or not all(isinstance(v, int) and not isinstance(v, bool) for v in item)):
            raise MapError(f'{where}: {_short(item)} is not a cell [x, y] of two integers')
        cells.append((item[0], item[1]))
    return tuple(cells)


def _seconds(value) -> Optional[float]:
    """Return an event time in seconds, or None if it is not a finite number >= 0 (a bool is not a number)."""
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        return None
    try:
        seconds = float(value)
    except OverflowError:               # an integer too large for a float
        return None
    return seconds if math.isfinite(seconds) and seconds >= 0 else None


def parse_scenario(data, source: str = 'scenario') -> Scenario:
    """Return a Scenario from YAML data already loaded; raise MapError with one line if malformed."""
    if not isinstance(data, dict) or not isinstance(data.get('events', []), list):
        raise MapError(f'{source}: a scenario is a mapping with a list "events"')
    unknown = sorted(set(data) - {'map', 'events', 'description'}, key=repr)     # YAML keys need not be strings
    if unknown:
        raise MapError(f'{source}: unknown key {_short(unknown[0])} (use map, events, description)')
    events: List[ObstacleEvent] = []
    for index, item in enumerate(data.get('events') or []):
        where = f'{source}: event {index + 1}'
        if not isinstance(item, dict):
            raise MapError(f'{where}: expected a mapping with time and add/remove/toggle')
        extra = sorted(set(item) - {'time', *ACTIONS}, key=repr)
        if extra:
            raise MapError(f'{where}: unknown key {_short(extra[0])} (use time, {", ".join(ACTIONS)})')
        time_s = item.get('time')
        seconds = _seconds(time_s)
        if seconds is None:
            raise MapError(f'{where}: time must be a number of seconds >= 0, not {_short(time_s)}')
        events.append(ObstacleEvent(seconds, *(_cells(item.get(a), where) for a in ACTIONS)))
    events.sort(key=lambda e: e.time_s)
    name = data.get('map')
    if name is not None and (isinstance(name, bool) or not isinstance(name, (str, int, float))):
        raise MapError(f'{source}: map must be a board name or a path, not {_short(name)}')
    return Scenario(tuple(events), None if name is None else str(name))


def scenario_path(name: str) -> Path:
    """Return a scenario file: a path, or a name in config/scenarios (``board8_block`` or ``board8_block.yaml``)."""
    if Path(name).is_file():
        return Path(name)
    from aco_crawl.paths import config_dir
    folder = config_dir() / 'scenarios'
    for candidate in (folder / name, folder / f'{name}.yaml'):
        if candidate.is_file():
            return candidate
    return Path(name)


def load_scenario(path) -> Scenario:
    """Read a scenario YAML file; raise MapError with one line if it is missing or malformed."""
    path = Path(path)
    if not path.is_file():
        raise MapError(f'{path}: scenario file not found')
    data = read_yaml(path, 'the scenario')
    return parse_scenario(data if data is not None else {}, str(path))
