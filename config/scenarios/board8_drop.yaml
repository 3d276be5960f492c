# A box drops onto board8's first path ((0,0) (1,0) (2,1) (3,1) (4,2) (5,3) ...) at 25 s, while the
# robot crawls its first cells, and stays: the robot must stop, replan around (5,3) and still reach G.
description: obstacle dropped onto the path during the crossing (bench/bench_crossing.py)
map: board8
events:
  - time: 25.0
    add: [[5, 3]]
