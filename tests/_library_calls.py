"""The library's settings and public functions, for the fuzz of odd Python values (issue 21,
class 10): every frozen settings dataclass of the package, found by walking it, and a call
of each public function that works, whose numeric arguments the fuzz replaces.

A numeric argument is one whose default is an int or a float (not a bool), or whose
annotation names ``float`` or ``int``; a pair argument (``start_m``, ``goal_m``, ...) is
replaced by pairs holding odd values. What the fuzz asks: each call either works or raises a
:class:`~pbpf_lab.errors.PbpfLabError`, never another exception, and within its time.
"""

from __future__ import annotations

import dataclasses
import importlib
import inspect
import pkgutil
from collections.abc import Callable
from typing import Any

import numpy as np

import pbpf_lab

#: The package's faces (figures, widgets, the viewer, the course, the command line): their
#: settings are the core's, checked there.
FACES = ("widgets", "viewer", "course", "notebooks", "cli", "figures", "__main__")


def core_modules() -> list:
    """Every module of the package but its faces, imported."""
    out = []
    for info in pkgutil.walk_packages(pbpf_lab.__path__, "pbpf_lab."):
        if any(part in FACES for part in info.name.split(".")[1:]):
            continue
        out.append(importlib.import_module(info.name))
    return out


def settings_classes() -> list[type]:
    """Every frozen dataclass of the core that can be made with its defaults (the settings,
    the parameters): the fuzz finds new ones as they are added."""
    found = {}
    for mod in core_modules():
        for obj in vars(mod).values():
            if not (isinstance(obj, type) and dataclasses.is_dataclass(obj)):
                continue
            if obj.__module__ != mod.__name__ or not obj.__dataclass_params__.frozen:
                continue
            fields = dataclasses.fields(obj)
            if not fields or any(
                f.default is dataclasses.MISSING and f.default_factory is dataclasses.MISSING
                for f in fields
            ):
                continue  # results, not settings: they have no defaults
            found[f"{obj.__module__}.{obj.__qualname__}"] = obj
    return [found[k] for k in sorted(found)]


class _Unprintable:
    def __repr__(self):
        raise RuntimeError("no repr")


def odd_values() -> list:
    """Values a caller may pass by mistake where a number is expected."""
    return [
        10**400,
        -(10**400),
        10**5000,
        2**63,
        True,
        np.bool_(False),
        float("nan"),
        float("inf"),
        -float("inf"),
        "abc",
        "1e999",
        "",
        None,
        np.float32("nan"),
        np.int64(2**62),
        np.uint64(2**64 - 1),
        np.float64(1e308),
        -0.0,
        1e-320,
        [1.0],
        np.array([1.0, 2.0]),
        np.array(3.0),
        complex(1, 1),
        b"1",
        object(),
        _Unprintable(),
    ]


def odd_pairs() -> list:
    """Points (x, y) a caller may pass by mistake."""
    vals = odd_values()
    return [(v, 0.5) for v in vals] + [(0.5, v) for v in vals] + [(1.0,), (1, 2, 3), "ab", None]


#: Annotations of a scalar number (as ``from __future__ import annotations`` keeps them).
_NUMBER_ANNOTATIONS = {"float", "int", "float | None", "int | None", "float | ImageScale"}


def _is_numeric(p: inspect.Parameter) -> bool:
    d = p.default
    if isinstance(d, (bool, np.bool_)):
        return False
    if isinstance(d, (int, float)):
        return True
    return str(p.annotation) in _NUMBER_ANNOTATIONS


def _is_pair(p: inspect.Parameter) -> bool:
    return p.name in ("start_m", "goal_m", "p1_px", "p2_px", "centre_xy", "point_m")


def _calls() -> dict[str, tuple[Callable, tuple, dict]]:
    # A call of each public function that works. Small: the fuzz makes many of them.
    from pbpf_lab import (
        commands,
        detection,
        experiment,
        field,
        gmf,
        metrics,
        optimal,
        pbga,
        pbpf,
        pose,
        rollout,
        scale,
        scene,
        shortcut,
        template,
        workspace,
    )

    ws = workspace.Workspace([(0.5, 0.5, 0.05)], 1.0, 1.0)
    s, g = (0.1, 0.1), (0.9, 0.9)
    fast = pbpf.PBPFSettings(ga=pbga.PBGASettings(population=4, generations=1))
    path = [(0.1, 0.1), (0.3, 0.7), (0.9, 0.9)]
    cmds = commands.path_to_commands(path)
    img = scene.synthesize_scene([(32, 32, 9)], shape=(64, 64), rng=0).image
    plane = np.zeros((32, 32), np.float32)
    plane[10, 12] = 1.0
    return {
        "Workspace": (workspace.Workspace, ([(0.5, 0.5, 0.05)],), dict(width_m=1.0, height_m=1.0)),
        "Workspace.from_px": (
            workspace.Workspace.from_px,
            ([(100, 100, 10)],),
            dict(metres_per_px=0.01),
        ),
        "check_mission": (workspace.check_mission, (ws, s, g), dict(robot_radius_m=0.03)),
        "check_scale": (workspace.check_scale, (0.01,), {}),
        "optimal_path": (
            optimal.optimal_path,
            (ws,),
            dict(start_m=s, goal_m=g, robot_radius_m=0.03, sample_m=0.005),
        ),
        "plan": (pbpf.plan, (ws,), dict(start_m=s, goal_m=g, settings=fast, rng=0)),
        "run_experiment": (
            experiment.run_experiment,
            (ws,),
            dict(start_m=s, goal_m=g, settings=fast, runs=1, seed=0, workers=1),
        ),
        "path_to_commands": (commands.path_to_commands, (path,), dict(robot_radius_m=0.03)),
        "wrap_deg": (commands.wrap_deg, (10.0,), {}),
        "simulate": (commands_simulate(), (cmds,), dict(rng=0)),
        "synthesize_scene": (scene.synthesize_scene, ([(32, 32, 9)],), dict(shape=(64, 64), rng=0)),
        "detect": (detection.detect, (img,), dict(radius_px=9.0, metres_per_px=0.01)),
        "bank_for_range": (detection.bank_for_range, ((10.0, 12.0), 11.0), {}),
        "as_scale": (scale.as_scale, (0.01,), {}),
        "from_points": (scale.from_points, (), dict(p1_px=(0, 0), p2_px=(100, 0), distance_m=1.0)),
        "from_obstacle_diameter": (scale.from_obstacle_diameter, ([10.0, 11.0], 0.1), {}),
        "disk_template": (template.disk_template, (8.0,), {}),
        "shortcut_path": (
            shortcut.shortcut_path,
            (path, ws),
            dict(robot_radius_m=0.03, margin_m=0.007, max_turn_deg=45.0),
        ),
        "rollout": (rollout.rollout, (ws,), dict(start_m=s, goal_m=g)),
        "field_grid": (field.field_grid, (ws, g), dict(robot_radius_m=0.03, shape=(15, 20))),
        "border_taper": (gmf.border_taper, ((32, 32),), dict(width_px=4)),
        "find_peaks": (
            correlation_find_peaks(),
            (plane,),
            dict(threshold=0.5, min_distance_px=3.0, max_peaks=10, tile_px=8),
        ),
        "detect_markers": (pose.detect_markers, (img,), dict(upsample=1, roi_px=80.0)),
        "marker_corners_m": (pose.marker_corners_m, ((0.5, 0.5, 0.0),), dict(marker_side_m=0.036)),
        "find_robot": (pose.find_robot, (img,), dict(marker_id=0)),
        "match_obstacles": (
            metrics.match_obstacles,
            ([(10, 10, 5)], [(11, 10, 5)]),
            dict(gate_px=5.0),
        ),
    }


def commands_simulate():
    from pbpf_lab.robot import simulate

    return simulate


def correlation_find_peaks():
    from pbpf_lab.correlation import find_peaks

    return find_peaks


def public_calls() -> list[tuple[str, Callable, tuple, dict, str, str]]:
    """(name, function, args, kwargs, argument, kind) for each argument the fuzz replaces:
    kind ``"number"`` or ``"pair"``."""
    out = []
    for name, (fn, args, kwargs) in _calls().items():
        target = fn.__init__ if isinstance(fn, type) else fn
        params = list(inspect.signature(target).parameters.values())
        if isinstance(fn, type):
            params = params[1:]  # self
        for k, p in enumerate(params):
            if p.kind in (p.VAR_POSITIONAL, p.VAR_KEYWORD):
                continue
            if k < len(args) and not (_is_numeric(p) or _is_pair(p)):
                continue
            if _is_pair(p):
                out.append((name, fn, args, kwargs, p.name, "pair"))
            elif _is_numeric(p):
                out.append((name, fn, args, kwargs, p.name, "number"))
    return out


def call_with(fn: Callable, args: tuple, kwargs: dict, name: str, value: Any) -> Any:
    """``fn(*args, **kwargs)`` with the argument ``name`` replaced by ``value``."""
    target = fn.__init__ if isinstance(fn, type) else fn
    names = list(inspect.signature(target).parameters)
    if isinstance(fn, type):
        names = names[1:]
    if name in names[: len(args)]:
        args = list(args)
        args[names.index(name)] = value
        return fn(*args, **kwargs)
    return fn(*args, **{**kwargs, name: value})
