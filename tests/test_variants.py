"""Machine variants by name (plan --machine-limit, studies' --vary)."""

import pytest

from htc_plan.model.errors import ProblemError
from htc_plan.model.machine import default_machine
from htc_plan.model.variants import machine_keys, machine_variant, parse_assignment, value_of, with_value


def test_every_key_changes_exactly_its_value():
    base = default_machine()
    for key in machine_keys():
        changed = with_value(base, key, 2.5 if not key.endswith("min_g") else -0.5)
        differing = [f for f in ("arm_length_m", "arm", "roll", "pitch", "gx", "gy", "gz", "cabin")
                     if getattr(changed, f) != getattr(base, f)]
        assert len(differing) == 1, key
        assert key in changed.name
        assert value_of(changed, key) == (2.5 if not key.endswith("min_g") else -0.5)


def test_values_land_where_the_planner_reads_them():
    m = machine_variant(default_machine(), [("pitch.acceleration", 10.0), ("arm.length_m", 9.0),
                                            ("gz.onset", 3.0), ("arm.speed", 4.0)], "--vary")
    assert (m.pitch.max_acceleration, m.arm_length_m, m.gz.max_onset, m.arm.max_speed) == (10.0, 9.0, 3.0, 4.0)
    assert m.roll == default_machine().roll


@pytest.mark.parametrize("text, rule", [("pitch.accel=3", "KEY one of"), ("pitch.acceleration", "KEY=VALUE"),
                                        ("gz.onset=fast", "must be a number")])
def test_bad_assignments_name_the_rule(text, rule):
    with pytest.raises(ProblemError, match=rule):
        parse_assignment(text, "--machine-limit")


@pytest.mark.parametrize("key, value, rule", [("gz.max_g", 0.5, "at-rest load 1 g"),
                                              ("arm.length_m", 0.0, "greater than 0"),
                                              ("roll.jerk", -1.0, "greater than 0"),
                                              ("gx.onset", 0.0, "greater than 0"),
                                              ("arm.jerk", 1e300, "at most 100000"),
                                              ("cabin.rate", 5e3, "at most 1000")])
def test_impossible_machines_are_refused(key, value, rule):
    with pytest.raises(ProblemError, match=rule):
        machine_variant(default_machine(), [(key, value)], "--vary")


def test_a_variant_is_checked_by_the_machine_files_rules():
    """A range that is a point (min_g = max_g = 0) is refused on the command line as in a file,
    by the same rule; the machine written as its file's contents reads back equal."""
    from htc_plan.model.machine import machine_data, read_machine

    with pytest.raises(ProblemError) as variant:
        machine_variant(default_machine(), [("gx.min_g", 0.0), ("gx.max_g", 0.0)], "--machine-limit")
    data = machine_data(default_machine())
    data["gx"] = {**data["gx"], "min_g": 0.0, "max_g": 0.0}
    with pytest.raises(ProblemError) as file:
        read_machine(data, "m.toml")
    assert variant.value.rule == file.value.rule == "must be greater than min_g (0)"
    m = default_machine()
    assert read_machine(machine_data(m), m.source, m.name) == m


def test_many_values():
    expected = ("pitch.acceleration", (6.0, 8.0, 10.0))
    assert parse_assignment("pitch.acceleration=6,8,10", "--vary", many=True) == expected
