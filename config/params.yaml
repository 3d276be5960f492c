# Parameters of every aco_crawl node, loadable with
#   ros2 run aco_crawl <node> --ros-args --params-file config/params.yaml
# Each node reads its own section; `/**` sections apply to all nodes.
# Constants from the thesis or from measurement say where they come from.

# --- grid_publisher -------------------------------------------------------
grid_publisher:
  ros__parameters: {}

# --- aco_planner ----------------------------------------------------------
aco_planner:
  ros__parameters: {}

# --- simulator ------------------------------------------------------------
simulator:
  ros__parameters: {}

# --- cpg_gait -------------------------------------------------------------
cpg_gait:
  ros__parameters: {}
