"""The rough floor's bumps stay within bounds around z = 0 and carry a box; a Push moves a free body by F·t/m."""
import numpy as np
import pybullet as p
import pytest

from aco_crawl.sim.terrain import Push, floor_heights, rough_floor

DT = 1.0 / 240.0


@pytest.fixture
def client():
    cid = p.connect(p.DIRECT)
    p.setPhysicsEngineParameter(fixedTimeStep=DT, physicsClientId=cid)
    yield cid
    p.disconnect(cid)


def _surface(cid, size_m, n=41):
    """Floor heights (m) hit by vertical rays on an n × n grid inside the floor, and what the rays hit."""
    xs = np.linspace(-0.45 * size_m, 0.45 * size_m, n)
    starts = [[x, y, 1.0] for x in xs for y in xs]
    ends = [[x, y, -1.0] for x in xs for y in xs]
    hits = p.rayTestBatch(starts, ends, physicsClientId=cid)
    return np.array([h[3][2] for h in hits]), {h[0] for h in hits}


def test_rough_floor_bumps_stay_within_bounds_around_zero(client):
    floor = rough_floor(client, 2.0, bump_m=0.02, cell_m=0.1, seed=3)
    z, bodies = _surface(client, 2.0)
    assert bodies == {floor}
    assert np.all(np.abs(z) <= 0.02 + 1e-4)
    assert abs(z.mean()) < 0.003
    assert z.std() > 0.005                                   # it is rough, not flat


def test_rough_floor_surface_passes_through_its_vertex_heights(client):
    rough_floor(client, 1.0, bump_m=0.03, cell_m=0.1, seed=7)
    heights = floor_heights(1.0, bump_m=0.03, cell_m=0.1, seed=7)          # [y, x], 11 x 11 vertices
    xs = np.linspace(-0.5, 0.5, 11)
    inner = [(j, i) for j in range(1, 10) for i in range(1, 10)]
    hits = p.rayTestBatch([[xs[i], xs[j], 1] for j, i in inner], [[xs[i], xs[j], -1] for j, i in inner],
                          physicsClientId=client)
    z = np.array([h[3][2] for h in hits])
    assert np.allclose(z, [heights[j, i] for j, i in inner], atol=1e-4)


def test_rough_floor_is_repeatable_by_seed(client):
    a = rough_floor(client, 1.0, seed=1, centre_xy=(0, 0))
    b = rough_floor(client, 1.0, seed=1, centre_xy=(5, 0))
    c = rough_floor(client, 1.0, seed=2, centre_xy=(10, 0))
    za, _ = _surface(client, 1.0)
    heights = []
    for dx in (5, 10):
        hits = p.rayTestBatch([[x + dx, y, 1] for x, y in _grid(1.0)], [[x + dx, y, -1] for x, y in _grid(1.0)],
                              physicsClientId=client)
        heights.append(np.array([h[3][2] for h in hits]))
    assert np.allclose(za, heights[0], atol=1e-6)
    assert not np.allclose(za, heights[1], atol=1e-3)
    assert len({a, b, c}) == 3


def _grid(size_m, n=41):
    xs = np.linspace(-0.45 * size_m, 0.45 * size_m, n)
    return [(x, y) for x in xs for y in xs]


def test_a_box_dropped_on_the_rough_floor_comes_to_rest_near_zero(client):
    p.setGravity(0, 0, -9.81, physicsClientId=client)
    rough_floor(client, 2.0, bump_m=0.02, seed=0)
    half = 0.1
    col = p.createCollisionShape(p.GEOM_BOX, halfExtents=[half] * 3, physicsClientId=client)
    box = p.createMultiBody(2.0, col, basePosition=[0.03, -0.02, 0.3], physicsClientId=client)
    for _ in range(480):
        p.stepSimulation(physicsClientId=client)
    pos, _ = p.getBasePositionAndOrientation(box, physicsClientId=client)
    lin, _ = p.getBaseVelocity(box, physicsClientId=client)
    assert abs(pos[2] - half) < 0.03                         # resting on the bumps, not through or above them
    assert np.linalg.norm(lin) < 0.01


def test_a_push_moves_a_free_box_by_its_impulse(client):
    col = p.createCollisionShape(p.GEOM_BOX, halfExtents=[0.1] * 3, physicsClientId=client)
    box = p.createMultiBody(2.0, col, basePosition=[0, 0, 1], physicsClientId=client)   # no gravity
    p.changeDynamics(box, -1, linearDamping=0.0, angularDamping=0.0, physicsClientId=client)
    push = Push(client, box, [10.0, 0.0, 0.0], start_s=0.25, duration_s=0.5)
    applied = 0
    for i in range(240):
        applied += push.apply(i * DT)
        p.stepSimulation(physicsClientId=client)
        if i * DT < 0.25:
            assert p.getBaseVelocity(box, physicsClientId=client)[0][0] == 0.0   # not before its start
    lin, ang = p.getBaseVelocity(box, physicsClientId=client)
    assert applied == 120
    assert lin[0] == pytest.approx(push.impulse_ns / 2.0, rel=0.01)               # v = F·t / m = 2.5 m/s
    assert np.linalg.norm(ang) < 1e-6                                            # through the centre of mass
