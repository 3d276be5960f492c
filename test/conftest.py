"""Test-wide setup: DDS discovery on loopback only and a private domain for this run."""
import os

os.environ['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'
# A domain of our own, so parallel runs on one machine do not see each other.
os.environ.setdefault('ROS_DOMAIN_ID', str(30 + os.getpid() % 60))
os.environ.setdefault('PYTHONUNBUFFERED', '1')
