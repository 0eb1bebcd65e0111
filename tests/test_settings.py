"""Every settings dataclass stores validated values in their proper types, never the raw
input: a number given as a string or a numpy scalar becomes a Python float or int, and a
value of the wrong kind raises SettingsError."""

import dataclasses

import numpy as np
import pytest

from pbpf_lab.commands import CommandSettings
from pbpf_lab.detection import DetectionSettings
from pbpf_lab.errors import SettingsError
from pbpf_lab.field import FieldParams
from pbpf_lab.gmf import GMFSettings
from pbpf_lab.pbga import PBGASettings
from pbpf_lab.pbpf import PBPFSettings
from pbpf_lab.pipeline import PipelineSettings
from pbpf_lab.robot import RobotSettings
from pbpf_lab.rollout import RolloutSettings
from pbpf_lab.scene import SceneSettings

CLASSES = [
    SceneSettings,
    RobotSettings,
    CommandSettings,
    DetectionSettings,
    GMFSettings,
    RolloutSettings,
    PBGASettings,
    PBPFSettings,
    FieldParams,
    PipelineSettings,
]


def _scalar_fields(cls):
    d = cls()
    for f in dataclasses.fields(cls):
        v = getattr(d, f.name)
        if type(v) in (int, float):
            yield f.name, v


CASES = [(cls, name, v) for cls in CLASSES for name, v in _scalar_fields(cls)]


def test_every_numeric_setting_is_covered():
    # The examples, and enough fields that a class left out would show.
    names = {(c.__name__, n) for c, n, _ in CASES}
    assert {
        ("SceneSettings", "floor_level"),
        ("RobotSettings", "wheel_base_m"),
        ("CommandSettings", "merge_tol_m"),
        ("DetectionSettings", "threshold"),
    } <= names
    assert len(CASES) >= 50


@pytest.mark.parametrize(
    "cls, name, default", CASES, ids=[f"{c.__name__}.{n}" for c, n, _ in CASES]
)
def test_numbers_are_stored_in_their_type(cls, name, default):
    kind = type(default)
    # A float may come as text (a command-line or JSON value); an integer may not.
    given_as = (str(default), np.float64(default)) if kind is float else (np.int64(default),)
    for given in given_as:
        got = getattr(cls(**{name: given}), name)
        assert type(got) is kind and got == default, (given, got)
    with pytest.raises(SettingsError, match=name):
        cls(**{name: "abc"})
    with pytest.raises(SettingsError, match=name):
        cls(**{name: None})


@pytest.mark.parametrize(
    "cls, name",
    [(DetectionSettings, "give_back_overlap"), (GMFSettings, "zero_dc"), (GMFSettings, "detrend")],
)
def test_flags_must_be_booleans(cls, name):
    assert getattr(cls(**{name: np.bool_(False)}), name) is False
    with pytest.raises(SettingsError, match=name):
        cls(**{name: "no"})  # a non-empty string would be truthy: refused, not taken as True


@pytest.mark.parametrize("cls, name", [(DetectionSettings, "refine"), (PBPFSettings, "genes")])
def test_choices_are_checked(cls, name):
    with pytest.raises(SettingsError, match=f"{name} must be one of"):
        cls(**{name: "magic"})
