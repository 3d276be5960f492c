"""The ACO planner's named choices, importable without numba (the CLI builds its parser from them)."""

OBJECTIVES = ('steps', 'length')    # path cost: number of moves (thesis) or length (a diagonal counts √2)
PRESETS = ('default', 'thesis')     # 'thesis' switches every improvement off
