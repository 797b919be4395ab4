"""Task presets become frozen dataclasses; every bad key or value is a one-line ConfigError."""

import pytest

from planner import systems
from planner.config import apply_overrides, parse_override
from planner.errors import ConfigError

SYSTEM = systems.get("cart_pendulum")


@pytest.mark.parametrize("task", SYSTEM.tasks())
def test_presets_load(task):
    config = SYSTEM.load_config(task)
    assert config.task.kind == task


def test_overrides_apply():
    c = SYSTEM.load_config("swing_up", ["transcription.intervals=80", "task.goal_pose=[2, 0, 0]",
                                        "transcription.rotation=dcm"])
    assert c.transcription.intervals == 80 and c.task.goal_pose == (2.0, 0.0, 0.0)
    assert c.transcription.rotation == "dcm"


BAD = {
    "unknown key": (["task.speed_of_light=3"], "task.speed_of_light: unknown key"),
    "unknown section": (["nonsense.x=1"], "nonsense: unknown key"),
    "wrong type": (["task.horizon='long'"], "task.horizon: expected a number"),
    "nan": (["task.horizon=nan"], "task.horizon: must be finite"),
    "negative horizon": (["task.horizon=-1"], "task.horizon: must be positive"),
    "zero horizon": (["task.horizon=0"], "task.horizon: must be positive"),
    "bounds contradict": (["task.time_bounds=[5, 2]"], "task.time_bounds"),
    "free time outside bounds": (["task.free_time=true", "task.time_bounds=[5, 8]"],
                                 "task.horizon"),
    "bad choice": (["transcription.integrator=euler"], "transcription.integrator: 'euler'"),
    "int expected": (["transcription.intervals=2.5"], "transcription.intervals: expected an "
                                                      "integer"),
    "too few intervals": (["transcription.intervals=1"], "transcription.intervals"),
    "wrong length": (["task.goal_pose=[1, 2]"], "task.goal_pose: expected 3 values"),
    "bool expected": (["task.free_time=1"], "task.free_time: expected true or false"),
    "non-positive force": (["task.force_max=0"], "task.force_max: must be positive"),
    "no equals": (["task.horizon"], "expected key=value"),
}


@pytest.mark.parametrize("case", list(BAD))
def test_bad_values_name_the_key(case):
    overrides, needle = BAD[case]
    with pytest.raises(ConfigError) as err:
        SYSTEM.load_config("swing_up", overrides)
    assert needle in str(err.value) and "\n" not in str(err.value)


def test_unknown_task_and_system_list_the_known_ones():
    with pytest.raises(ConfigError, match="known: large_rotation, swing_up"):
        SYSTEM.load_config("fly")
    with pytest.raises(ConfigError, match="known: biped, cart_pendulum, compass_gait"):
        systems.get("unicorn")


def test_malformed_toml_names_the_file(tmp_path):
    from planner.config import load_toml

    bad = tmp_path / "bad.toml"
    bad.write_text("[task\nhorizon = ")
    with pytest.raises(ConfigError, match=r"bad\.toml: invalid TOML"):
        load_toml(bad)


def test_override_parsing():
    assert parse_override("a.b=[1, 2]") == (["a", "b"], [1, 2])
    assert parse_override("a=word") == (["a"], "word")
    assert apply_overrides({"a": {"b": 1}}, ["a.c=2"]) == {"a": {"b": 1, "c": 2}}


def test_a_table_of_named_values_is_checked_value_by_value():
    from dataclasses import dataclass, field

    from planner.config import build

    @dataclass(frozen=True)
    class Named:
        values: dict[str, float | tuple[float, ...]] = field(default_factory=dict)

    assert build(Named, {"values": {"a": 1, "b": [1, 2]}}, "f").values == {"a": 1.0,
                                                                           "b": (1.0, 2.0)}
    with pytest.raises(ConfigError, match=r"f: values\.b: expected a number"):
        build(Named, {"values": {"b": "x"}}, "f")
    with pytest.raises(ConfigError, match="f: values: expected a table"):
        build(Named, {"values": [1.0]}, "f")
