"""Plausible wrong answers to every lab exercise, planted by tests/test_course.py.

Each is the whole solution cell as a student might write it with one classic mistake; the
checks of that function must fail on it, and only those.
"""

PLANTED = {
    "02_lab_vision": {
        # Averaged over half a turn: each angle halved.
        "rotation-average": """
def rotation_average(patch, angles_deg):
    patch = np.asarray(patch, dtype=np.float32)
    k = patch.shape[0] // 2
    total = np.zeros(patch.shape)
    for angle in angles_deg:
        m = cv2.getRotationMatrix2D((k, k), float(angle) / 2, 1.0)
        total += cv2.warpAffine(patch, m, patch.shape[::-1], flags=cv2.INTER_LINEAR)
    return total / len(angles_deg)
""",
        # Correlated with the template itself, not its contrast against the floor.
        "matched-filter": """
def matched_filter_plane(image, template, floor_mean):
    f = np.asarray(image, dtype=float)
    h, w = f.shape
    tc = template.image
    k = template.centre_px
    kernel = np.zeros((h, w))
    kernel[:tc.shape[0], :tc.shape[1]] = tc
    kernel = np.roll(kernel, (-k, -k), axis=(0, 1))
    c = np.fft.irfft2(np.fft.rfft2(f - f.mean()) * np.conj(np.fft.rfft2(kernel)), s=(h, w))
    return c / np.sum(tc ** 2)
""",
        # The background's largest c, not |c|: a strong negative answer goes unseen.
        "dc": """
def discrimination_capability(plane, targets_px):
    c = np.asarray(plane, dtype=float)
    yy, xx = np.mgrid[0:c.shape[0], 0:c.shape[1]]
    outside = np.ones(c.shape, bool)
    peaks = []
    for x, y, r in targets_px:
        d2 = (xx - x) ** 2 + (yy - y) ** 2
        outside &= d2 > r ** 2
        peaks.append(c[d2 <= (0.5 * r) ** 2].max())
    return 1.0 - c[outside].max() ** 2 / min(peaks) ** 2
""",
    },
    "03_lab_field": {
        # The goal pushes instead of pulling.
        "attractive-force": """
def attractive_force(q_m, goal_m, ka):
    return ka * (np.asarray(q_m, dtype=float) - np.asarray(goal_m, dtype=float))
""",
        # A repulsive force with the wrong sign: the obstacles attract.
        "repulsive-force": """
def repulsive_force(q_m, obstacles_m, kr, rho0_m, robot_radius_m):
    q = np.asarray(q_m, dtype=float)
    f = np.zeros(2)
    for cx, cy, r in obstacles_m:
        d = q - (cx, cy)
        dist = math.hypot(*d)
        rho = dist - (r + robot_radius_m)
        if rho <= rho0_m:
            f -= kr * (1.0 / rho - 1.0 / rho0_m) / rho ** 2 * d / dist
    return f
""",
        # Progress measured from the start of the path, not over the last window.
        "is-stuck": """
def is_stuck(path_m, window=20, min_progress=0.25, step_m=0.005):
    p = np.asarray(path_m, dtype=float)
    if len(p) - 1 < window:
        return False
    return math.hypot(*(p[-1] - p[0])) < min_progress * window * step_m
""",
        # The paper's own gains for map3, copied from Table 2.
        "gains-map3": """
def gains_for_map3():
    return FieldParams(ka=2.353, kr=4.314, rho0_m=0.2)
""",
    },
    "04_lab_evolution": {
        # The straight line from start to end.
        "path-length": """
def path_length(path_m):
    p = np.asarray(path_m, dtype=float)
    return float(np.hypot(*(p[-1] - p[0])))
""",
        # No penalty: a short stuck path beats every path that reaches the goal.
        "fitness": """
def fitness(result, max_length_m):
    return result.length_m
""",
        # A mutation that never changes a gene.
        "mutate-segment": """
def mutate_segment(bits, segment, rate, rng):
    return np.array(bits, dtype=np.uint8)
""",
        # The best mutated clone replaces the bacterium even when it is worse.
        "bacterial-mutation": """
def bacterial_mutation(bits, fit, fitness_fn, segments, rng, clones=4, rate=0.3,
                       mutate=mutate_segment):
    best, best_fit = np.array(bits, dtype=np.uint8), float(fit)
    for k in rng.permutation(len(segments)):
        trial = np.array([mutate(best, segments[k], rate, rng) for _ in range(clones - 1)])
        values = np.asarray(fitness_fn(trial), dtype=float)
        j = int(np.argmin(values))
        best, best_fit = trial[j], float(values[j])
    return best, best_fit
""",
        # Segments of the worse half copied into the better half.
        "gene-transfer": """
def gene_transfer(population, fit, fitness_fn, segments, rng, infections):
    pop = np.array(population, dtype=np.uint8)
    fit = np.array(fit, dtype=float)
    order = np.argsort(fit, kind="stable")
    half = len(pop) // 2
    better, worse = order[:half], order[half:]
    for _ in range(infections):
        source, target = rng.choice(worse), rng.choice(better)
        segment = segments[rng.integers(len(segments))]
        pop[target, segment] = pop[source, segment]
        fit[target] = fitness_fn(pop[target][None])[0]
    return pop, fit
""",
    },
    "05_lab_tracking": {
        # Headings as if y pointed up: every turn has the wrong sign.
        "path-to-commands": """
def path_to_commands(path_m, initial_heading_deg=0.0):
    p = np.asarray(path_m, dtype=float)
    out, heading = [], initial_heading_deg
    for a, b in zip(p[:-1], p[1:]):
        h = math.degrees(math.atan2(b[1] - a[1], b[0] - a[0]))
        turn = (h - heading + 180.0) % 360.0 - 180.0
        if abs(turn) > 1e-9:
            out.append(("rotate", turn))
        heading = h
        out.append(("advance", math.hypot(*(b - a))))
    return out
""",
        # The turn not wrapped: 340° the long way round instead of -20°.
        "command-to": """
def command_to(pose, target_m):
    x, y, heading = pose
    to = math.degrees(math.atan2(-(target_m[1] - y), target_m[0] - x))
    return to - heading, math.hypot(target_m[0] - x, target_m[1] - y)
""",
    },
    "06_table2": {
        # numpy's default population std (ddof=0), not the sample std the paper used.
        "run-stats": """
def run_stats(lengths_m, reached):
    x = np.asarray(lengths_m, dtype=float)[np.asarray(reached, dtype=bool)]
    nan = float("nan")
    if len(x) == 0:
        return nan, nan, nan, nan
    return float(x.min()), float(x.mean()), float(x.max()), float(x.std())
""",
    },
}
