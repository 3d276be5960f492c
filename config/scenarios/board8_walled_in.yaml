# At 15 s a wall closes board8's lower-left 3x3 corner, where the robot crawls then (it starts on (0,0)
# at 0.1 m/s): the ring of cells with max(x, y) = 3 ((3,3) is a box already; the board's edge does the
# rest). Not the 8 neighbours of its cell: in 1 m cells the 0.92 m robot's hands and knees reach into
# those, and a box would be built on a limb. No path is left: the crossing must end TRAPPED.
description: the robot walled in at 15 s (bench/bench_crossing.py)
map: board8
events:
  - time: 15.0
    add: [[3, 0], [3, 1], [3, 2], [0, 3], [1, 3], [2, 3]]
