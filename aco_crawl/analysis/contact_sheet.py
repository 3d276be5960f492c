"""Contact sheets of a gait: rendered frames over two gait cycles, side and front, with the floor contacts drawn.

The audit method of the credible crawl: a roboticist judges a gait from what it
looks like and where it touches the floor, not from one figure. Each frame is
rendered in PyBullet (the in-process trial, ``analysis.trial``), and every
contact of the robot with the floor at that instant is drawn as a green circle
whose area grows with its normal force; the frame's label gives the simulated
time and the links that touch (hand, shank, foot, ...). A foot or a thigh in the
label, one shank alone, or a hand on its fingertips shows at a glance.

    python -m aco_crawl.analysis.contact_sheet --gait walk --out docs/ [--start 6.5 --every 0.15]

writes ``contacts_<gait>_side.png`` and ``contacts_<gait>_front.png`` (4 × 3 frames).
"""
import argparse
import math
import os
import sys
from typing import Dict, List, Sequence, Tuple

import numpy as np
import pybullet as p

#: Camera of each view, relative to the trunk's heading: (yaw offset deg, pitch deg, distance m).
VIEWS: Dict[str, Tuple[float, float, float]] = {'side': (0.0, -8.0, 1.25), 'front': (90.0, -12.0, 1.35)}
FRAME_SIZE = (480, 270)
GRID = (4, 3)                    # columns, rows
#: Short names of the links that touch the floor, for the labels.
SHORT = {'l_lower_leg': 'l_shank', 'r_lower_leg': 'r_shank'}


def _camera(world, view: str, width: int, height: int):
    yaw_offset, pitch, distance = VIEWS[view]
    trunk = world.trunk()
    target = [float(trunk.position[0]), float(trunk.position[1]), 0.2]
    yaw = math.degrees(trunk.heading) + yaw_offset
    view_m = p.computeViewMatrixFromYawPitchRoll(target, distance, yaw, pitch, 0, 2,
                                                 physicsClientId=world.client)
    proj_m = p.computeProjectionMatrixFOV(60, width / height, 0.05, 30, physicsClientId=world.client)
    return view_m, proj_m


def floor_contacts(world) -> List[Tuple[str, Sequence[float], float]]:
    """(link name, position on the floor, normal force N) of every robot-floor contact now."""
    out = []
    for c in p.getContactPoints(bodyA=world.robot, bodyB=world.ground, physicsClientId=world.client):
        if c[9] > 0.0:
            out.append((world._link_names.get(c[3], str(c[3])), c[5], float(c[9])))
    return out


def project(point: Sequence[float], view_m: Sequence[float], proj_m: Sequence[float],
            width: int, height: int) -> Tuple[float, float]:
    """Pixel (u, v) of a world point seen by PyBullet's view and projection matrices (column-major)."""
    view = np.array(view_m).reshape(4, 4).T
    proj = np.array(proj_m).reshape(4, 4).T
    clip = proj @ view @ np.array([*point, 1.0])
    ndc = clip[:3] / clip[3]
    return (ndc[0] + 1.0) * 0.5 * width, (1.0 - ndc[1]) * 0.5 * height


def frame(world, view: str, t: float, size: Tuple[int, int] = FRAME_SIZE):
    """Render one labelled PIL image of ``view`` with the floor contacts drawn."""
    from PIL import Image, ImageDraw
    width, height = size
    view_m, proj_m = _camera(world, view, width, height)
    img = p.getCameraImage(width, height, view_m, proj_m, renderer=p.ER_TINY_RENDERER, shadow=0,
                           physicsClientId=world.client)
    rgb = np.reshape(np.asarray(img[2], np.uint8), (height, width, 4))[:, :, :3]
    image = Image.fromarray(rgb)
    draw = ImageDraw.Draw(image)
    contacts = floor_contacts(world)
    touching = []
    for link, point, force in contacts:
        u, v = project(point, view_m, proj_m, width, height)
        r = 2.0 + 1.2 * math.sqrt(force)
        draw.ellipse([u - r, v - r, u + r, v + r], outline=(0, 170, 0), width=2)
        name = SHORT.get(link, link)
        if name not in touching:
            touching.append(name)
    draw.rectangle([0, 0, width, 14], fill=(0, 0, 0))
    draw.text((3, 1), f't={t:.2f}s ' + ' '.join(sorted(touching)), fill=(255, 255, 0))
    return image


def sheet(frames: Sequence, grid: Tuple[int, int] = GRID):
    """Tile PIL frames into one image, row by row."""
    from PIL import Image
    cols, rows = grid
    w, h = frames[0].size
    out = Image.new('RGB', (cols * w, rows * h), (0, 0, 0))
    for k, f in enumerate(frames[:cols * rows]):
        out.paste(f, ((k % cols) * w, (k // cols) * h))
    return out


def contact_sheets(gait: str, out_dir: str, start_s: float = 6.5, every_s: float = 0.15,
                   forward: float = 0.1, size: Tuple[int, int] = FRAME_SIZE) -> Dict[str, str]:
    """Crawl ``gait`` in the in-process trial; write its side and front sheets into ``out_dir``; return the paths."""
    from aco_crawl.analysis.trial import CONTROL_PERIOD_S, Trial, run_trial
    from aco_crawl.locomotion.cpg import GaitParams
    n = GRID[0] * GRID[1]
    times = [start_s + k * every_s for k in range(n)]
    frames: Dict[str, list] = {view: [] for view in VIEWS}
    state = {'t0': None}

    def on_tick(world, crawl) -> None:
        if state['t0'] is None:
            state['t0'] = world.sim_time - CONTROL_PERIOD_S
        t = world.sim_time - state['t0']
        k = len(frames['side'])
        if k < n and t >= times[k] - 1e-9:
            for view in VIEWS:
                frames[view].append(frame(world, view, t, size))

    run_trial(Trial(seconds=times[-1] + 0.5, forward=forward, gait=GaitParams(gait=gait)), on_tick)
    paths = {}
    for view, images in frames.items():
        paths[view] = os.path.join(out_dir, f'contacts_{gait}_{view}.png')
        sheet(images).save(paths[view])
    return paths


def main(argv=None) -> int:
    from aco_crawl.locomotion.cpg import GAITS
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--gait', action='append', choices=tuple(GAITS), help='repeatable; default: all four')
    parser.add_argument('--out', default='docs', help='folder for contacts_<gait>_{side,front}.png')
    parser.add_argument('--start', type=float, default=6.5, help='simulated s of the first frame')
    parser.add_argument('--every', type=float, default=0.15, help='simulated s between frames')
    args = parser.parse_args(argv)
    if not os.path.isdir(args.out):
        print(f'contact_sheet: {args.out} is not a folder', file=sys.stderr)
        return 2
    for gait in args.gait or list(GAITS):
        for view, path in contact_sheets(gait, args.out, args.start, args.every).items():
            print(f'{gait} {view}: {path}')
    return 0


if __name__ == '__main__':
    sys.exit(main())
