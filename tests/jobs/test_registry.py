from __future__ import annotations

import pytest

from backend.jobs import UnknownKind, job_kind, kind_target, register_kind, registered_kinds, resolve_target
from tests.jobs import _kinds


def test_registered_kind_resolves_to_its_function():
    assert kind_target("test.echo") == "tests.jobs._kinds:echo"
    assert resolve_target(kind_target("test.echo")) is _kinds.echo
    assert registered_kinds()["test.counter"] == "tests.jobs._kinds:counter"


def test_registering_the_same_pair_twice_is_a_no_op_but_a_new_target_is_refused():
    register_kind("test.echo", "tests.jobs._kinds:echo")
    with pytest.raises(ValueError, match="already registered"):
        register_kind("test.echo", "tests.jobs._kinds:fail")


@pytest.mark.parametrize("name", ["", "Kit.Build", "kit..build", "kit build", "1kit", None])
def test_bad_kind_names_are_refused(name):
    with pytest.raises(ValueError, match="job kind name"):
        register_kind(name, "tests.jobs._kinds:echo")


@pytest.mark.parametrize("target", ["tests.jobs._kinds", "tests.jobs._kinds:", ":echo", "os:system;rm", None])
def test_bad_targets_are_refused(target):
    with pytest.raises(ValueError, match="target"):
        register_kind("test.bad_target", target)


def test_unknown_kind_and_unresolvable_targets_raise_unknown_kind():
    with pytest.raises(UnknownKind, match="unknown job kind 'no.such'"):
        kind_target("no.such")
    with pytest.raises(UnknownKind, match="does not resolve"):
        resolve_target("tests.jobs._kinds:no_such_function")
    with pytest.raises(UnknownKind, match="does not resolve"):
        resolve_target("tests.jobs.no_such_module:f")
    with pytest.raises(UnknownKind, match="not callable"):
        resolve_target("tests.jobs._kinds:__doc__")


def test_decorator_registers_module_level_functions_only():
    fn = job_kind("test.decorated")(_kinds.square)
    assert fn is _kinds.square
    assert kind_target("test.decorated") == "tests.jobs._kinds:square"

    def local(ctx, params):
        return {}

    with pytest.raises(ValueError, match="not at module top level"):
        job_kind("test.local")(local)
