"""Path planning on occupancy grids: grid model, ACO planner, smoothing, exact reference (no ROS imports)."""
