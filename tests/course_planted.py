"""Plausible answers to every lab exercise, planted by tests/test_course.py.

``WRONG[notebook][solution grade_id]`` lists wrong answers, each the whole solution cell as a
student might write it with one classic mistake, with a phrase the hint of a failed case
must contain (the hint that names that mistake). Each planted alone must fail the checks of
its own function on the cases a student sees (with a judged case, not a crash) and leave
every other check passing.

``RIGHT[notebook][solution grade_id]`` lists right answers written differently from the
instructor's solution: each must pass every case, shown and hidden.
"""

from typing import NamedTuple


class Wrong(NamedTuple):
    source: str
    hint: str  # what the hint of a failed case says


_ROT = """
def rotation_average(patch, angles_deg):
    patch = np.asarray(patch, dtype=np.float32)
    k = patch.shape[0] // 2
    total = np.zeros(patch.shape)
    for angle in angles_deg:
        m = cv2.getRotationMatrix2D(CENTRE, ANGLE, 1.0)
        total += cv2.warpAffine(patch, m, patch.shape[::-1], flags=cv2.INTER_LINEAR)
    return total / DIVISOR
"""


def _rot(centre="(k, k)", angle="float(angle)", divisor="len(angles_deg)"):
    return _ROT.replace("CENTRE", centre).replace("ANGLE", angle).replace("DIVISOR", divisor)


_MF = """
def matched_filter_plane(image, template, floor_mean):
    f = np.asarray(image, dtype=float)
    h, w = f.shape
    tc = CONTRAST
    k = template.centre_px
    kernel = np.zeros((h, w))
    kernel[:tc.shape[0], :tc.shape[1]] = tc
    kernel = ROLL
    c = np.fft.irfft2(np.fft.rfft2(ZERO_MEAN) * SPECTRUM, s=(h, w))
    return c / NORM
"""


def _mf(
    contrast="template.image - floor_mean * template.support",
    roll="np.roll(kernel, (-k, -k), axis=(0, 1))",
    zero_mean="f - f.mean()",
    spectrum="np.conj(np.fft.rfft2(kernel))",
    norm="np.sum(tc ** 2)",
):
    return (
        _MF.replace("CONTRAST", contrast)
        .replace("ROLL", roll)
        .replace("ZERO_MEAN", zero_mean)
        .replace("SPECTRUM", spectrum)
        .replace("NORM", norm)
    )


_DC = """
def discrimination_capability(plane, targets_px):
    c = np.asarray(plane, dtype=float)
    yy, xx = np.mgrid[0:c.shape[0], 0:c.shape[1]]
    outside = np.ones(c.shape, bool)
    peaks = []
    for x, y, r in targets_px:
        SWAP
        d2 = (xx - x) ** 2 + (yy - y) ** 2
        outside &= d2 > BACKGROUND
        peaks.append(PEAK)
    cb = CB
    per = 1.0 - cb ** 2 / np.array(peaks) ** 2
    return RESULT
"""


def _dc(
    swap="pass",
    background="r ** 2",
    peak="c[d2 <= (0.5 * r) ** 2].max()",
    cb="np.abs(c[outside]).max()",
    result="float(per[int(np.argmin(peaks))])",
):
    return (
        _DC.replace("SWAP", swap)
        .replace("BACKGROUND", background)
        .replace("PEAK", peak)
        .replace("CB", cb)
        .replace("RESULT", result)
    )


_REP = """
def repulsive_force(q_m, obstacles_m, kr, rho0_m, robot_radius_m):
    q = np.asarray(q_m, dtype=float)
    f = np.zeros(2)
    terms = []
    for cx, cy, r in obstacles_m:
        d = q - (cx, cy)
        dist = math.hypot(*d)
        rho = RHO
        if rho <= rho0_m:
            terms.append((rho, SIGN kr * (1.0 / rho - 1.0 / rho0_m) / rho ** POWER * DIRECTION))
    for rho, term in SELECT:
        f += term
    return f
"""


def _rep(
    rho="dist - (r + robot_radius_m)", sign="", power="2", direction="d / dist", select="terms"
):
    return (
        _REP.replace("RHO", rho)
        .replace("SIGN", sign)
        .replace("POWER", power)
        .replace("DIRECTION", direction)
        .replace("SELECT", select)
    )


_STUCK = """
def is_stuck(path_m, window=20, min_progress=0.25, step_m=0.005):
    p = np.asarray(path_m, dtype=float)
    if GUARD:
        return False
    return math.hypot(*(p[-1] - p[BACK])) < min_progress * window * step_m
"""


def _stuck(guard="len(p) - 1 < window", back="-1 - window"):
    return _STUCK.replace("GUARD", guard).replace("BACK", back)


_FIT = """
def fitness(result, max_length_m):
    return BODY
"""

_MUT = """
def mutate_segment(bits, segment, rate, rng):
    out = COPY
    n = segment.stop - segment.start
    flips = FLIPS
    FORCE
    out[segment] ^= flips.astype(np.uint8)
    return out
"""


def _mut(
    copy="np.array(bits, dtype=np.uint8)",
    flips="rng.random(n) < rate",
    force="if not flips.any():\n        flips[rng.integers(n)] = True",
):
    return _MUT.replace("COPY", copy).replace("FLIPS", flips).replace("FORCE", force)


_BAC = """
def bacterial_mutation(bits, fit, fitness_fn, segments, rng, clones=4, rate=0.3,
                       mutate=mutate_segment):
    best, best_fit = np.array(bits, dtype=np.uint8), float(fit)
    for k in rng.permutation(len(segments)):
        trial = np.array([mutate(PARENT, segments[k], rate, rng) for _ in range(clones - 1)])
        values = np.asarray(fitness_fn(trial), dtype=float)
        j = int(PICK(values))
        if KEEP:
            best, best_fit = trial[j], float(values[j])
    return best, best_fit
"""


def _bac(parent="best", pick="np.argmin", keep="values[j] < best_fit"):
    return _BAC.replace("PARENT", parent).replace("PICK", pick).replace("KEEP", keep)


_GT = """
def gene_transfer(population, fit, fitness_fn, segments, rng, infections):
    pop = np.array(population, dtype=np.uint8)
    fit = np.array(fit, dtype=float)
    order = np.argsort(fit, kind="stable")
    half = len(pop) // 2
    better, worse = order[:half], order[half:]
    for _ in range(infections):
        source, target = SOURCE, TARGET
        segment = SEGMENT
        pop[target, segment] = pop[source, segment]
        REEVALUATE
    return pop, fit
"""


def _gt(
    source="rng.choice(better)",
    target="rng.choice(worse)",
    segment="segments[rng.integers(len(segments))]",
    reevaluate="fit[target] = fitness_fn(pop[target][None])[0]",
):
    return (
        _GT.replace("SOURCE", source)
        .replace("TARGET", target)
        .replace("SEGMENT", segment)
        .replace("REEVALUATE", reevaluate)
    )


_P2C = """
def path_to_commands(path_m, initial_heading_deg=0.0):
    p = np.asarray(path_m, dtype=float)
    out, heading = [], initial_heading_deg
    for a, b in zip(p[:-1], p[1:]):
        h = HEADING
        turn = TURN
        if turn == -180.0:
            turn = 180.0
        if KEEPROT:
            out.append(("rotate", ROTVALUE))
        heading = h
        out.append(("advance", math.hypot(*(b - a))))
    return out
"""


def _p2c(
    heading="math.degrees(math.atan2(-(b[1] - a[1]), b[0] - a[0]))",
    turn="(h - heading + 180.0) % 360.0 - 180.0",
    keeprot="abs(turn) > 1e-9",
    rotvalue="turn",
):
    return (
        _P2C.replace("HEADING", heading)
        .replace("TURN", turn)
        .replace("KEEPROT", keeprot)
        .replace("ROTVALUE", rotvalue)
    )


_CMD = """
def command_to(pose, target_m):
    x, y, heading = pose
    to = TO
    turn = TURN
    return RESULT
"""


def _cmd(
    to="math.degrees(math.atan2(-(target_m[1] - y), target_m[0] - x))",
    turn="(to - heading + 180.0) % 360.0 - 180.0",
    result="turn, math.hypot(target_m[0] - x, target_m[1] - y)",
):
    return _CMD.replace("TO", to).replace("TURN", turn).replace("RESULT", result)


_STATS = """
def run_stats(lengths_m, reached):
    x = SELECT
    nan = float("nan")
    if len(x) == 0:
        return nan, nan, nan, nan
    return float(x.min()), float(x.mean()), float(x.max()), STD
"""


def _stats(
    select="np.asarray(lengths_m, dtype=float)[np.asarray(reached, dtype=bool)]",
    std="float(x.std(ddof=1)) if len(x) > 1 else nan",
):
    return _STATS.replace("SELECT", select).replace("STD", std)


WRONG = {
    "02_lab_vision": {
        "rotation-average": [
            Wrong(_rot(angle="float(angle) / 2"), "half its angle"),
            Wrong(_rot(angle="float(np.radians(angle))"), "as radians"),
            Wrong(_rot(divisor="1"), "the sum"),
            Wrong(_rot(centre="(patch.shape[1] / 2, patch.shape[0] / 2)"), "half a pixel off"),
            Wrong(_rot(centre="(0, 0)"), "the corner"),
            # Its own rotation, with the angle in degrees handed to cos and sin.
            Wrong(
                """
def rotation_average(patch, angles_deg):
    patch = np.asarray(patch, dtype=np.float32)
    k = patch.shape[0] // 2
    total = np.zeros(patch.shape)
    for a in angles_deg:
        c, s = np.cos(a), np.sin(a)
        m = np.array([[c, s, (1 - c) * k - s * k], [-s, c, s * k + (1 - c) * k]])
        total += cv2.warpAffine(patch, m, patch.shape[::-1], flags=cv2.INTER_LINEAR)
    return total / len(angles_deg)
""",
                "degrees were used as radians",
            ),
        ],
        "matched-filter": [
            Wrong(_mf(contrast="template.image", norm="np.sum(tc ** 2)"), "template t̄ itself"),
            Wrong(_mf(norm="1.0"), "times too large"),
            Wrong(_mf(roll="kernel"), "shifted by"),
            Wrong(_mf(contrast="template.image - floor_mean"), "off everywhere"),
            Wrong(_mf(spectrum="np.fft.rfft2(kernel)"), "convolution"),
            Wrong(_mf(zero_mean="f"), "everywhere: correlate the zero-mean image"),
        ],
        "dc": [
            Wrong(_dc(cb="c[outside].max()"), "a strong negative answer"),
            Wrong(_dc(background="(0.5 * r) ** 2"), "half the radius"),
            Wrong(_dc(peak="c[int(round(y)), int(round(x))]"), "centre pixel"),
            Wrong(_dc(swap="x, y = y, x"), "x and y swapped"),
            Wrong(_dc(result="float(per.mean())"), "weakest target"),
            Wrong(
                _dc(
                    cb="np.abs(c[outside]).max() ** 0.5",
                    peak="max(c[d2 <= (0.5 * r) ** 2].max(), 0.0) ** 0.5",
                ),
                "square both",
            ),
        ],
    },
    "03_lab_field": {
        "attractive-force": [
            Wrong(
                """
def attractive_force(q_m, goal_m, ka):
    return ka * (np.asarray(q_m, dtype=float) - np.asarray(goal_m, dtype=float))
""",
                "away from the goal",
            ),
            Wrong(
                """
def attractive_force(q_m, goal_m, ka):
    return -0.5 * ka * (np.asarray(q_m, dtype=float) - np.asarray(goal_m, dtype=float))
""",
                "half the force",
            ),
            Wrong(
                """
def attractive_force(q_m, goal_m, ka):
    d = np.asarray(goal_m, dtype=float) - np.asarray(q_m, dtype=float)
    n = np.hypot(*d)
    return ka * d / n if n > 0 else np.zeros(2)
""",
                "unit direction",
            ),
        ],
        "repulsive-force": [
            Wrong(_rep(sign="-"), "pulls towards the obstacle"),
            Wrong(_rep(rho="dist - r"), "robot's radius"),
            Wrong(_rep(rho="dist"), "obstacle's centre"),
            Wrong(_rep(direction="d"), "not a unit vector"),
            Wrong(_rep(power="1"), "1/ρ²"),
            Wrong(_rep(select="sorted(terms, key=lambda t: t[0])[:1]"), "nearest obstacle"),
        ],
        "is-stuck": [
            Wrong(
                """
def is_stuck(path_m, window=20, min_progress=0.25, step_m=0.005):
    p = np.asarray(path_m, dtype=float)
    if len(p) - 1 < window:
        return False
    return math.hypot(*(p[-1] - p[0])) < min_progress * window * step_m
""",
                "from the start",
            ),
            # The off-by-one of the issue: the window one step short.
            Wrong(_stuck(guard="len(p) < window", back="-window"), "one step short"),
            Wrong(_stuck(guard="len(p) < window"), "no p[-1 - window]"),
            Wrong(_stuck(guard="len(p) - 1 <= window"), "exactly `window` steps"),
        ],
        "gains-map3": [
            Wrong(
                """
def gains_for_map3():
    return FieldParams(ka=2.353, kr=4.314, rho0_m=0.2)
""",
                "kr/ka",
            ),
            Wrong(
                """
def gains_for_map3():
    return (1.0, 1e-6, 0.1)
""",
                "expected a FieldParams",
            ),
        ],
    },
    "04_lab_evolution": {
        "path-length": [
            Wrong(
                """
def path_length(path_m):
    p = np.asarray(path_m, dtype=float)
    return float(np.hypot(*(p[-1] - p[0])))
""",
                "straight line",
            ),
            Wrong(
                """
def path_length(path_m):
    d = np.diff(np.asarray(path_m, dtype=float), axis=0)
    return float(np.sum(d ** 2))
""",
                "square root",
            ),
            Wrong(
                """
def path_length(path_m):
    d = np.diff(np.asarray(path_m, dtype=float), axis=0)
    return float(np.hypot(*d.T).mean()) if len(d) else 0.0
""",
                "mean segment",
            ),
        ],
        "fitness": [
            Wrong(_FIT.replace("BODY", "result.length_m"), "no penalty"),
            # The issue's: only a stuck run is penalised; a collision scores its length.
            Wrong(
                _FIT.replace(
                    "BODY",
                    "max_length_m + result.remaining_m if result.outcome.value == 'stuck' "
                    "else result.length_m",
                ),
                "only a stuck path",
            ),
            Wrong(
                _FIT.replace("BODY", "result.length_m if result.reached else max_length_m"),
                "how close they got",
            ),
            Wrong(
                _FIT.replace(
                    "BODY", "result.length_m if result.reached else max_length_m + result.length_m"
                ),
                "not plus the length",
            ),
        ],
        "mutate-segment": [
            Wrong(
                """
def mutate_segment(bits, segment, rate, rng):
    return np.array(bits, dtype=np.uint8)
""",
                "flip one bit of the segment",
            ),
            # In place: it must fail the "unchanged" case, and only that one.
            Wrong(_mut(copy="bits"), "work on a copy"),
            Wrong(_mut(flips="rng.random(n) >= rate"), "1 - rate"),
            Wrong(_mut(flips="np.arange(n) == rng.integers(n)", force=""), "exactly one bit flips"),
            Wrong(_mut(force=""), "if no bit came up"),
        ],
        "bacterial-mutation": [
            Wrong(_bac(keep="True"), "though it was worse"),
            # The issue's: the worst clone (argmax) kept when it is better.
            Wrong(_bac(pick="np.argmax"), "worst clone"),
            Wrong(_bac(keep="values[j] <= best_fit"), "tie"),
            Wrong(_bac(parent="np.array(bits, dtype=np.uint8)"), "mutate the current best"),
        ],
        "gene-transfer": [
            Wrong(
                _gt(source="rng.choice(worse)", target="rng.choice(better)"), "better half, changed"
            ),
            Wrong(_gt(segment="slice(0, pop.shape[1])"), "one segment"),
            Wrong(_gt(reevaluate="pass"), "re-evaluate"),
            Wrong(_gt(target="rng.choice(order)"), "better half"),
        ],
    },
    "05_lab_tracking": {
        "path-to-commands": [
            Wrong(_p2c(heading="math.degrees(math.atan2(b[1] - a[1], b[0] - a[0]))"), "wrong sign"),
            Wrong(
                _p2c(
                    heading="math.atan2(-(b[1] - a[1]), b[0] - a[0])",
                    turn="(h - heading + math.pi) % (2 * math.pi) - math.pi",
                ),
                "radians",
            ),
            Wrong(_p2c(turn="h - heading"), "not wrapped"),
            Wrong(_p2c(rotvalue="h"), "the headings, not the turns"),
            Wrong(_p2c(keeprot="True"), "0°"),
        ],
        "command-to": [
            Wrong(_cmd(turn="to - heading"), "not wrapped"),
            Wrong(
                _cmd(result="turn, 1000 * math.hypot(target_m[0] - x, target_m[1] - y)"),
                "1000 times",
            ),
            Wrong(
                _cmd(result="math.radians(turn), math.hypot(target_m[0] - x, target_m[1] - y)"),
                "radians",
            ),
            Wrong(
                _cmd(to="math.degrees(math.atan2(target_m[1] - y, target_m[0] - x))"), "wrong sign"
            ),
            Wrong(_cmd(result="math.hypot(target_m[0] - x, target_m[1] - y), turn"), "swapped"),
        ],
    },
    "06_table2": {
        "run-stats": [
            Wrong(_stats(std="float(x.std())"), "population"),
            Wrong(_stats(select="np.asarray(lengths_m, dtype=float)"), "did not reach"),
            Wrong(_stats(std="float(x.std(ddof=1)) if len(x) > 1 else 0.0"), "NaN, not 0"),
        ],
    },
}

RIGHT = {
    "02_lab_vision": {
        "rotation-average": [
            """
def rotation_average(patch, angles_deg):
    from scipy import ndimage
    p = np.asarray(patch, dtype=float)
    return np.mean([ndimage.rotate(p, a, reshape=False, order=1, mode="constant", cval=0.0)
                    for a in angles_deg], axis=0)
"""
        ],
        "matched-filter": [
            """
def matched_filter_plane(image, template, floor_mean):
    f = np.asarray(image, dtype=float)
    tc = template.image - floor_mean * template.support
    kernel = np.zeros_like(f)
    k = template.centre_px
    for (i, j), v in np.ndenumerate(tc):
        kernel[(i - k) % f.shape[0], (j - k) % f.shape[1]] += v
    spectrum = np.fft.fft2(f - f.mean()) * np.conj(np.fft.fft2(kernel))
    return np.real(np.fft.ifft2(spectrum)) / float((tc ** 2).sum())
"""
        ],
        "dc": [
            """
def discrimination_capability(plane, targets_px):
    c = np.asarray(plane, dtype=float)
    h, w = c.shape
    background = np.ones((h, w), dtype=bool)
    best = []
    for x, y, r in np.asarray(targets_px, dtype=float):
        rows, cols = np.indices((h, w))
        dist = np.hypot(cols - x, rows - y)
        background[dist <= r] = False
        best.append(np.max(np.where(dist <= r / 2, c, -np.inf)))
    weakest = min(best)
    cb = np.max(np.abs(c[background]))
    return float(1 - (cb / weakest) ** 2)
"""
        ],
    },
    "03_lab_field": {
        "attractive-force": [
            """
def attractive_force(q_m, goal_m, ka):
    return ka * np.subtract(goal_m, q_m).astype(float)
"""
        ],
        "repulsive-force": [
            """
def repulsive_force(q_m, obstacles_m, kr, rho0_m, robot_radius_m):
    obs = np.asarray(obstacles_m, dtype=float).reshape(-1, 3)
    d = np.asarray(q_m, dtype=float) - obs[:, :2]
    dist = np.linalg.norm(d, axis=1)
    rho = dist - obs[:, 2] - robot_radius_m
    near = rho <= rho0_m
    mag = kr * (1 / rho[near] - 1 / rho0_m) / rho[near] ** 2
    return (mag[:, None] * d[near] / dist[near, None]).sum(axis=0) if near.any() else np.zeros(2)
"""
        ],
        "is-stuck": [
            """
def is_stuck(path_m, window=20, min_progress=0.25, step_m=0.005):
    if len(path_m) < window + 1:
        return False
    moved = np.linalg.norm(np.asarray(path_m[-1], float) - np.asarray(path_m[-window - 1], float))
    return bool(moved < min_progress * (window * step_m))
"""
        ],
        "gains-map3": [
            """
def gains_for_map3():
    return FieldParams(ka=3.0, kr=3e-6, rho0_m=0.1)
"""
        ],
    },
    "04_lab_evolution": {
        "path-length": [
            """
import math


def path_length(path_m):
    total = 0.0
    for a, b in zip(path_m[:-1], path_m[1:]):
        total += math.dist(a, b)
    return total
"""
        ],
        "fitness": [
            """
def fitness(result, max_length_m):
    if result.outcome.value == "reached":
        return result.length_m
    return max_length_m + result.remaining_m
"""
        ],
        "mutate-segment": [
            """
def mutate_segment(bits, segment, rate, rng):
    out = np.copy(bits).astype(np.uint8)
    idx = np.arange(segment.start, segment.stop)
    chosen = idx[rng.random(len(idx)) < rate]
    if chosen.size == 0:
        chosen = rng.choice(idx, size=1)
    out[chosen] = 1 - out[chosen]
    return out
"""
        ],
        "bacterial-mutation": [
            """
def bacterial_mutation(bits, fit, fitness_fn, segments, rng, clones=4, rate=0.3,
                       mutate=mutate_segment):
    current = np.array(bits, dtype=np.uint8)
    current_fit = float(fit)
    for k in rng.permutation(len(segments)):
        seg = segments[k]
        candidates = [mutate(current, seg, rate, rng) for _ in range(clones - 1)]
        scores = list(fitness_fn(np.stack(candidates)))
        i = min(range(len(scores)), key=scores.__getitem__)
        if scores[i] < current_fit:
            current, current_fit = candidates[i].copy(), float(scores[i])
    return current, current_fit
"""
        ],
        "gene-transfer": [
            """
def gene_transfer(population, fit, fitness_fn, segments, rng, infections):
    pop = np.array(population, dtype=np.uint8, copy=True)
    fit = np.asarray(fit, dtype=float).copy()
    ranked = list(np.argsort(fit, kind="stable"))
    good, bad = ranked[: len(pop) // 2], ranked[len(pop) // 2 :]
    for _ in range(infections):
        src = good[rng.integers(len(good))]
        dst = bad[rng.integers(len(bad))]
        seg = segments[rng.integers(len(segments))]
        pop[dst, seg] = pop[src, seg].copy()
        fit[dst] = float(fitness_fn(pop[dst : dst + 1])[0])
    return pop, fit
"""
        ],
    },
    "05_lab_tracking": {
        "path-to-commands": [
            """
def path_to_commands(path_m, initial_heading_deg=0.0):
    p = np.asarray(path_m, dtype=float)
    d = np.diff(p, axis=0)
    headings = np.degrees(np.arctan2(-d[:, 1], d[:, 0]))
    out, current = [], initial_heading_deg
    for h, step in zip(headings, d):
        turn = h - current
        while turn > 180:
            turn -= 360
        while turn <= -180:
            turn += 360
        if abs(turn) > 1e-9:
            out.append(("rotate", float(turn)))
        out.append(("advance", float(np.hypot(*step))))
        current = h
    return out
"""
        ],
        "command-to": [
            """
def command_to(pose, target_m):
    dx, dy = target_m[0] - pose[0], target_m[1] - pose[1]
    turn = np.degrees(np.arctan2(-dy, dx)) - pose[2]
    turn = -((-turn + 180) % 360 - 180)
    return float(turn), float(np.hypot(dx, dy))
"""
        ],
    },
    "06_table2": {
        "run-stats": [
            """
def run_stats(lengths_m, reached):
    import statistics
    x = [float(v) for v, ok in zip(lengths_m, reached) if ok]
    nan = float("nan")
    if not x:
        return nan, nan, nan, nan
    return min(x), statistics.fmean(x), max(x), statistics.stdev(x) if len(x) > 1 else nan
"""
        ],
    },
}
