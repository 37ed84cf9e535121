"""Fuzzing what users and other programs hand the project: command lines, params files, scenarios, CDR bytes.

Each property says what must hold for every input hypothesis draws: either a clear refusal (argparse's exit 2, a
ParameterError or a BagError naming what is wrong) or a valid result, and never any other exception. Budgets fit
CI; ``make fuzz`` runs the same properties with PLATOON_FUZZ_SCALE times as many cases.
"""

from __future__ import annotations

import argparse
import contextlib
import io
import math
import re
import string
from pathlib import Path
from typing import Any

import numpy as np
import pytest
import yaml
from hypothesis import example, given
from hypothesis import strategies as st

from platoon_core.bag.file import CDR_ERRORS, BagError, decode_config_fields
from platoon_core.bag.writer import typestore
from platoon_core.cli.run_flags import add_run_arguments, config_from_args
from platoon_core.common.errors import ParameterError
from platoon_core.graph.cdr import DisturbanceCodec, StateCodec, decode
from platoon_core.graph.contract import CONFIG_TYPE, DISTURBANCE_TYPE, STATE_TYPE
from platoon_core.model.dynamics import DYNAMICS, parse_dynamics
from platoon_core.model.laws import LAWS, parse_law
from platoon_core.model.links import LINK_MODELS, LinkPlan
from platoon_core.model.params import PlatoonParams
from platoon_core.model.sensors import SENSOR_MODELS
from platoon_core.model.topologies import TOPOLOGIES, parse_topology
from platoon_core.run.bagread import decode_config
from platoon_core.scenarios import DISTURBANCE_KINDS, LEADER_KINDS, parse_disturbance, parse_leader
from platoon_nodes import launch
from platoon_nodes.discovery import Discovery
from platoon_nodes.launcher import Layout
from tests.fuzzing import budget, manoeuvre_texts

numbers = st.one_of(
    st.integers(-(2**70), 2**70).map(str),
    st.floats(allow_nan=True, allow_infinity=True).map(repr),
    st.sampled_from(["0", "1", "-1", "1e10", "1e-9", "nan", "inf", "-inf", "0x10", "", " ", "1,2", "1,,2", "١"]),
)
texts = st.text(string.printable + "é\x00ʼ", max_size=30)
scenario_texts = st.one_of(
    texts,
    st.builds(
        lambda kind, options: kind + (":" + ",".join(f"{k}={v}" for k, v in options) if options else ""),
        st.sampled_from([*LEADER_KINDS, *DISTURBANCE_KINDS, "bag", "warp"]),
        st.lists(st.tuples(st.sampled_from(["speed", "time", "vehicle", "force", "tf", "norm", "width", "x"]), numbers), max_size=4),
    ),
)
#: Laws and vehicle models as they are written: every kind of both (and strangers), with their options and others.
#: an option's value: a number, or a per-vehicle list of them (brackets sometimes left open or doubled)
option_values = st.one_of(
    numbers,
    st.builds(
        lambda values, open_, close: open_ + ",".join(map(str, values)) + close,
        st.lists(numbers, max_size=4),
        st.sampled_from(["[", "[[", ""]),
        st.sampled_from(["]", "]]", ""]),
    ),
)
model_texts = st.one_of(
    texts,
    st.builds(
        lambda kind, options: kind + (":" + ",".join(f"{k}={v}" for k, v in options) if options else ""),
        st.sampled_from([*LAWS, *DYNAMICS, *TOPOLOGIES, "bag", "pid"]),
        st.lists(
            st.tuples(st.sampled_from(["h", "lambda", "tau", "kp", "r", "accel_min", "accel_max", "x", "0", "1", "2"]), option_values),
            max_size=3,
        ),
    ),
)
#: Link models as they are written: every kind (and strangers), probabilities in and out of [0, 1], and the links
#: they name, existing or not.
link_texts = st.one_of(
    texts,
    st.builds(
        lambda kind, options: kind + (":" + ",".join(f"{k}={v}" for k, v in options) if options else ""),
        st.sampled_from([*LINK_MODELS, "gauss"]),
        st.lists(
            st.tuples(
                st.sampled_from(["p", "r", "loss_good", "loss_bad", "from", "to", "x"]),
                st.one_of(numbers, st.sampled_from(["0.5", "1", "0", "1.01", "-0.1", "3", "29", "31", "2.0"])),
            ),
            max_size=4,
        ),
    ),
)
RUN_FLAGS = {
    "--N": numbers,
    "--hp": numbers,
    "--hd": numbers,
    "--r": numbers,
    "--spacing": numbers,
    "--dt": numbers,
    "--duration": numbers,
    "--delay-steps": numbers,
    "--seed": numbers,
    "--mode": st.sampled_from(["lockstep", "realtime", "fast", ""]),
    "--leader": scenario_texts,
    "--disturbance": scenario_texts,
    "--law": model_texts,
    "--dynamics": model_texts,
    "--topology": model_texts,
    "--name": texts,
    "--on-collision": st.one_of(st.sampled_from(["continue", "stop", "halt"]), texts),
    "--link": link_texts,
    "--fallback": model_texts,
    "--fallback-after": numbers,
    "--manoeuvre": manoeuvre_texts,
    "--sensor-noise": st.one_of(
        texts,
        st.builds(lambda kind, value: f"{kind}:position={value}", st.sampled_from([*SENSOR_MODELS, "lidar"]), numbers),
    ),
}
SPAWN_FLAGS = {
    **RUN_FLAGS,
    "--processes": numbers,
    "--window": numbers,
    "--loss": numbers,
    "--delay-ms": numbers,
    "--vehicles": texts,
    "--namespace": texts,
    "--run-id": texts,
    "--domain-id": numbers,
    "--liveness-timeout": numbers,
    "--discovery": st.one_of(st.sampled_from(["auto", "ros", "server"]), texts),
}


def argument_vectors(flags: dict[str, st.SearchStrategy[str]]) -> st.SearchStrategy[list[str]]:
    pair = st.sampled_from(sorted(flags)).flatmap(lambda flag: flags[flag].map(lambda value: [flag, value]))
    return st.lists(pair, max_size=6).map(lambda pairs: [item for p in pairs for item in p])


def refused_or_valid(parse: Any) -> Any:
    """Run ``parse``; argparse's refusal (SystemExit 2) and a ParameterError are clear errors, anything else is not."""
    stderr = io.StringIO()
    try:
        with contextlib.redirect_stderr(stderr):
            return parse()
    except SystemExit as exit:
        assert exit.code == 2, stderr.getvalue()
        # a flag's value, or a stray token argparse names ("--clock -5": an optional value that looks like a flag)
        assert re.search(r"error: (argument |unrecognized arguments: )", stderr.getvalue()), stderr.getvalue()
    except ParameterError as error:
        assert str(error).startswith(f"{error.name}:")
    return None


@budget(300)
@given(argv=argument_vectors(RUN_FLAGS))
@example(argv=["--disturbance", "gramian-worst", "--r", "15"])  # the Gramian must not overflow (a ValueError)
@example(argv=["--disturbance", "gramian-worst:tf=NAN"])  # the size check must not parse the spec itself
@example(argv=["--disturbance", "gramian-worst:tf="])
def test_any_command_line_of_a_run_is_refused_clearly_or_valid(tmp_path_factory: pytest.TempPathFactory, argv: list[str]) -> None:
    parser = argparse.ArgumentParser(exit_on_error=True)
    add_run_arguments(parser)
    out = ["--out", str(tmp_path_factory.getbasetemp() / "runs")]
    config = refused_or_valid(lambda: config_from_args(parser.parse_args([*argv, *out])))
    if config is not None:
        assert config.params.N >= 1 and config.num_steps >= 1 and 0 < config.dt <= 10 and math.isfinite(config.duration)
        assert 0 <= config.seed < 2**64
        assert np.isfinite(config.params.r).all() and (config.params.m > 0).all()
        assert config.vehicles >= config.params.N and (config.roster is None or config.roster.recorded().any(axis=1).all())


@budget(300)
@given(argv=argument_vectors(SPAWN_FLAGS))
def test_any_command_line_of_spawn_platoon_is_refused_clearly_or_valid(tmp_path_factory: pytest.TempPathFactory, argv: list[str]) -> None:
    """The launcher's checks (the run, its layout, link and names), without starting anything."""
    parser = launch.build_parser()
    out = ["--out", str(tmp_path_factory.getbasetemp() / "runs")]

    def parse() -> Layout:
        args = parser.parse_args([*argv, *out])
        return launch.check_layout(args, launch.run_config(args).params.N)

    layout = refused_or_valid(parse)
    if layout is not None:
        indices, processes, discovery = layout
        assert 1 <= processes <= len(indices) and indices == sorted(indices)
        assert discovery in (Discovery.ROS, Discovery.SERVER)


yaml_values = st.recursive(
    st.one_of(st.none(), st.booleans(), st.integers(), st.floats(), texts),
    lambda children: st.one_of(st.lists(children, max_size=4), st.dictionaries(texts, children, max_size=4)),
    max_leaves=12,
)
params_documents = st.one_of(
    st.dictionaries(st.sampled_from(["N", "hp", "hd", "r", "a", "m", "spacing", "speed"]), yaml_values, max_size=6).map(yaml.safe_dump),
    yaml_values.map(yaml.safe_dump),
    texts,
)


@budget(300)
@given(document=st.one_of(params_documents.map(str.encode), st.binary(max_size=200)))
def test_any_params_file_is_refused_clearly_or_valid(tmp_path_factory: pytest.TempPathFactory, document: bytes) -> None:
    path = tmp_path_factory.getbasetemp() / "params.yaml"
    path.write_bytes(document)
    try:
        params = PlatoonParams.from_yaml(path)
    except ParameterError as error:
        assert error.name == "params" and str(path) in str(error)
        return
    assert params.N >= 1 and np.isfinite(params.r).all() and (params.m > 0).all()


@budget(400)
@given(text=scenario_texts, N=st.integers(1, 8), steps=st.integers(1, 50))
@example(text="constant:speed=1.634266486238469e+308", N=1, steps=11)  # an option this large must not give an infinite position
def test_any_scenario_is_refused_clearly_or_gives_finite_inputs(text: str, N: int, steps: int) -> None:
    params, dt = PlatoonParams.create(N), 0.1
    try:
        leader = parse_leader(text)
    except ParameterError as error:
        assert error.name == "leader"
    else:
        if leader.spec.kind != "bag":
            assert all(math.isfinite(v) for k in range(steps + 1) for v in leader.state(k * dt))
    try:
        disturbance = parse_disturbance(text, params, dt, steps)
    except ParameterError as error:
        assert error.name == "disturbance"
    else:
        if disturbance.spec.kind != "bag":
            forces = [disturbance.forces(k, lambda: np.zeros(N)) for k in range(steps)]
            assert np.isfinite(forces).all()


@budget(300)
@given(model_texts)
def test_any_law_vehicle_model_or_topology_is_refused_naming_its_flag_or_prints_back_to_itself(text: str) -> None:
    for parse, flag in ((parse_law, "law"), (parse_dynamics, "dynamics"), (parse_topology, "topology")):
        try:
            built = parse(text)
        except ParameterError as error:
            assert error.name == flag, error
            continue
        assert parse(str(built.spec)) == built, "its canonical spelling is the same law or model"


@budget(300)
@given(st.lists(link_texts, max_size=3))
def test_any_link_rule_is_refused_naming_link_or_prints_back_to_itself(texts: list[str]) -> None:
    try:
        plan = LinkPlan.parse(texts)
    except ParameterError as error:
        assert error.name == "link", error
    else:
        assert LinkPlan.parse(str(plan)) == plan, "its recorded spelling is the same plan"


@budget(500)
@given(data=st.binary(max_size=160), run_id=st.text(string.ascii_letters + string.digits, min_size=1, max_size=20))
def test_random_bytes_are_never_taken_for_a_message_of_the_run(data: bytes, run_id: str) -> None:
    """The nodes' codecs accept only this run's size, encapsulation and run ID; the bulk and generic decoders fail cleanly."""
    for codec in (StateCodec(run_id), DisturbanceCodec(run_id)):
        if codec.belongs(data):
            assert len(data) == codec.size and data[:4] == b"\x00\x01\x00\x00" and run_id.encode() in data
            codec.decode(data)
    for kind in ("state", "disturbance"):
        with contextlib.suppress(ValueError):
            decode([data, data], kind)
    for msgtype in (STATE_TYPE, DISTURBANCE_TYPE, CONFIG_TYPE):
        with contextlib.suppress(*CDR_ERRORS):
            typestore().deserialize_cdr(data, msgtype)
    with contextlib.suppress(BagError):
        decode_config(Path("fuzzed"), decode_config_fields(Path("fuzzed"), data))


@budget(300)
@given(flip=st.data())
def test_a_state_of_the_run_with_any_byte_flipped_is_still_decoded_or_rejected(flip: st.DataObject) -> None:
    codec = StateCodec("run42")
    message = bytearray(codec.encode(5_000_000_000, 3, 100, (1.0, 2.0, 0.5, 0.1, 0.0, -0.2)))
    at = flip.draw(st.integers(0, len(message) - 1))
    message[at] ^= flip.draw(st.integers(1, 255))
    ids_end = 12 + 4 + len("platoon") + 1 + 4 + len("run42") + 1  # frame_id and run_id, each with its length and NUL
    if codec.belongs(bytes(message)):
        assert len(codec.decode(bytes(message))) == 4
        assert at >= ids_end or at in range(4, 12), "only the stamp and the body can change unseen"
    else:
        assert at < 4 or 12 <= at < ids_end, "a flip outside the header never makes it foreign"


small_or_bad = st.sampled_from(["-1", "0", "1", "2", "3", "5", "nan", "inf", "1e9", "100000000", "x", "", "2,3", "3,-1", "0.5"])
TOOL_FLAGS = {
    "theory.py": (
        [st.sampled_from(["sigma-min", "bound", "stability-map", "critical-length", "hinf", "warp"])],
        {
            "--N": small_or_bad,
            "--hp": small_or_bad,
            "--hd": small_or_bad,
            "--n-max": small_or_bad,
            "--grid": small_or_bad,
            "--png": st.sampled_from(["/nonexistent/x.png", "/proc/x.png", "{tmp}/x.png", "{tmp}"]),
        },
    ),
    "analyze.py": (
        [st.sampled_from(["{tmp}/missing", "{tmp}", "/proc/self"])],
        {"--threshold": small_or_bad, "--out": st.sampled_from(["{tmp}/a", "/proc/x"])},
    ),
    "bag_info.py": ([st.sampled_from(["{tmp}/missing", "{tmp}", "/proc/self", ""])], {"--json": st.just("")}),
}


#: Flags every theory.py vector ends with: the defaults (a 21 x 21 stability map scanning N up to 30, hinf up to
#: N = 160) take minutes, a cost that is the computation's, not the parser's (tests/scripts/test_theory_cli.py runs
#: them); the last occurrence of a flag is the one argparse keeps.
THEORY_SIZE = st.tuples(st.just("--grid"), small_or_bad, st.just("--n-max"), small_or_bad, st.just("--N"), small_or_bad)


def tool_vectors(script: str) -> st.SearchStrategy[list[str]]:
    positional, flags = TOOL_FLAGS[script]
    size = THEORY_SIZE if script == "theory.py" else st.just(())
    return st.tuples(st.tuples(*positional), argument_vectors(flags), size).map(lambda parts: [*parts[0], *parts[1], *parts[2]])


@pytest.mark.parametrize("script", sorted(TOOL_FLAGS))
@budget(60)
@given(data=st.data())
def test_any_command_line_of_the_tools_is_refused_clearly_or_run(tmp_path_factory: pytest.TempPathFactory, script: str, data: Any) -> None:
    """theory.py, analyze.py and bag_info.py run in this process: exit 0 or 2, and never a traceback."""
    import importlib
    import sys

    from tests.helpers import SCRIPTS

    sys.path.insert(0, str(SCRIPTS))
    module = importlib.import_module(script.removesuffix(".py"))
    tmp = tmp_path_factory.mktemp("tool")
    argv = [arg.format(tmp=tmp) for arg in data.draw(tool_vectors(script)) if arg != ""]
    stdout, stderr = io.StringIO(), io.StringIO()
    try:
        with contextlib.redirect_stdout(stdout), contextlib.redirect_stderr(stderr):
            code = module.main(argv)
    except SystemExit as exit:
        code = exit.code
    assert code in (0, 2), f"{script} {argv}: exit {code}\n{stderr.getvalue()}"
    if code == 2:
        assert "error" in stderr.getvalue(), stderr.getvalue()


@pytest.mark.parametrize("tool", ["replay", "graph"])
@budget(200)
@given(data=st.data())
def test_any_command_line_of_replay_bag_and_topic_parses_or_is_refused(tool: str, data: Any) -> None:
    """Their parsers (the nodes start only after): every number and pattern is checked where it is parsed."""
    from platoon_nodes import graph, replay

    module = {"replay": replay, "graph": graph}[tool]
    command = "RUN_DIR" if tool == "replay" else data.draw(st.sampled_from(["hz", "echo"]))
    flags = {
        "RUN_DIR": {
            "--rate": numbers,
            "--regex": texts,
            "--exclude-regex": texts,
            "--start-offset": numbers,
            "--clock": numbers,
            "--playback-duration": numbers,
            "--playback-until-sec": numbers,
            "--read-ahead-queue-size": numbers,
        },
        "hz": {"--window": numbers, "--duration": numbers, "--timeout": numbers},
        "echo": {"--count": numbers, "--timeout": numbers, "--field": texts},
    }[command]
    head = [command] if tool == "replay" else [command, "/platoon/leader/state"]
    argv = [*head, *data.draw(argument_vectors(flags))]
    args = refused_or_valid(lambda: module.build_parser().parse_args(argv))
    if args is not None and tool == "replay":
        for pattern in (args.regex, args.exclude_regex):
            if pattern is not None:
                re.compile(pattern)
        assert args.read_ahead_queue_size >= 1
