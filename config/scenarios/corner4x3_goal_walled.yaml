# At 2 s boxes close the corner board's goal (2,2) in: with (1,2) a box already and the strict corner
# rule refusing the diagonal from (1,1), no path is left. The robot is still in its start cell (0,1)
# then (it crawls about 0.1 m/s in 1.2 m cells), two cells from every new box.
# docs/examples/cross_board.py reacts to the TRAPPED that follows with a new goal.
description: the corner board's goal walled in at 2 s (docs/examples/cross_board.py)
map: corner4x3
events:
  - time: 2.0
    add: [[2, 1], [3, 1], [3, 2]]
