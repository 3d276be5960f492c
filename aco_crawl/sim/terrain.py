"""Disturbances for crawl trials in PyBullet: a rough floor of random bumps and timed pushes on a body.

No ROS here. ``rough_floor`` builds a static heightfield whose vertex heights
are uniform random within ±bump_m on a square grid of ``cell_m`` cells
(PyBullet interpolates linearly between vertices), placed so the mean vertex
height is at z = 0. Its valleys lie below z = 0: remove or lower a flat ground
plane that would otherwise fill them.

:class:`Push` applies a constant external force on a link for a time window;
PyBullet forgets external forces after every ``stepSimulation``, so call
:meth:`Push.apply` before each step.
"""
from typing import Sequence

import numpy as np
import pybullet as p


def floor_heights(size_m: float, bump_m: float = 0.02, cell_m: float = 0.1, seed: int = 0) -> np.ndarray:
    """Vertex heights (m) of :func:`rough_floor`, [y, x] from the −y, −x corner: mean 0, within ±bump_m."""
    if not (size_m > 0 and cell_m > 0 and bump_m >= 0):
        raise ValueError('size_m and cell_m must be positive and bump_m not negative')
    n = max(2, int(round(size_m / cell_m)) + 1)                   # vertices per side
    heights = np.random.default_rng(seed).uniform(-bump_m, bump_m, size=(n, n))
    heights -= heights.mean()
    peak = np.abs(heights).max()
    if peak > bump_m > 0:
        heights *= bump_m / peak                                   # keep within ±bump_m after centring
    return heights


def rough_floor(client: int, size_m: float, bump_m: float = 0.02, cell_m: float = 0.1, seed: int = 0,
                friction: float = 0.8, centre_xy: Sequence[float] = (0.0, 0.0)) -> int:
    """Build a square static heightfield ``size_m`` wide at ``centre_xy``, bumps within ±``bump_m``; return its id.

    The vertices are :func:`floor_heights`, ``size_m / (n − 1)`` apart (about
    ``cell_m``). ``friction`` is the lateral friction coefficient (PyBullet
    multiplies it with the robot's: 0.8 × 0.8 gives an effective 0.64, as the
    World's flat ground).
    """
    heights = floor_heights(size_m, bump_m, cell_m, seed)
    n = heights.shape[0]
    spacing = size_m / (n - 1)
    shape = p.createCollisionShape(p.GEOM_HEIGHTFIELD, meshScale=[spacing, spacing, 1.0],
                                   heightfieldData=heights.ravel().tolist(), numHeightfieldRows=n,
                                   numHeightfieldColumns=n, physicsClientId=client)
    # PyBullet centres a heightfield's height range on the body origin: lift it by the range's middle.
    z = 0.5 * (heights.max() + heights.min())
    body = p.createMultiBody(0, shape, basePosition=[centre_xy[0], centre_xy[1], z], physicsClientId=client)
    p.changeDynamics(body, -1, lateralFriction=friction, physicsClientId=client)
    p.changeVisualShape(body, -1, rgbaColor=[0.6, 0.55, 0.45, 1], physicsClientId=client)
    return body


class Push:
    """A constant force (N, world frame) on a link's centre of mass from ``start_s`` for ``duration_s``."""

    def __init__(self, client: int, body: int, force_xyz_n: Sequence[float], start_s: float, duration_s: float,
                 link: int = -1):
        self.client = client
        self.body = body
        self.force_xyz_n = [float(f) for f in force_xyz_n]
        self.start_s = float(start_s)
        self.duration_s = float(duration_s)
        self.link = int(link)

    def active(self, sim_time: float) -> bool:
        return self.start_s <= sim_time < self.start_s + self.duration_s

    def apply(self, sim_time: float) -> bool:
        """Apply the force for the coming step if ``sim_time`` (s) is inside the window; True if it did."""
        if not self.active(sim_time):
            return False
        if self.link == -1:
            position = p.getBasePositionAndOrientation(self.body, physicsClientId=self.client)[0]
        else:
            position = p.getLinkState(self.body, self.link, physicsClientId=self.client)[0]
        p.applyExternalForce(self.body, self.link, self.force_xyz_n, position, p.WORLD_FRAME,
                             physicsClientId=self.client)
        return True

    @property
    def impulse_ns(self) -> float:
        """Magnitude of the push's impulse (N·s)."""
        return float(np.linalg.norm(self.force_xyz_n)) * self.duration_s
