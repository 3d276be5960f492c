"""aco_crawl: ACO path planning and CPG crawling for the iCub (ROS 2 Jazzy)."""

__version__ = '0.1.0'
