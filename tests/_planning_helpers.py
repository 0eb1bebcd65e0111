"""Shared by the planning tests: geometry checks and random missions."""

import math

import numpy as np

from pbpf_lab.workspace import Workspace


def segment_clearance(path, obstacles, robot_radius):
    """Smallest distance from any path segment to an inflated obstacle's boundary."""
    if len(obstacles) == 0 or len(path) < 2:
        return math.inf
    p, q = path[:-1], path[1:]
    d = q - p
    dd = np.maximum((d * d).sum(1), 1e-300)
    c = obstacles[None, :, :2] - p[:, None, :]
    t = np.clip((c * d[:, None, :]).sum(-1) / dd[:, None], 0, 1)
    closest = c - t[..., None] * d[:, None, :]
    dist = np.hypot(closest[..., 0], closest[..., 1]) - obstacles[None, :, 2] - robot_radius
    return dist.min()


def random_mission(rng, n_obs):
    obs = np.column_stack([rng.uniform(0.2, 1.5, n_obs), rng.uniform(0.2, 1.1, n_obs),
                           rng.uniform(0.03, 0.08, n_obs)])
    ws = Workspace(obs)
    pts = []
    while len(pts) < 2:
        p = (rng.uniform(0.05, 1.69), rng.uniform(0.05, 1.25))
        if ws.clearance_m(p, 0.03) > 0.005:
            pts.append(p)
    return ws, pts[0], pts[1]


def ring(centre, radius, n=16, r_obs=0.05):
    a = np.linspace(0, 2 * np.pi, n, endpoint=False)
    return [(centre[0] + radius * np.cos(t), centre[1] + radius * np.sin(t), r_obs) for t in a]
