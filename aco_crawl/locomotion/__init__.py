"""Crawling locomotion: iCub joint map, CPG network, steering (no ROS imports)."""
