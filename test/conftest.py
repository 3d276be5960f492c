"""Test-wide setup: DDS discovery on loopback only and a private domain for this run."""
import os

from aco_crawl.environment import LOCALHOST_ENV, default_domain_id

os.environ.update(LOCALHOST_ENV)
# A domain of our own, so parallel runs on one machine do not see each other.
os.environ.setdefault('ROS_DOMAIN_ID', str(default_domain_id()))
os.environ.setdefault('PYTHONUNBUFFERED', '1')
