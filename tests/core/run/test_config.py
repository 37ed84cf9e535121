"""A run's configuration: one validation for the command line, a recorded config and the node parameters."""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import Any

import pytest
from hypothesis import given
from hypothesis import strategies as st

from platoon_core.cli.run_flags import add_run_arguments, config_from_args
from platoon_core.common.errors import ParameterError
from platoon_core.common.run_rules import Mode, Status
from platoon_core.model.params import PlatoonParams
from platoon_core.protocol.vehicle_stepper import VEHICLE_PARAMETERS, VehicleSettings, vehicle_parameters
from platoon_core.run.config import RunConfig
from platoon_core.scenarios import DISTURBANCE_KINDS, LEADER_KINDS
from tests.fuzzing import budget

PARAMS = PlatoonParams.create(3, hp=0.5)


def valid_fields(**changes: Any) -> dict[str, Any]:
    return {**RunConfig.create(PARAMS, duration=2.0, dt=0.1, name="r").to_message_fields(), **changes}


def outcome(build: Any) -> str:
    """'ok', or the name of the field a ParameterError names."""
    try:
        build()
    except ParameterError as error:
        return error.name
    return "ok"


@pytest.mark.parametrize("leader", sorted(LEADER_KINDS))
@pytest.mark.parametrize("disturbance", sorted(DISTURBANCE_KINDS))
def test_a_recorded_config_rebuilds_the_same_run(leader: str, disturbance: str) -> None:
    config = RunConfig.create(PARAMS, leader=leader, disturbance=disturbance, mode="realtime", dt=0.1, duration=2.0, seed=5, window=3)
    again = RunConfig.from_message_fields(config.to_message_fields(), name=config.name)
    assert again.to_message_fields() == config.to_message_fields()
    assert again.mode is Mode.REALTIME and type(again.disturbance) is type(config.disturbance)


#: Values of the run's scalar fields, good and bad, as a recorded config or a node parameter could hold them.
FIELD_VALUES = {
    "dt": st.sampled_from([0.1, 0.0, -1.0, 10.0, 10.5, float("nan"), float("inf"), 1e-300]),
    "mode": st.sampled_from(["lockstep", "realtime", "fast", ""]),
    "seed": st.sampled_from([0, 7, -1, 2**64 - 1, 2**64]),
    "window": st.sampled_from([1, 8, 0, -3, 10_000, 10_001]),
    "loss": st.sampled_from([0.0, 0.5, 1.0, -0.1, float("nan")]),
    "delay_ms": st.sampled_from([0.0, 20.0, -1.0, float("inf")]),
}


@given(field=st.sampled_from(sorted(FIELD_VALUES)), data=st.data())
@budget(200)
def test_a_recorded_config_and_a_vehicle_s_parameters_are_checked_alike(field: str, data: st.DataObject) -> None:
    """The same value of a field is accepted or refused, naming that field, whichever way it comes in."""
    value = data.draw(FIELD_VALUES[field])
    recorded = outcome(lambda: RunConfig.from_message_fields(valid_fields(**{field: value})))
    parameters = {**VEHICLE_PARAMETERS, "num_vehicles": 3, "run_id": "run", "num_steps": 20, field: value}
    vehicle = outcome(lambda: VehicleSettings.from_parameters(1, parameters))
    assert recorded == vehicle and recorded in ("ok", field)


@given(
    dt=st.sampled_from(["0.1", "0", "-1", "11", "nan"]),
    mode=st.sampled_from(["lockstep", "realtime", "fast"]),
    seed=st.sampled_from(["0", "-1", str(2**64)]),
    window=st.sampled_from([1, 0, 10_001]),
)
@budget(100)
def test_the_command_line_is_checked_as_a_recorded_config_is(dt: str, mode: str, seed: str, window: int) -> None:
    parser = argparse.ArgumentParser()
    add_run_arguments(parser)
    args = parser.parse_args(["--N", "3", "--hp", "0.5", "--duration", "2", "--dt", dt, "--mode", mode, "--seed", seed, "--name", "r"])
    command_line = outcome(lambda: config_from_args(args, window=window))
    fields = valid_fields(dt=float(dt), mode=mode, seed=int(seed), window=window)
    assert command_line == outcome(lambda: RunConfig.from_message_fields(fields))


def test_a_bad_run_id_or_a_step_count_is_refused_by_name() -> None:
    for field, value in (("run_id", "has space"), ("run_id", ""), ("num_steps", 0), ("num_steps", 1.5), ("duration", 0.0)):
        assert outcome(lambda: RunConfig.from_message_fields(valid_fields(**{field: value}))) == field  # noqa: B023


def test_a_flag_is_named_as_the_command_line_spells_it() -> None:
    parser = argparse.ArgumentParser()
    add_run_arguments(parser)
    with pytest.raises(ParameterError) as error:
        config_from_args(parser.parse_args(["--N", "3"]), delay_ms=-1.0)
    assert error.value.name == "delay-ms"


def test_every_status_has_its_own_exit_code() -> None:
    codes = {status: status.exit_code for status in Status}
    assert len(set(codes.values())) == len(codes) and codes[Status.COMPLETED] == 0 and codes[Status.INTERRUPTED] == 130
    assert codes[Status.REFUSED] == 2  # as argparse's refusal: nothing ran


def config_of(*flags: str) -> RunConfig:
    parser = argparse.ArgumentParser()
    add_run_arguments(parser)
    return config_from_args(parser.parse_args(["--N", "3", "--duration", "1", *flags]))


@pytest.mark.parametrize(
    ("flags", "name", "said"),
    [
        (["--law", "acc", "--topology", "bd"], "topology", "--law acc runs on --topology pf, not bd"),
        (["--topology", "pf"], "topology", "--law bidirectional runs on --topology bd, not pf"),
        (["--topology", "ring"], "topology", "unknown topology 'ring'"),
        (["--dynamics", "lag:tau=[0.4,0.5]"], "dynamics", "a list of N = 3 values, got 2"),
    ],
)
def test_a_topology_or_model_that_does_not_fit_the_law_or_the_string_is_refused_naming_the_flag(
    flags: list[str], name: str, said: str
) -> None:
    with pytest.raises(ParameterError) as refused:
        config_of(*flags)
    assert refused.value.name == name and said in refused.value.reason


def test_the_topology_defaults_to_the_law_s_own_and_is_recorded_and_read_back() -> None:
    acc = config_of("--law", "acc", "--dynamics", "lag:tau=[0.4,0.5,0.6]")
    assert str(acc.topology.spec) == "pf" and acc.to_message_fields()["topology"] == "pf"
    again = RunConfig.from_message_fields(acc.to_message_fields())
    assert again.topology == acc.topology and again.dynamics == acc.dynamics
    unrecorded = {k: v for k, v in acc.to_message_fields().items() if k != "topology"}  # a bag recorded before the field
    assert RunConfig.from_message_fields(unrecorded).topology == acc.topology
    assert [VehicleSettings.from_parameters(i, p).dynamics for i, p in enumerate(vehicle_parameters(acc), start=1)] == [
        acc.dynamics.of_vehicle(i) for i in (1, 2, 3)
    ], "each vehicle node runs its own time constant"


def test_a_params_file_may_name_the_law_the_model_and_the_topology_and_the_flags_override_it(tmp_path: Path) -> None:
    path = tmp_path / "params.yaml"
    path.write_text('N: 3\nlaw: "acc:h=1.5"\ndynamics: "lag:tau=[0.4,0.5,0.6]"\ntopology: pf\n')
    from_file = config_of("--params", str(path))
    assert (str(from_file.law.spec), str(from_file.dynamics.spec), str(from_file.topology.spec)) == (
        "acc:h=1.5,lambda=0.5",
        "lag:tau=[0.4,0.5,0.6]",
        "pf",
    )
    overridden = config_of("--params", str(path), "--law", "bidirectional", "--topology", "bd")
    assert str(overridden.law.spec) == "bidirectional" and str(overridden.topology.spec) == "bd"
    assert overridden.dynamics == from_file.dynamics
    path.write_text("N: 3\nlaw: 1.5\n")
    with pytest.raises(ParameterError) as refused:
        config_of("--params", str(path))
    assert refused.value.name == "params" and "law must be written as its flag is" in refused.value.reason


def test_a_run_that_stops_at_a_collision_needs_vehicles_that_start_apart_and_records_it() -> None:
    with pytest.raises(ParameterError, match="stop needs a formation whose vehicles start apart; vehicle 1 starts 0 m"):
        RunConfig.create(PlatoonParams.create(3), on_collision="stop")  # the paper's relative coordinates
    with pytest.raises(ParameterError, match="on_collision: must be one of continue, stop"):
        RunConfig.create(PlatoonParams.create(3), on_collision="halt")
    config = RunConfig.create(PlatoonParams.create(3, spacing=2.0), on_collision="stop")
    fields = config.to_message_fields()
    assert fields["on_collision"] == "stop" and RunConfig.from_message_fields(fields).on_collision == "stop"
    del fields["on_collision"]  # a bag recorded before the field: the run went on
    assert RunConfig.from_message_fields(fields).on_collision == "continue"
    moving = RunConfig.create(PlatoonParams.create(3), leader="constant:speed=10", law="acc", on_collision="stop")
    assert moving.on_collision == "stop"  # a time headway apart at speed, with no spacing of its own
