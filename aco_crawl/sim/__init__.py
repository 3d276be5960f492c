"""PyBullet simulation world of the iCub on a board of cells (no ROS imports)."""
