# A box appears on board8's optimal path after 4 s and disappears after 20 s.
description: dynamic obstacle on board8 (thesis §4.2)
map: board8
events:
  - time: 4.0
    add: [[3, 4]]
  - time: 20.0
    remove: [[3, 4]]
