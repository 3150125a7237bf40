"""The task registry, configs and overrides; the objects."""

import dataclasses

import pytest

from backend.simulation import OBJECTS, load, object_names, task_names
from backend.simulation._pick import PICK_WEIGHTS
from backend.simulation._rotate import ROTATE_WEIGHTS


def test_registry_has_rotate_and_pick():
    assert {"rotate", "pick"} <= set(task_names())
    assert load("rotate").name == "rotate" and load("pick").name == "pick"


def test_unknown_task_names_the_known_ones():
    with pytest.raises(KeyError, match="tasks: pick, rotate"):
        load("twirl")


def test_overrides_replace_fields_and_merge_weights():
    t = load("rotate", {"screen_window_s": 3.0, "weights": {"goal_reached": 100.0}})
    assert t.config.screen_window_s == 3.0
    assert t.config.weights == {**ROTATE_WEIGHTS, "goal_reached": 100.0}
    assert load("rotate").config.weights["goal_reached"] == 250.0  # defaults untouched


@pytest.mark.parametrize("bad", [{"windo_s": 1.0}, {"weights": {"spin_bonus": 1.0}}])
def test_bad_overrides_raise(bad):
    with pytest.raises(ValueError, match="unknown"):
        load("rotate", bad)


def test_paper_windows_and_weights():
    r, p = load("rotate").config, load("pick").config
    assert (r.fitness_window_s, p.fitness_window_s, r.control_hz) == (30.0, 60.0, 30.0)
    assert dict(p.weights) == dict(PICK_WEIGHTS) and p.weights["lift"] == 8.0


def test_every_config_field_has_a_docstring():
    import inspect

    for name in task_names():
        cls = type(load(name).config)
        src = "".join(inspect.getsource(c) for c in cls.__mro__ if c.__module__.startswith("backend"))
        for f in dataclasses.fields(cls):
            i = src.index(f"    {f.name}:")
            assert '"""' in src[i : i + 400].split("\n", 2)[1], f"{cls.__name__}.{f.name}"


def test_sixteen_training_objects_of_5_to_7_cm_and_the_leap_cube():
    names = object_names("training")
    assert len(names) == 16 and len(set(names)) == 16
    for n in names:
        o = OBJECTS[n]
        assert 0.05 <= max(o.size_m) <= 0.07 and 0.016 <= o.mass_kg <= 0.135
        assert len(o.geoms()) == 2  # one size signature for every scene model
    assert object_names("leap") == ("leap_cube_7.5cm",) and OBJECTS["leap_cube_7.5cm"].size_m == (0.075,) * 3
    with pytest.raises(KeyError):
        object_names("banana")
