"""The ROS 2 arm path: CDR, keys, the robot file, and serve-sim <-> Ros2Robot over Zenoh.

The end-to-end and fault tests run ``edgecut serve-sim`` in its own process on a free TCP
port (no scouting) in stepped time, and the robot in this process or in an ``edgecut
run --robot`` process: a real socket with eclipse-zenoh on both sides. Ages are measured
on the simulated clock; the only wall-clock timeout is the silent publisher's, and its
assertions are about what happened (the outcome, the targets sent), not when.
"""

from __future__ import annotations

import json
import os
import queue
import socket
import subprocess
import sys
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

pytest.importorskip("zenoh")

from edgecut.exceptions import ConfigError, InvalidValueError  # noqa: E402
from edgecut.realarm import (  # noqa: E402
    Fault,
    FaultPlan,
    parse_fault,
    run_robot_trial,
)
from edgecut.ros2.cdr import (  # noqa: E402
    FLOAT64_MULTI_ARRAY,
    JOINT_STATE,
    JOINT_TRAJECTORY,
    STRING,
    MalformedMessage,
    decode_attachment,
    decode_command,
    decode_joint_state,
    encode_attachment,
    encode_command,
    encode_joint_state,
    type_hash,
)
from edgecut.ros2.file import TransportSection, load_robot_file  # noqa: E402
from edgecut.ros2.liveliness import (  # noqa: E402
    BEST_EFFORT,
    KEEP_ALL,
    PUBLISHER,
    SUBSCRIPTION,
    TRANSIENT_LOCAL,
    QoS,
    endpoint_token,
    node_token,
    qos_keyexpr,
)
from edgecut.ros2.transport import ZenohTransport, key_expression  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
EDGECUT = [sys.executable, "-m", "edgecut.cli"]


# --------------------------------------------------------------------------- wire format
def test_type_hashes_are_the_ones_ros2_publishes() -> None:
    # As `ros2 topic info -v` and rmw_zenoh keys show them on Jazzy.
    assert type_hash("sensor_msgs/msg/JointState") == (
        "RIHS01_a13ee3a330e346c9d87b5aa18d24e11690752bd33a0350f11c5882bc9179260e"
    )
    assert type_hash("std_msgs/msg/Float64MultiArray") == (
        "RIHS01_1025ddc6b9552d191f89ef1a8d2f60f3d373e28b283d8891ddcc974e8c55397f"
    )
    assert type_hash("std_msgs/msg/String") == (
        "RIHS01_df668c740482bbd48fb39d76a70dfd4bd59db1288021743503259e948f6b1a18"
    )


def test_key_expressions_follow_rmw_zenoh_and_the_ros2dds_bridge() -> None:
    rmw = TransportSection(connect=["tcp/127.0.0.1:7447"], domain_id=3)
    assert key_expression(rmw, "/joint_states", "sensor_msgs/msg/JointState") == (
        "3/joint_states/sensor_msgs::msg::dds_::JointState_/"
        + type_hash("sensor_msgs/msg/JointState")
    )
    assert key_expression(rmw, "/a/b", "std_msgs/msg/String", subscribe=True) == (
        "3/a/b/std_msgs::msg::dds_::String_/*"
    )
    dds = TransportSection(connect=["tcp/h:1"], format="ros2dds", namespace="/arm1")
    assert key_expression(dds, "/joint_states", "sensor_msgs/msg/JointState") == "arm1/joint_states"
    assert dds.attachment_layout == "none" and rmw.attachment_layout == "rmw_zenoh"


# --------------------------------------------------------------------------- the ROS 2 graph
# Keys rmw_zenoh itself declared. DESIGN: rmw_zenoh's docs/design.md (rolling), "Graph
# Cache", the examples with demo_nodes_cpp's listener and talker (ROS_DOMAIN_ID=2; the talker
# publishes with depth 7). ROS2CLI: captured from `ros2 topic echo /chatter` (quoted in a
# roslibrust Zenoh test bed): the CLI's node and its subscription (depth 5).
STRING_HASH = "RIHS01_df668c740482bbd48fb39d76a70dfd4bd59db1288021743503259e948f6b1a18"
DESIGN_LISTENER = "@ros2_lv/2/aac3178e146ba6f1fc6e6a4085e77f21/0/0/NN/%/%/listener"
DESIGN_LISTENER_SUB = (
    "@ros2_lv/2/aac3178e146ba6f1fc6e6a4085e77f21/0/10/MS/%/%/listener/%chatter/"
    f"std_msgs::msg::dds_::String_/{STRING_HASH}/::,10:,:,:,,"
)
DESIGN_TALKER_PUB = (
    "@ros2_lv/2/8b20917502ee955ac4476e0266340d5c/0/10/MP/%/%/talker/%chatter/"
    f"std_msgs::msg::dds_::String_/{STRING_HASH}/::,7:,:,:,,"
)
ROS2CLI_NODE = "@ros2_lv/0/22363ddafe5dc19901b95b42cce0393b/0/0/NN/%/%/_ros2cli_1106"
ROS2CLI_SUB = (
    "@ros2_lv/0/22363ddafe5dc19901b95b42cce0393b/0/4/MS/%/%/_ros2cli_1106/%chatter/"
    f"std_msgs::msg::dds_::String_/{STRING_HASH}/::,5:,:,:,,"
)


def test_liveliness_keys_are_the_ones_rmw_zenoh_declares() -> None:
    zid = "aac3178e146ba6f1fc6e6a4085e77f21"
    assert node_token(2, zid, 0, "listener") == DESIGN_LISTENER
    string = "std_msgs/msg/String"
    assert endpoint_token(SUBSCRIPTION, 2, zid, 0, 10, "listener", "/chatter", string) == (
        DESIGN_LISTENER_SUB
    )
    talker = "8b20917502ee955ac4476e0266340d5c"
    assert (
        endpoint_token(PUBLISHER, 2, talker, 0, 10, "talker", "/chatter", string, qos=QoS(depth=7))
        == DESIGN_TALKER_PUB
    )
    cli = "22363ddafe5dc19901b95b42cce0393b"
    assert node_token(0, cli, 0, "_ros2cli_1106") == ROS2CLI_NODE
    assert (
        endpoint_token(
            SUBSCRIPTION, 0, cli, 0, 4, "_ros2cli_1106", "/chatter", string, qos=QoS(depth=5)
        )
        == ROS2CLI_SUB
    )


def test_liveliness_names_are_mangled_and_the_qos_written_against_rmw_zenohs_defaults() -> None:
    # liveliness_utils.cpp's mangle_name: '/' -> '%'; qos_to_keyexpr: empty where the
    # profile is rmw_zenoh's default (qos.cpp: reliable, volatile, keep last 42).
    key = endpoint_token(
        PUBLISHER, 0, "ab", 3, 5, "edgecut", "/arm1/forward_position_controller/commands",
        "std_msgs/msg/Float64MultiArray", namespace="/arm1",
        qos=QoS(reliability=BEST_EFFORT, durability=TRANSIENT_LOCAL, history=KEEP_ALL, depth=42),
    )  # fmt: skip
    assert key == (
        "@ros2_lv/0/ab/3/5/MP/%/%arm1/edgecut/%arm1%forward_position_controller%commands/"
        "std_msgs::msg::dds_::Float64MultiArray_/"
        + type_hash("std_msgs/msg/Float64MultiArray")
        + "/2:1:2,:,:,:,,"
    )
    assert qos_keyexpr(QoS(depth=42)) == "::,:,:,:,,"
    assert node_token(0, "ab", 0, "n", namespace="/a/b").endswith("/NN/%/%a%b/n")


@pytest.mark.parametrize(
    ("call", "match"),
    [
        (lambda: node_token(0, "ab", 0, "my-node"), r"node name must be a ROS 2 name.*'my-node'"),
        (lambda: node_token(0, "AB", 0, "n"), r"zid must be a Zenoh id in lowercase hex; got 'AB'"),
        (lambda: node_token(233, "ab", 0, "n"), r"domain_id must be in \[0, 232\]; got 233"),
        (lambda: node_token(0, "ab", 0, "n", namespace="arm"), r"namespace must be '/' or"),
        (lambda: QoS(depth=0), r"QoS depth must be an integer >= 1; got 0"),
        (lambda: QoS(reliability=0), r"QoS reliability must be one of \[1, 2\]; got 0"),
        (
            lambda: endpoint_token("XX", 0, "ab", 0, 1, "n", "/t", STRING),  # type: ignore[arg-type]
            r"kind must be 'MP' or 'MS'; got 'XX'",
        ),
        (
            lambda: endpoint_token(PUBLISHER, 0, "ab", 0, 1, "n", "t", STRING),
            r"topic must be a fully qualified name like '/a/b'; got 't'",
        ),
    ],
)
def test_a_token_ros_2_would_refuse_is_refused(call, match) -> None:  # type: ignore[no-untyped-def]
    with pytest.raises(InvalidValueError, match=match):
        call()


def _observe(port: int, domain: int) -> tuple[object, queue.SimpleQueue[tuple[str, str]]]:
    """A plain Zenoh session watching the graph's tokens (what an rmw_zenoh node sees)."""
    import zenoh

    cfg = zenoh.Config()
    cfg.insert_json5("scouting/multicast/enabled", "false")
    cfg.insert_json5("scouting/gossip/enabled", "false")
    cfg.insert_json5("connect/endpoints", json.dumps([f"tcp/127.0.0.1:{port}"]))
    session = zenoh.open(cfg)
    seen: queue.SimpleQueue[tuple[str, str]] = queue.SimpleQueue()
    session.liveliness().declare_subscriber(
        f"@ros2_lv/{domain}/**",
        lambda sample: seen.put((str(sample.kind), str(sample.key_expr))),
        history=True,
    )
    return session, seen


def _until(seen: queue.SimpleQueue[tuple[str, str]], kind: str, keys: set[str]) -> None:
    got: set[str] = set()
    while got != keys:  # the get's timeout only guards against a hang
        what, key = seen.get(timeout=120)
        assert key in keys, key
        if kind in what:
            got.add(key)


def test_the_graph_sees_the_node_and_its_topics_until_the_transport_closes() -> None:
    port = _free_port()
    section = TransportSection(listen=[f"tcp/127.0.0.1:{port}"], domain_id=7, namespace="arm1")
    transport = ZenohTransport(section, node="edgecut_test")
    observer, seen = _observe(port, 7)
    try:
        transport.publisher("/forward_position_controller/commands", FLOAT64_MULTI_ARRAY)
        transport.subscribe("/joint_states", JOINT_STATE, "state")
        zid = transport.zid
        command = "/arm1/forward_position_controller/commands"
        expected = [
            node_token(7, zid, 0, "edgecut_test", namespace="/arm1"),
            endpoint_token(
                PUBLISHER, 7, zid, 0, 1, "edgecut_test", command, FLOAT64_MULTI_ARRAY,
                namespace="/arm1",
            ),
            endpoint_token(
                SUBSCRIPTION, 7, zid, 0, 2, "edgecut_test", "/arm1/joint_states", JOINT_STATE,
                namespace="/arm1",
            ),
        ]  # fmt: skip
        assert transport.tokens == expected
        _until(seen, "PUT", set(expected))
        transport.close()
        assert transport.tokens == []
        _until(seen, "DELETE", set(expected))
    finally:
        transport.close()
        observer.close()  # type: ignore[attr-defined]


def test_the_ros2dds_bridge_announces_the_graph_itself_so_edgecut_declares_nothing() -> None:
    section = TransportSection(listen=[f"tcp/127.0.0.1:{_free_port()}"], format="ros2dds")
    rmw = section.model_copy(update={"format": "rmw_zenoh"})
    with pytest.raises(InvalidValueError, match=r"node name must be a ROS 2 name.*'serve-sim'"):
        ZenohTransport(rmw, node="serve-sim")  # refused before the session opens
    with ZenohTransport(section, node="serve-sim") as transport:  # a name only DDS would see
        transport.publisher("/joint_states", JOINT_STATE)
        transport.subscribe("/clock", "rosgraph_msgs/msg/Clock", "clock")
        assert transport.tokens == []


@pytest.mark.parametrize("layout", ["rmw_zenoh", "keyed"])
def test_attachment_round_trips(layout: str) -> None:
    raw = encode_attachment(7, 123456789, bytes(range(16)), layout)  # type: ignore[arg-type]
    assert raw is not None
    assert decode_attachment(raw) == (7, 123456789, bytes(range(16)))


def test_messages_round_trip_through_cdr() -> None:
    names = ("a", "b", "c")
    raw = encode_joint_state(
        12.345678901, names, np.r_[1.0, 2, 3], np.r_[0.1, 0.2, 0.3], np.r_[4.0, 5, 6]
    )
    assert raw[:4] == b"\x00\x01\x00\x00"  # CDR little-endian encapsulation
    msg = decode_joint_state(raw)
    assert msg.names == names and abs(msg.stamp - 12.345678901) < 1e-9
    assert msg.effort.tolist() == [4.0, 5.0, 6.0]
    for kind in (FLOAT64_MULTI_ARRAY, JOINT_TRAJECTORY):
        cmd = encode_command(kind, names, np.r_[0.5, -0.5, 1.0], 0.01)
        assert decode_command(kind, cmd, names).tolist() == [0.5, -0.5, 1.0]


@settings(max_examples=60, deadline=None)
@given(st.binary(max_size=200))
def test_garbage_is_always_a_malformed_message(raw: bytes) -> None:
    try:
        decode_joint_state(raw)
    except MalformedMessage:
        pass


def test_faults_route_the_states_as_documented() -> None:
    def run(fault: Fault) -> list[list[bytes]]:
        f = FaultPlan([fault])
        return [f.route(k, bytes([k])) for k in range(1, 7)]

    assert run(parse_fault("drop@2"))[1] == []
    assert run(parse_fault("duplicate@2"))[1] == [b"\x02", b"\x02"]
    assert run(parse_fault("reorder@2"))[1:3] == [[], [b"\x03", b"\x02"]]
    assert run(parse_fault("delay@2:2"))[1:5] == [[], [], [b"\x02"], [b"\x03"]]
    assert run(parse_fault("stop@3"))[2:] == [[], [], [], []]
    assert run(parse_fault("malformed@1"))[0] != [b"\x01"]


# --------------------------------------------------------------------------- robot files
def test_the_example_robot_files_are_valid() -> None:
    for path in sorted((ROOT / "configs" / "robots").glob("*.toml")):
        robot = load_robot_file(path)
        assert robot.control_dt > 0.0, path


def test_a_robot_file_with_an_unknown_key_names_the_file_and_the_key(tmp_path: Path) -> None:
    bad = tmp_path / "bad.toml"
    bad.write_text('[transport]\nconnect = ["tcp/127.0.0.1:1"]\n[safety]\nmax_age = 1\n')
    with pytest.raises(ConfigError, match=r"bad\.toml.*unknown key 'safety\.max_age'"):
        load_robot_file(bad)


URDF_ARM = 'model = "urdf"\nurdf = "a.urdf"\ntool_link = "tool0"'


@pytest.mark.parametrize(
    ("old", "new", "match"),
    [
        ('model = "pr2"', URDF_ARM + "\ntool_offset = [0.0, 0.1]",
         r"'arm\.tool_offset': must be 3 values \(x, y, z\) \[m\]; got 2: \[0\.0, 0\.1\]$"),
        ('model = "pr2"', URDF_ARM + "\ntool_quaternion = [1.0, 1.0, 0.0, 0.0]",
         r"'arm\.tool_quaternion': must be a unit quaternion \(w, x, y, z\); got \[1\.0, 1"),
        ('model = "pr2"', URDF_ARM + "\nposture = [0.0, inf]",
         r"'arm\.posture\[1\]': Input should be a finite number; got inf$"),
        ('model = "pr2"', 'model = "pr2"\njoints = ["a", "a"]',
         r"'arm\.joints': must not repeat a name; got \['a', 'a'\]$"),
        ('model = "pr2"', 'model = "pr2"\njoints = ["a", " "]', r"'arm\.joints': must be joint"),
        ('model = "pr2"', 'model = "kuka"', r"'arm\.model': Input should be 'pr2' or 'urdf'"),
        ("max_bad_ticks = 5", "max_bad_ticks = 5\nvelocity = [1.0, 0.0]",
         r"'safety\.velocity': must be speeds > 0 \[rad/s\]; got \[1\.0, 0\.0\]$"),
        ("max_bad_ticks = 5", "max_bad_ticks = 5\nlower = [0.0]\nupper = [1.0, 1.0]",
         r"'safety\.lower' and 'safety\.upper' must have as many values; got 1 and 2$"),
        ("max_bad_ticks = 5", "max_bad_ticks = true",
         r"'safety\.max_bad_ticks': Input should be a valid integer; got True$"),
        ("silence_timeout = 10.0", "silence_timeout = inf",
         r"'safety\.silence_timeout': Input should be a finite number; got inf$"),
        ("domain_id = 0", 'domain_id = 0\nnamespace = "arm 1"',
         r"'transport\.namespace': must be a ROS 2 namespace like 'arm1'.*got 'arm 1'$"),
        ('"tcp/127.0.0.1:7448"', '"tcp/127.0.0.1:70000"', r"'transport\.connect': each endpoint"),
        ('connect = ["tcp/127.0.0.1:7448"]', 'connect = "tcp/127.0.0.1:7448"',
         r"'transport\.connect': Input should be a valid list; got 'tcp/127\.0\.0\.1:7448'$"),
        ('connect = ["tcp/127.0.0.1:7448"]', "connect = []",
         r"'transport\.connect' or 'transport\.listen' must give an endpoint"),
        ('mode = "peer"', 'mode = "router"', r"'transport\.mode': Input should be 'peer' or"),
        ('clock = "/clock"', 'clock = ""', r"'topics\.clock' must not be empty$"),
        ('command_type = "std_msgs/msg/Float64MultiArray"', 'command_type = "std_msgs/msg/String"',
         r"'topics\.command_type': must be one of std_msgs/msg/Float64MultiArray, trajectory"),
        ('sim = "/edgecut/sim"', 'sim = "/edgecut/sim/"', r"'topics\.sim': must be an absolute"),
        ('name = "pr2-sim"', 'name = ""', r"'name': String should have at least 1 character"),
        ('name = "pr2-sim"', "name = 3", r"'name': Input should be a valid string; got 3$"),
    ],
)  # fmt: skip
def test_every_bad_key_of_a_robot_file_is_named_by_its_dotted_path(
    tmp_path: Path, old: str, new: str, match: str
) -> None:
    text = (ROOT / "configs" / "robots" / "sim.toml").read_text()
    assert old in text
    bad = tmp_path / "bad.toml"
    bad.write_text(text.replace(old, new, 1))
    with pytest.raises(ConfigError, match=r"^robot file '.*bad\.toml': (.*; )?" + match):
        load_robot_file(bad)


# --------------------------------------------------------------------------- over Zenoh
def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def _robot_file(path: Path, port: int, **safety: object) -> Path:
    text = (ROOT / "configs" / "robots" / "sim.toml").read_text()
    text = text.replace("tcp/127.0.0.1:7448", f"tcp/127.0.0.1:{port}")
    for key, value in safety.items():
        text = "\n".join(
            f"{key} = {value}" if line.split("=")[0].strip() == key else line
            for line in text.splitlines()
        )
    path.write_text(text + "\n")
    return path


@pytest.fixture(scope="module")
def served(tmp_path_factory: pytest.TempPathFactory):  # type: ignore[no-untyped-def]
    """serve-sim in its own process; the robot file the clients use."""
    port = _free_port()
    folder = tmp_path_factory.mktemp("ros2")
    path = _robot_file(folder / "sim.toml", port)
    env = {**os.environ, "PYTHONUNBUFFERED": "1"}
    proc = subprocess.Popen(
        [*EDGECUT, "serve-sim", "--robot", str(path)],
        stdout=subprocess.PIPE,
        stderr=subprocess.DEVNULL,
        text=True,
        env=env,
    )
    try:
        assert proc.stdout is not None
        line = proc.stdout.readline()
        assert line.startswith("ready "), line
        yield path, port
    finally:
        proc.terminate()
        proc.wait(timeout=60)


@pytest.fixture(scope="module")
def nominal():  # type: ignore[no-untyped-def]
    from edgecut.campaign import TrialSpec
    from edgecut.config import Scenario
    from edgecut.dmp import CartesianDMP
    from edgecut.sim import CuttingEnv

    scenario = Scenario.default()
    spec = TrialSpec.from_scenario(scenario)
    return scenario, CartesianDMP.from_dict(spec.dmp_dict), CuttingEnv(scenario)


def _in_process(nominal, seed: int):  # type: ignore[no-untyped-def]
    from edgecut.trial import run_trial

    _, dmp, env = nominal
    return run_trial(env, dmp, None, seed=seed)


def _robot(path: Path, nominal, **file_changes: object):  # type: ignore[no-untyped-def]
    from edgecut.ros2 import Ros2Robot

    robot_file = load_robot_file(path)
    if file_changes:
        safety = robot_file.safety.model_copy(update=file_changes)
        robot_file = robot_file.model_copy(update={"safety": safety})
    robot = Ros2Robot(robot_file)
    robot.scenario = nominal[0]  # type: ignore[attr-defined]
    return robot


def test_a_trial_over_zenoh_is_the_in_process_trial(served, nominal) -> None:  # type: ignore[no-untyped-def]
    path, _ = served
    expected = _in_process(nominal, 3)
    robot = _robot(path, nominal)
    try:
        rec = run_robot_trial(robot, nominal[1], None, seed=3)
    finally:
        robot.close()
    assert (rec.outcome, rec.outcome_time, rec.reason) == (
        expected.outcome,
        expected.outcome_time,
        expected.reason,
    )
    assert rec.n_ticks == expected.n_ticks
    quantum = nominal[0].sensor.quantum
    assert np.max(np.abs(rec.effort - expected.effort)) <= quantum + 1e-12
    np.testing.assert_allclose(rec.q, expected.q, atol=1e-9)
    np.testing.assert_allclose(rec.q_target, expected.q_target, atol=1e-9)
    assert rec.truth["medium"].tolist() == expected.truth["medium"].tolist()
    assert not [e for e in rec.events if e["what"] != "robot"]
    assert rec.config_hash == expected.config_hash


def test_a_fruit_sessions_segment_over_zenoh_is_the_in_process_segment(served, nominal) -> None:  # type: ignore[no-untyped-def]
    from edgecut.realarm.trials import session_seeds
    from edgecut.trial import run_trial

    path, _ = served
    _, dmp, env = nominal
    seeds, segments = session_seeds(11, 2, 2)
    expected = run_trial(env, dmp, None, seed=seeds[1], segment=segments[1])
    fresh = run_trial(env, dmp, None, seed=seeds[1])  # the same seed, a fresh fruit
    robot = _robot(path, nominal)
    try:
        rec = run_robot_trial(robot, dmp, None, seed=seeds[1], segment=segments[1])
    finally:
        robot.close()
    assert (rec.fruit_seed, rec.segment_index) == segments[1]
    assert (rec.outcome, rec.outcome_time) == (expected.outcome, expected.outcome_time)
    assert rec.n_ticks == expected.n_ticks
    np.testing.assert_allclose(rec.q, expected.q, atol=1e-9)
    assert rec.truth["medium"].tolist() == expected.truth["medium"].tolist()
    n = min(fresh.n_ticks, rec.n_ticks)  # serve-sim cut that segment, not a fresh fruit
    assert not np.allclose(rec.truth["edge"][:n], fresh.truth["edge"][:n], atol=1e-9)


def test_edgecut_run_robot_in_another_process_prints_the_in_process_outcome(
    served, nominal
) -> None:  # type: ignore[no-untyped-def]
    path, _ = served
    expected = _in_process(nominal, 5)
    out = subprocess.run(
        [*EDGECUT, "run", "--robot", str(path), "--seed", "5"],
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert out.returncode == 0, out.stderr
    assert out.stdout.strip() == (
        f"seed 5: {expected.outcome} at {expected.outcome_time:.2f} s: {expected.reason}"
    )


def test_edgecut_collect_robot_cuts_a_fruit_session_and_says_what_to_place(
    served, nominal, tmp_path: Path
) -> None:  # type: ignore[no-untyped-def]
    from edgecut.store import TrialStore

    path, _ = served
    store = tmp_path / "store"
    out = subprocess.run(
        [*EDGECUT, "collect", "--robot", str(path), "--trials", "1", "--segments-per-fruit",
         "2", "--out", str(store)],
        capture_output=True, text=True, timeout=600,
    )  # fmt: skip
    assert out.returncode == 0, out.stderr
    lines = out.stdout.splitlines()
    assert "fruit 0: place a new fruit for its segment 1 of 2" in lines
    assert "fruit 0: turn it to its next segment, 2 of 2" in lines
    recs = [TrialStore(store, mode="r").read(i) for i in range(2)]
    assert [(r.fruit_index, r.segment_index) for r in recs] == [(0, 0), (0, 1)]
    assert recs[0].fruit_seed == recs[1].fruit_seed


def test_edgecut_run_robot_session_cuts_the_next_segment_the_person_names(
    served, nominal, tmp_path: Path
) -> None:  # type: ignore[no-untyped-def]
    from edgecut.seeding import segment_seed, trial_seed
    from edgecut.trial import run_trial

    path, _ = served
    _, dmp, env = nominal
    session = str(tmp_path / "session")
    lines = []
    for extra in (["--new-fruit"], []):
        out = subprocess.run(
            [*EDGECUT, "run", "--robot", str(path), "--session", session, "--seed", "4", *extra],
            capture_output=True, text=True, timeout=300,
        )  # fmt: skip
        assert out.returncode == 0, out.stderr
        lines.append(out.stdout.strip())
    fruit_seed = trial_seed(4, 0)
    for k, line in enumerate(lines):
        seed = segment_seed(fruit_seed, k)
        expected = run_trial(env, dmp, None, seed=seed, segment=(fruit_seed, k))
        assert line == (
            f"fruit 0, segment {k + 1}: seed {seed}: {expected.outcome} at "
            f"{expected.outcome_time:.2f} s: {expected.reason}"
        )


def _faulty(served, nominal, faults: list[str], **file_changes: object):  # type: ignore[no-untyped-def]
    path, _ = served
    robot = _robot(path, nominal, **file_changes)
    robot.sim_faults = faults
    try:
        rec = run_robot_trial(robot, nominal[1], None, seed=3)
        received = robot.sim_status()["commands"]
    finally:
        robot.close()
    kinds = [e["what"] for e in rec.events]
    # The targets the sim received are the ones the robot sent: one per recorded tick.
    assert received == robot.sent == rec.n_ticks - 1
    return rec, kinds


def test_a_state_one_tick_late_is_within_the_age_limit(served, nominal) -> None:  # type: ignore[no-untyped-def]
    expected = _in_process(nominal, 3)
    rec, kinds = _faulty(served, nominal, ["delay@20:1"])
    assert kinds.count("bad_tick") == 1  # tick 20: its state comes at tick 21
    assert rec.outcome == expected.outcome and rec.outcome_time == expected.outcome_time


def test_states_delayed_past_the_age_limit_abort_the_trial(served, nominal) -> None:  # type: ignore[no-untyped-def]
    rec, kinds = _faulty(served, nominal, ["delay@20:2"])
    assert rec.outcome == "aborted" and "bad ticks in a row" in rec.reason
    stale = [e for e in rec.events if e["what"] == "stale_state"]
    assert stale and all(abs(e["age"] - 0.02) < 1e-6 for e in stale)
    # No fresh state after tick 19 was ever taken: the last recorded state is tick 19's.
    assert np.all(rec.t[20:] == rec.t[19])
    assert rec.n_ticks - 1 == 20 + 5 - 1  # aborted at the 5th bad tick: nothing after


@pytest.mark.parametrize(
    ("fault", "event"),
    [
        ("drop@20", None),
        ("duplicate@20", "duplicate_state"),
        ("reorder@20", "out_of_order_state"),
        ("malformed@20", "malformed_state"),
    ],
)
def test_a_lost_or_garbled_state_is_one_bad_tick(served, nominal, fault, event) -> None:  # type: ignore[no-untyped-def]
    expected = _in_process(nominal, 3)
    rec, kinds = _faulty(served, nominal, [fault])
    if event is not None:
        assert event in kinds
    assert kinds.count("bad_tick") == (0 if fault.startswith("duplicate") else 1)
    # A bad tick repeats the last fresh state (same time), and the open-loop cut is the same.
    assert rec.outcome == expected.outcome and rec.outcome_time == expected.outcome_time


def test_a_publisher_that_stops_aborts_and_nothing_more_is_sent(served, nominal) -> None:  # type: ignore[no-untyped-def]
    rec, kinds = _faulty(served, nominal, ["stop@20"], silence_timeout=3.0)
    assert rec.outcome == "aborted" and "silent" in rec.reason
    assert kinds[-1] == "abort"


def test_a_joint_the_arm_does_not_publish_is_refused_at_reset(served, nominal) -> None:  # type: ignore[no-untyped-def]
    path, _ = served
    robot = _robot(path, nominal)
    robot.joint_names = (*robot.joint_names[:6], "r_wrist_rol_joint")
    try:
        with pytest.raises(ConfigError, match=r"r_wrist_rol_joint.*not in the JointState"):
            robot.reset(seed=1)
    finally:
        robot.close()


def test_a_robot_file_with_a_wrong_joint_name_is_one_line(tmp_path: Path) -> None:
    path = _robot_file(tmp_path / "r.toml", _free_port())
    path.write_text(
        path.read_text().replace('model = "pr2"', 'model = "pr2"\njoints = ["r_shoulder_pan"]')
    )
    from typer.testing import CliRunner

    from edgecut.cli import app

    out = CliRunner().invoke(app, ["run", "--robot", str(path)])
    assert out.exit_code == 2
    line = out.stderr.strip()
    assert line.count("\n") == 0 and "r_shoulder_pan" in line and str(path) in line
    assert line.startswith("edgecut: error: ") and "Traceback" not in out.output


# ----------------------------------------------------- every key of the shipped robot files
def _robot_key_cases() -> list[tuple[str, tuple[str | int, ...], object]]:
    """A case per key of each shipped robot file: the value of the wrong TOML type."""
    import tomllib

    out = []
    for path in sorted((ROOT / "configs" / "robots").glob("*.toml")):
        data = tomllib.loads(path.read_text(encoding="utf-8"))
        stack: list[tuple[tuple[str | int, ...], object]] = [((), data)]
        while stack:
            loc, node = stack.pop()
            if isinstance(node, dict):
                stack.extend(((*loc, k), v) for k, v in node.items())
            elif isinstance(node, list):
                stack.extend(((*loc, i), v) for i, v in enumerate(node))
            else:
                out.append((path.name, loc, 3 if isinstance(node, str) else "bad"))
    return sorted(out, key=lambda c: (c[0], str(c[1])))


ROBOT_KEY_CASES = _robot_key_cases()


def _robot_key(loc: tuple[str | int, ...]) -> str:
    return "".join(f"[{k}]" if isinstance(k, int) else f".{k}" for k in loc).lstrip(".")


@pytest.mark.parametrize(
    ("name", "loc", "value"),
    ROBOT_KEY_CASES,
    ids=[f"{n}:{_robot_key(loc)}" for n, loc, _ in ROBOT_KEY_CASES],
)
def test_a_bad_value_of_any_key_of_a_shipped_robot_file_names_it(
    tmp_path: Path, name: str, loc: tuple[str | int, ...], value: object
) -> None:
    import tomllib

    src = ROOT / "configs" / "robots" / name
    data = tomllib.loads(src.read_text(encoding="utf-8"))
    node: Any = data
    for k in loc[:-1]:
        node = node[k]
    node[loc[-1]] = value
    bad = tmp_path / name
    bad.write_text(_toml(data), encoding="utf-8")
    for extra in src.parent.glob("*.urdf"):  # a file the robot file names beside it
        (tmp_path / extra.name).write_text(extra.read_text(encoding="utf-8"), encoding="utf-8")
    key = _robot_key(loc)
    head = key.split("[")[0]
    with pytest.raises(ConfigError) as err:
        load_robot_file(bad).build_arm()
    assert f"robot file '{bad}'" in str(err.value)
    assert f"'{key}'" in str(err.value) or f"'{head}'" in str(err.value), str(err.value)


def _toml(data: dict[str, Any]) -> str:
    """``data`` (top-level keys, then one table per section) as TOML."""

    def value(v: Any) -> str:
        if isinstance(v, bool):
            return "true" if v else "false"
        if isinstance(v, list):
            return "[" + ", ".join(value(x) for x in v) + "]"
        if isinstance(v, str):
            return json.dumps(v)
        return repr(v)

    lines = [f"{k} = {value(v)}" for k, v in data.items() if not isinstance(v, dict)]
    for k, v in data.items():
        if isinstance(v, dict):
            lines.append(f"[{k}]")
            lines.extend(f"{kk} = {value(vv)}" for kk, vv in v.items())
    return "\n".join(lines) + "\n"


def test_every_key_of_the_shipped_robot_files_is_checked() -> None:
    names = {n for n, _, _ in ROBOT_KEY_CASES}
    assert names >= {"sim.toml", "franka.toml", "ur.toml", "ur5e-sim.toml"}
    assert len(ROBOT_KEY_CASES) > 60
