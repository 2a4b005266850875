"""`bat-opt export --format rosbag2`: the ROS 2 bag (bat_opt.trajectory.rosbag) read back with
rosbags' own AnyReader (not bat_opt's reader) and compared with the CSV, JSON and NPZ exports of
the same plan, sample by sample; and the bag's directory written all or nothing."""

import json

import numpy as np
import pytest
from rosbags.highlevel import AnyReader

from bat_opt.trajectory import rosbag
from bat_opt.trajectory.export import FORMATS, read
from bat_opt.trajectory.wam import JOINT_NAMES

from conftest import EXAMPLES, run_cli, run_quiet

NS = 1_000_000_000

#: name -> (problem arguments, expected exit code). The capsule started at (2, -2.5) swings in the
#: mirrored Theta_2 branch: WAM joint 4 turns against theta2 (and joint 3 at pi fails its range
#: check, exit 1, but the files are written), so the effort's sign mapping is exercised.
CASES = {
    "default": ([], 0),
    "fig8b_hexagon": ([EXAMPLES / "fig8b_hexagon.toml"], 0),
    "default at 300 Hz": (["--rate", "300"], 0),     # 1/300 s is not a whole number of nanoseconds
    "capsule, mirrored branch": (["{mirrored}"], 1),
}


_cli = run_quiet


@pytest.fixture(scope="module", params=list(CASES))
def exported(request, tmp_path_factory):
    """One plan exported in all four formats through the CLI, the bag read with AnyReader."""
    tmp = tmp_path_factory.mktemp("bag")
    mirrored = tmp / "mirrored.toml"
    mirrored.write_text((EXAMPLES / "capsule.toml").read_text()
                        .replace("initial_pose = [0.0, 3.0]", "initial_pose = [2.0, -2.5]"))
    argv, expected = CASES[request.param]
    argv = [mirrored if a == "{mirrored}" else a for a in argv]
    files = {}
    for fmt in ("csv", "json", "npz", "rosbag2"):
        files[fmt] = tmp / ("bag" if fmt == "rosbag2" else f"x.{fmt}")
        code, out, err = _cli("export", *argv, "--format", fmt, "--out", files[fmt])
        assert code == expected, err
    with AnyReader([files["rosbag2"]]) as reader:
        topics = {name: (info.msgtype, info.msgcount) for name, info in reader.topics.items()}
        msgs = {name: [] for name in topics}
        for conn, logtime, raw in reader.messages():
            msgs[conn.topic].append((logtime, reader.deserialize(raw, conn.msgtype)))
    return {"topics": topics, "msgs": msgs, "csv": read(files["csv"]), "npz": read(files["npz"]),
            "json": json.loads(files["json"].read_text()), "bag": files["rosbag2"], "case": request.param}


def _joint_states(e):
    return [m for _, m in e["msgs"]["/joint_command"]]


def test_topics_types_and_counts(exported):
    """Three topics of the documented types; one JointState per CSV row (rate x duration + 1),
    one trajectory, one plan. Catches: a topic renamed or retyped, a command stream that drops the
    last row or the hit row, the trajectory written once per cycle."""
    e, csv = exported, exported["csv"]
    assert e["topics"] == {"/joint_trajectory": ("trajectory_msgs/msg/JointTrajectory", 1),
                           "/joint_command": ("sensor_msgs/msg/JointState", len(csv["t"])),
                           "/bat_opt/plan": ("std_msgs/msg/String", 1)}
    rate = csv["meta"]["rate"]
    assert len(csv["t"]) == round(rate * csv["t"][-1]) + 1
    assert all(list(m.name) == JOINT_NAMES for m in _joint_states(e))
    (_, traj), = e["msgs"]["/joint_trajectory"]
    assert list(traj.joint_names) == e["json"]["joint_names"] == JOINT_NAMES
    assert len(traj.points) == len(csv["t"])


def test_stamps_are_the_command_clock(exported):
    """Header stamps start at EPOCH_NS, rise strictly by 1/rate (to the nanosecond), equal the
    bag's log times and, minus the epoch, the JSON's time_from_start exactly. Catches: stamps
    from the wall clock, a float-seconds stamp that loses nanoseconds, a nanosec field >= 1e9,
    the hit row stamped off its tick."""
    e = exported
    stamps = np.array([m.header.stamp.sec * NS + m.header.stamp.nanosec for m in _joint_states(e)])
    assert all(0 <= m.header.stamp.nanosec < NS for m in _joint_states(e))
    assert stamps[0] == rosbag.EPOCH_NS
    assert [t for t, _ in e["msgs"]["/joint_command"]] == stamps.tolist()
    step = np.diff(stamps)
    assert np.all(step > 0) and np.all(np.abs(step - NS / e["csv"]["meta"]["rate"]) <= 1)
    tfs = [p["time_from_start"] for p in e["json"]["points"]]
    assert (stamps - rosbag.EPOCH_NS).tolist() == [d["sec"] * NS + d["nanosec"] for d in tfs]
    # the trajectory and the plan come first, at t = 0 of the command clock
    assert e["msgs"]["/joint_trajectory"][0][0] == e["msgs"]["/bat_opt/plan"][0][0] == rosbag.EPOCH_NS
    (_, traj), = e["msgs"]["/joint_trajectory"]
    assert traj.header.stamp.sec == traj.header.stamp.nanosec == 0     # "start when received"


def test_every_sample_equals_the_csv_to_its_printed_precision(exported):
    """Each JointState's position and velocity, and each trajectory point's acceleration, printed
    as the CSV prints them (%.9g; time %.6f), is the CSV's row. Catches: the planar angles written
    instead of the WAM joints, a joint order or offset that differs from the CSV, rows shifted by
    one cycle."""
    e, csv = exported, exported["csv"]
    js = _joint_states(e)
    (_, traj), = e["msgs"]["/joint_trajectory"]
    printed = lambda a: np.array([[float(f"{v:.9g}") for v in row] for row in a])
    np.testing.assert_array_equal(printed([m.position for m in js]), csv["q"])
    np.testing.assert_array_equal(printed([m.velocity for m in js]), csv["dq"])
    np.testing.assert_array_equal(printed([p.positions for p in traj.points]), csv["q"])
    np.testing.assert_array_equal(printed([p.velocities for p in traj.points]), csv["dq"])
    np.testing.assert_array_equal(printed([p.accelerations for p in traj.points]), csv["ddq"])
    t = [(m.header.stamp.sec * NS + m.header.stamp.nanosec - rosbag.EPOCH_NS) / NS for m in js]
    np.testing.assert_array_equal([float(f"{x:.6f}") for x in t], csv["t"])


def test_every_sample_equals_the_json_exactly(exported):
    """The trajectory's points are the JSON export's, float for float (positions, velocities,
    accelerations, time_from_start), and so are the JointStates' position and velocity. Catches:
    float32 fields, values rounded on the way into the bag, a point list that differs from the
    JSON's (the two exports must describe one trajectory)."""
    e, pts = exported, exported["json"]["points"]
    (_, traj), = e["msgs"]["/joint_trajectory"]
    for p, j, m in zip(traj.points, pts, _joint_states(e), strict=True):
        assert p.positions.dtype == np.float64 and m.effort.dtype == np.float64
        assert p.positions.tolist() == j["positions"] == m.position.tolist()
        assert p.velocities.tolist() == j["velocities"] == m.velocity.tolist()
        assert p.accelerations.tolist() == j["accelerations"]
        assert len(p.effort) == 0
        assert (p.time_from_start.sec, p.time_from_start.nanosec) == (j["time_from_start"]["sec"],
                                                                        j["time_from_start"]["nanosec"])


def test_effort_is_the_feed_forward_torque_on_wam_joints_2_and_4(exported):
    """effort = (0, s2 tau1, 0, s4 tau2) with the NPZ's inverse-dynamics torques and the joint
    map's signs (s4 = -1 in the mirrored branch), exactly. Catches: the torques on joints 1 and 2
    of the WAM instead of 2 and 4, the mirrored branch's sign flip forgotten, effort left empty."""
    e, npz = exported, exported["npz"]
    effort = np.array([m.effort for m in _joint_states(e)])
    tau, jmap = npz["torque"], npz["meta"]["joint_map"]
    s2, s4 = jmap["joint2"]["sign"], jmap["joint4"]["sign"]
    assert effort.shape == (len(tau), 4)
    np.testing.assert_array_equal(effort[:, [0, 2]], 0.0)
    np.testing.assert_array_equal(effort[:, 1], s2 * tau[:, 0])
    np.testing.assert_array_equal(effort[:, 3], s4 * tau[:, 1])
    assert np.max(np.abs(effort[:, 1])) == pytest.approx(npz["meta"]["peak_torque"][0])
    if "mirrored" in e["case"]:
        assert jmap["branch"] == "mirrored" and s4 == -1.0


def test_the_plan_topic_carries_the_json_exports_meta(exported):
    """/bat_opt/plan's String is the JSON export's ``meta``, key for key. Catches: a second
    metadata builder that drifts from the files', a truncated or non-JSON string."""
    (_, plan), = exported["msgs"]["/bat_opt/plan"]
    assert json.loads(plan.data) == exported["json"]["meta"] == exported["npz"]["meta"]


def test_read_bag_agrees_with_anyreader(exported):
    """bat_opt's own reader returns what rosbags' AnyReader reads. Catches: read_bag reading the
    wrong topic or dropping the epoch."""
    got, js = rosbag.read_bag(exported["bag"]), _joint_states(exported)
    np.testing.assert_array_equal(got["q"], [m.position for m in js])
    np.testing.assert_array_equal(got["effort"], [m.effort for m in js])
    tfs = [p["time_from_start"] for p in exported["json"]["points"]]
    np.testing.assert_allclose(got["t"], [d["sec"] + 1e-9 * d["nanosec"] for d in tfs], atol=1e-12, rtol=0)
    np.testing.assert_array_equal(got["trajectory"]["ddq"], [p["accelerations"] for p in exported["json"]["points"]])
    assert got["meta"] == exported["json"]["meta"]


# --- the directory: all or nothing -------------------------------------------------------------


def _fail_after(n):
    """A Writer.write that fails like a full disk after n messages."""
    from rosbags.rosbag2 import Writer

    real, calls = Writer.write, []

    def write(self, connection, timestamp, data):
        calls.append(1)
        if len(calls) > n:
            raise OSError(28, "No space left on device")
        return real(self, connection, timestamp, data)
    return write


@pytest.mark.parametrize("where", ["while writing messages", "at the rename into place"])
def test_a_failed_write_leaves_no_partial_directory(capsys, tmp_path, monkeypatch, where):
    """A disk that fills up in the middle of the bag, or a rename that fails at the end: exit 2
    with one line, and neither DIR nor the temporary directory next to it is left. Catches: a
    bag written in place (a half bag that ros2 bag play would try to read), a temporary
    directory left behind."""
    from rosbags.rosbag2 import Writer

    if where == "while writing messages":
        monkeypatch.setattr(Writer, "write", _fail_after(100))
    else:
        def rename(src, dst):
            raise OSError(28, "No space left on device")
        monkeypatch.setattr(rosbag.os, "rename", rename)
    out = tmp_path / "bag"
    code, stdout, err = run_cli(capsys, "export", "--format", "rosbag2", "--out", out)
    assert code == 2 and "Traceback" not in err and len(err.strip().splitlines()) == 1
    assert f"--out {out}: cannot write (No space left on device)" in err
    assert list(tmp_path.iterdir()) == []


def test_an_existing_directory_is_refused_and_left_alone(capsys, tmp_path):
    """DIR that exists (a previous bag, or anything else) is a usage error before any planning,
    and its contents are untouched. Catches: an old bag silently mixed with or replaced by a new
    one, a planning run wasted before the error."""
    out = tmp_path / "bag"
    out.mkdir()
    (out / "metadata.yaml").write_text("old\n")
    code, stdout, err = run_cli(capsys, "export", "--format", "rosbag2", "--out", out)
    assert code == 2 and stdout == "" and "exists already" in err and "Traceback" not in err
    assert [p.name for p in out.iterdir()] == ["metadata.yaml"] and (out / "metadata.yaml").read_text() == "old\n"


@pytest.mark.parametrize("argv, words", [
    (["--format", "rosbag2"], "--format rosbag2: needs --out DIR"),
    (["--format", "rosbag2", "--out", "-"], "--out -: give a directory name"),
    (["--format", "rosbag2", "--out", "/nonexistent/bag"], "directory '/nonexistent' does not exist"),
    (["--out", "{tmp}/bag"], "cannot tell the format from '(no extension)'; give --format " + "|".join(FORMATS)),
    (["--format", "bogus"], "invalid choice: 'bogus' (choose from " + ", ".join(map(repr, FORMATS))),
])
def test_bag_usage_errors_exit_2(capsys, tmp_path, argv, words):
    """A bag needs --out naming a new directory; a name without an extension is not taken for a
    bag; --format offers export.FORMATS and nothing else. Catches: a bag written to standard
    output, a second list of formats in the CLI that misses rosbag2."""
    code, stdout, err = run_cli(capsys, "export", *[a.replace("{tmp}", str(tmp_path)) for a in argv])
    assert code == 2 and words in err and stdout == "" and "Traceback" not in err


def test_the_rosbag2_extension_names_the_format(capsys, tmp_path):
    """``--out NAME.rosbag2`` writes a bag without --format, as ``.csv`` writes a CSV. Catches: a
    directory format the extension rule does not know."""
    out = tmp_path / "swing.rosbag2"
    code, stdout, err = run_cli(capsys, "export", "--out", out)
    assert code == 0, err
    assert (out / "metadata.yaml").is_file() and (out / "swing.rosbag2.mcap").is_file()
    assert "/joint_command" in stdout and sorted(p.name for p in tmp_path.iterdir()) == ["swing.rosbag2"]


# --- a stream longer than a second: the stamps' seconds field ------------------------------------

@pytest.mark.parametrize("rate", [500, 300])
def test_stamps_past_a_second_split_into_seconds_and_nanoseconds(tmp_path, rate):
    """The default plan with a 1.2 s rest after the follow-through (1.8 s of commands), at 500 and
    300 Hz, written by write_bag and read with AnyReader: row k's time is k / rate, so its stamp
    is EPOCH_NS + round(k 1e9 / rate) ns, computed here in integers (2 k 1e9 + rate) // (2 rate);
    the header's (sec, nanosec) is that divided by 1e9 with remainder, the log time the stamp,
    and the trajectory point's time_from_start the same split without the epoch. The CLI's
    exports above are all shorter than a second, so their seconds fields never move. Bug caught:
    seconds scaled by 1e6 instead of 1e9, nanoseconds not reduced below 1e9 (a carry into the
    seconds lost), the epoch added to time_from_start, a float-seconds stamp that loses
    nanoseconds past 1 s."""
    from bat_opt.planners import discretised
    from bat_opt.problem import default_problem
    from bat_opt.trajectory.commands import build_commands

    P = default_problem()
    plan = discretised.plan(P)
    cmd = build_commands(P, plan, rate=float(rate), tail=1.2)
    assert cmd.made and cmd.t[-1] > 1.5
    rosbag.write_bag(tmp_path / "bag", P, plan, cmd)
    with AnyReader([tmp_path / "bag"]) as reader:
        got = {}
        for conn, logtime, raw in reader.messages():
            got.setdefault(conn.topic, []).append((logtime, reader.deserialize(raw, conn.msgtype)))
    js, ((_, traj),) = got["/joint_command"], got["/joint_trajectory"]
    assert len(js) == len(traj.points) == len(cmd.t)
    for k, ((logtime, m), p) in enumerate(zip(js, traj.points)):
        ns = (2 * k * NS + rate) // (2 * rate)
        stamp = rosbag.EPOCH_NS + ns
        assert (m.header.stamp.sec, m.header.stamp.nanosec) == (stamp // NS, stamp % NS), k
        assert logtime == stamp
        assert (p.time_from_start.sec, p.time_from_start.nanosec) == (ns // NS, ns % NS), k
    assert {m.header.stamp.sec for _, m in js} == {1, 2}
    assert {p.time_from_start.sec for p in traj.points} == {0, 1}
