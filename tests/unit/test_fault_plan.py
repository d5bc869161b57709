"""Fault plans from flags and files: spellings, defaults, one-line errors."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from crosslight.errors import ConfigError
from crosslight.faults.plan import (
    FaultKind,
    FaultPlan,
    load_fault_file,
    parse_fault,
    plan_from_flags,
)


def test_main_parameter_by_position_and_defaults() -> None:
    assert parse_fault("message-loss:0.3").p == 0.3
    assert parse_fault("message-delay:5").s == 5.0
    assert parse_fault("agent-exception:every=100").every == 100
    assert parse_fault("dropout").detector_rate == 0.5
    assert parse_fault("noise").detector_rate == 1.0
    stuck = parse_fault("stuck-on:share=0.3,at=A0+B1,start=60,duration=120")
    assert stuck.at == ("A0", "B1")
    assert (stuck.active(59), stuck.active(60), stuck.active(179), stuck.active(180)) == (
        False, True, True, False,
    )  # fmt: skip


def test_labels_round_trip_and_name_the_matrix_rows() -> None:
    for text in ("stuck-on", "dropout:rate=0.2", "message-delay:s=5,at=A0", "agent-hang:seconds=1"):
        fault = parse_fault(text)
        assert parse_fault(fault.label) == fault
    assert parse_fault("stuck-off").label == "stuck-off:share=0.3"
    assert parse_fault("noise").label == "noise:share=0.3,rate=1"


@pytest.mark.parametrize(
    ("text", "needle"),
    [
        ("bogus", "unknown fault 'bogus'"),
        ("dropout:p=0.3", "unknown key 'p'"),
        ("stuck-on:share=1.5", "share"),
        ("message-loss:p=-1", "p"),
        ("agent-exception:every=0", "every"),
        ("message-delay:s=abc", "s"),
    ],
)
def test_bad_flags_are_one_line_config_errors(text: str, needle: str) -> None:
    with pytest.raises(ConfigError) as info:
        parse_fault(text)
    assert needle in str(info.value)
    assert "\n" not in str(info.value)


def test_toml_file_and_run_json_form(tmp_path: Path) -> None:
    path = tmp_path / "faults.toml"
    path.write_text(
        'seed = 7\n[[fault]]\nkind = "stuck-off"\nshare = 0.5\n'
        '[[fault]]\nkind = "message-loss"\np = 0.2\nat = ["A0"]\n'
    )
    plan = load_fault_file(path)
    assert plan.seed == 7
    assert [f.kind for f in plan.faults] == [FaultKind.STUCK_OFF, FaultKind.MESSAGE_LOSS]
    assert plan.of("messages")[0].at == ("A0",)
    as_json = tmp_path / "faults.json"
    as_json.write_text(json.dumps(plan.describe()))
    assert load_fault_file(as_json) == plan


def test_bad_files(tmp_path: Path) -> None:
    with pytest.raises(ConfigError, match="cannot read fault file"):
        load_fault_file(tmp_path / "missing.toml")
    broken = tmp_path / "broken.toml"
    broken.write_text("[[fault]\n")
    with pytest.raises(ConfigError, match="not valid TOML"):
        load_fault_file(broken)
    unknown = tmp_path / "unknown.toml"
    unknown.write_text('[[fault]]\nkind = "stuck-on"\nshares = 0.3\n')
    with pytest.raises(ConfigError, match="shares"):
        load_fault_file(unknown)


def test_unknown_intersection_is_named() -> None:
    plan = plan_from_flags(["stuck-on:at=Z9"])
    assert isinstance(plan, FaultPlan)
    with pytest.raises(ConfigError, match="no traffic light Z9"):
        plan.check_intersections(("A0", "A1"))
    assert plan_from_flags([]) is None


def test_run_ids_name_faults_and_fail_safe_settings_only_when_used() -> None:
    from crosslight.control.failsafe import WatchdogSettings
    from crosslight.experiment.runner import RunSettings

    plain = RunSettings(controller="max-pressure", duration_s=900)
    assert plain.run_id.startswith("grid_max-pressure_high_s1_d900_t0_")
    assert not plain.diagnostics_on
    faulty = RunSettings(
        controller="max-pressure", duration_s=900, faults=plan_from_flags(["stuck-on"])
    )
    other = RunSettings(
        controller="max-pressure", duration_s=900, faults=plan_from_flags(["stuck-off"])
    )
    assert faulty.diagnostics_on
    assert faulty.run_id not in (plain.run_id, other.run_id)  # in the hash
    budget = RunSettings(controller="max-pressure", duration_s=900,
                         watchdog=WatchdogSettings(agent_budget_s=0.25))  # fmt: skip
    assert budget.run_id != plain.run_id
    described = faulty.describe()
    assert described["faults"]["faults"][0]["kind"] == "stuck-on"
    json.dumps(described)  # run.json can hold it
