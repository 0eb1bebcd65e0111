"""Shared by the planning tests: geometry checks and random missions."""

import numpy as np

from pbpf_lab.workspace import Workspace


def segment_clearance(path, obstacles, robot_radius):
    """Smallest distance from any path segment to an inflated obstacle's boundary."""
    return Workspace(obstacles).path_clearance_m(path, robot_radius)


def random_mission(rng, n_obs):
    obs = np.column_stack(
        [rng.uniform(0.2, 1.5, n_obs), rng.uniform(0.2, 1.1, n_obs), rng.uniform(0.03, 0.08, n_obs)]
    )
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
