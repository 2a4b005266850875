"""Never silently ignored (issue 19): an option or key that does not apply is refused with one
line (exit 2) that names it; one that does apply changes the result. And the problem file's
errors speak TOML and name the file."""

import json

import pytest

from bat_opt.problem import ProblemError, load_problem, problem_data, problem_from_dict, toml_value

from conftest import EXAMPLES, run_cli

HEXAGON = (EXAMPLES / "fig8b_hexagon.toml").read_text()
HEXAGON_VERTICES = ("vertices = [[0.052, 0.0], [0.026, 0.045033321], [-0.026, 0.045033321], [-0.052, 0.0], "
                    "[-0.026, -0.045033321], [0.026, -0.045033321]]")


def refused(code, out, err, *words):
    """Exit 2, one line on standard error with ``words``, nothing on standard output."""
    lines = err.strip().splitlines()
    assert code == 2, err
    assert len(lines) == 1 and lines[0].startswith("bat-opt: error: "), err
    assert all(w in lines[0] for w in words), err
    assert out == "" and "Traceback" not in err


# --- the problem file ------------------------------------------------------------------------

def _hexagon(tmp_path, vertices):
    assert HEXAGON_VERTICES in HEXAGON
    p = tmp_path / "hexagon.toml"
    p.write_text(HEXAGON.replace(HEXAGON_VERTICES, f"vertices = {vertices}"))
    return p


@pytest.mark.parametrize("vertices, where", [
    # a square measured from its corner: the origin is a vertex, on the boundary
    ("[[0.0, 0.0], [0.05, 0.0], [0.05, 0.05], [0.0, 0.05]]", "on its boundary"),
    # the same square moved off the origin: its centre of mass would be outside it
    ("[[0.01, 0.01], [0.06, 0.01], [0.06, 0.06], [0.01, 0.06]]", "outside it"),
])
def test_a_polygon_whose_centre_of_mass_is_outside_is_refused(capsys, tmp_path, vertices, where):
    """Bug caught: a polygon measured from a corner (or shifted) accepted, so that the inertia
    sigma_o, the lever arms r_o of the impact and the bounding radius of the reach test are all
    about a point that is not inside the object. The centroid the message offers is the square's
    centre, worked out by hand (0.025, then 0.035 on both axes)."""
    code, out, err = run_cli(capsys, "solve", _hexagon(tmp_path, vertices))
    refused(code, out, err, f"object.vertices = {vertices}: must be measured from the object's centre of mass",
            where)
    centre = "0.025" if where == "on its boundary" else "0.035"
    assert f"centroid [{centre}, {centre}]" in err


def test_a_polygon_around_its_centre_of_mass_is_accepted(tmp_path):
    """Bug caught: the inside test refusing a polygon whose centre of mass is inside but not at the
    centroid (a non-uniform plate), or the file's own hexagon; only the origin's side matters."""
    off_centre = "[[-0.01, -0.01], [0.09, -0.01], [0.09, 0.04], [-0.01, 0.04]]"   # centre near a corner
    assert load_problem(_hexagon(tmp_path, off_centre)).object.shape.vertices[0] == (-0.01, -0.01)
    assert len(load_problem(EXAMPLES / "fig8b_hexagon.toml").object.shape.vertices) == 6


def test_a_byte_order_mark_is_accepted(capsys, tmp_path):
    """Bug caught: a file saved with a UTF-8 byte-order mark (Windows editors) refused as "Invalid
    statement (line 1, col 1)". With the mark the same problem and the same plan as without."""
    text = (EXAMPLES / "fig8b_hexagon.toml").read_text(encoding="utf-8")
    plain, marked = tmp_path / "plain.toml", tmp_path / "marked.toml"
    plain.write_text(text, encoding="utf-8")
    marked.write_bytes(b"\xef\xbb\xbf" + text.encode("utf-8"))
    assert marked.read_bytes()[:3] == b"\xef\xbb\xbf"
    assert problem_data(marked) == problem_data(plain)
    runs = [run_cli(capsys, "solve", p, "--json") for p in (plain, marked)]
    assert [c for c, _, _ in runs] == [0, 0], runs[1][2]
    a, b = (json.loads(out) for _, out, _ in runs)
    a.pop("problem"), b.pop("problem"), a.pop("solve_time_s"), b.pop("solve_time_s")
    assert a == b


def test_a_byte_order_mark_inside_the_file_is_still_malformed(capsys, tmp_path):
    """Bug caught: stripping every U+FEFF (or ignoring malformed TOML after the first line) instead of
    the one mark at the start: a mark in the middle of a line is not TOML, and is said so."""
    text = (EXAMPLES / "fig8b_hexagon.toml").read_text(encoding="utf-8").replace("[task]", "\ufeff[task]")
    p = tmp_path / "middle.toml"
    p.write_text(text, encoding="utf-8")
    code, out, err = run_cli(capsys, "solve", p)
    refused(code, out, err, f"{p}: malformed TOML")


@pytest.mark.parametrize("line, echo, why", [
    ("samples = true", "planner.samples = true", "must be an integer"),
    ('samples = "400"', 'planner.samples = "400"', "must be an integer"),
    ("samples = [400, 800]", "planner.samples = [400, 800]", "must be an integer"),
    ("brake = 1", "planner.brake = 1", "must be true or false"),
    ('policy = "soonest"', 'planner.policy = "soonest"', 'must be one of "earliest", "min-energy"'),
    ("policy = false", "planner.policy = false", "must be a string"),
    ("time_step = nan", "planner.time_step = nan", "must be finite"),
])
def test_values_are_echoed_as_toml(tmp_path, line, echo, why):
    """Bug caught: an error echoing the value as Python prints it (True, '400', ['a']) rather than
    as the user wrote it in TOML (true, "400", [...])."""
    data = problem_data(None)
    data["planner"] = dict(problem_data(None).get("planner", {}))
    import tomllib
    data["planner"].update(tomllib.loads(line))
    with pytest.raises(ProblemError) as e:
        problem_from_dict(data)
    assert str(e.value) == f"{echo}: {why}"


def test_toml_values_read_back_as_themselves():
    """Bug caught: the echo writing something TOML does not read as the same value (a Python
    repr, an unquoted key with a space, an unescaped quote)."""
    import tomllib
    for v in (True, False, "rigid", 'say "hi"\\\n', 0.1, 1e-05, 3, -float("inf"), [1.5, 0.1],
              [[0.0, 0.0], [1, 2]], {"a": 1, "b c": "x"}):
        assert tomllib.loads(f"v = {toml_value(v)}")["v"] == v, toml_value(v)


def test_compare_names_the_file_that_failed(capsys, tmp_path):
    """Bug caught: of several problem files, an error in one reported without saying which."""
    good = EXAMPLES / "fig8a_pingpong.toml"
    bad = tmp_path / "bad.toml"
    bad.write_text(good.read_text().replace("mass = 0.0027", "mass = -1.0"))
    code, out, err = run_cli(capsys, "compare", good, bad, "--planners", "discretised")
    refused(code, out, err, f"{bad}: object.mass = -1.0: must be > 0 kg")


# --- options that do not apply ------------------------------------------------------------------

PINGPONG = EXAMPLES / "fig8a_pingpong.toml"   # sets task.hit_time = 0.45


@pytest.mark.parametrize("argv, words", [
    (["solve", "--hit-time", "0.39", "--policy", "min-energy"],
     ["--policy min-energy: does not apply with --hit-time 0.39"]),
    (["solve", PINGPONG, "--policy", "min-energy"],
     ["--policy min-energy: does not apply", "task.hit_time = 0.45", "--hit-time scan"]),
    (["solve", PINGPONG, "--planner", "nlp", "--policy", "min-energy"], ["--policy min-energy: does not apply"]),
    (["solve", "--ignore-hit-time"], ["--ignore-hit-time: does not apply", "sets no [task] hit_time"]),
    (["solve", PINGPONG, "--ignore-hit-time", "--hit-time", "0.4"],
     ["--ignore-hit-time: does not apply with --hit-time 0.4"]),
    (["solve", PINGPONG, "--planner", "nlp-free-time"],
     ["task.hit_time = 0.45", "does not apply to --planner nlp-free-time", "--hit-time scan"]),
    (["export", PINGPONG, "--planner", "nlp-free-time"], ["task.hit_time = 0.45", "does not apply"]),
    (["compare", "--random", "2", "--planners", "discretised", "--starts", "all"],
     ["--starts all: does not apply to --planners discretised"]),
    (["compare", PINGPONG, "--planners", "discretised", "--seed", "3"], ["--seed 3: applies to --random only"]),
    (["poses", "--time", "0.39", "--brake"], ["--brake: does not apply to poses"]),
    (["poses", "--time", "0.39", "--swing-model", "jerk-limited"],
     ["--swing-model jerk-limited: does not apply to poses"]),
    (["poses", "--time", "0.39", "--impact", "paper"], ["--impact paper: does not apply to poses"]),
    (["poses", "--time", "0.39", "--energy", "paper"], ["--energy paper: does not apply to poses"]),
    (["sweep", "--param", "sim.drag_spread=0,0.2", "--throws", "2"],
     ["--param sim.drag_spread: does not apply under --truth ideal", "give --truth realistic"]),
    (["sweep", PINGPONG, "--param", "task.restitution=0.5,0.8", "--throws", "2"],
     ["task.hit_time = 0.45", "does not apply to sweep: the closed loop chooses the hit time itself",
      "--hit-time scan"]),
    (["sweep", "--param", "task.restitution=0.5,0.8", "--throws", "2", "--ignore-hit-time"],
     ["--ignore-hit-time: does not apply"]),
    (["simulate", PINGPONG, "--throws", "2"],
     ["task.hit_time = 0.45", "does not apply to simulate: the closed loop chooses the hit time itself",
      "remove hit_time from [task], or give --hit-time scan"]),
    (["simulate", "--throws", "2", "--ignore-hit-time"], ["--ignore-hit-time: does not apply"]),
    # the planning flags every planning subcommand shares (bug caught: a flag one subcommand
    # accepted and dropped, or a value the loop cannot use)
    (["solve", "--hit-time", "scan"], ["--hit-time scan: does not apply", "sets no [task] hit_time"]),
    (["simulate", "--throws", "2", "--hit-time", "0.4"],
     ["--hit-time 0.4: does not apply to simulate: the closed loop chooses the hit time itself"]),
    (["sweep", "--param", "task.restitution=0.5,0.8", "--throws", "2", "--hit-time", "0.4"],
     ["--hit-time 0.4: does not apply to sweep"]),
    (["sweep", "--param", "task.friction=0,0.2", "--throws", "2", "--friction", "0.1"],
     ["--friction 0.1: --param task.friction sweeps the same key"]),
    (["simulate", "--throws", "2", "--solver", "ipopt"], ["--solver ipopt: does not apply to --planner discretised"]),
    (["simulate", "--throws", "2", "--planner", "discretised-min-energy", "--policy", "earliest"],
     ["--policy earliest: does not apply to --planner discretised-min-energy, whose scan policy is min-energy"]),
    (["compare", "--random", "2", "--planners", "discretised,nlp-free-time", "--hit-time", "0.4"],
     ["--hit-time 0.4: does not apply to --planners nlp-free-time"]),
    (["compare", EXAMPLES / "fig7_polygon.toml", "--planners", "discretised", "--samples", "50"],
     ["--samples 50: applies to none of the problems", "--vertex-normals"]),
    (["export", "--planner", "discretised", "--starts", "all"], ["--starts all: does not apply to --planner discretised"]),
    (["sweep", "--param", "task.restitution=0.5,0.8", "--throws", "2", "--drop", "1"], ["--drop 1.0: must be in [0, 1)"]),
    (["export", "--out", "{tmp}/c.json", "--format", "csv"],
     ["--out {tmp}/c.json: its extension says json, but --format is csv"]),
    (["export", "--out", "{tmp}/bag.csv", "--format", "rosbag2"], ["its extension says csv, but --format is rosbag2"]),
])
def test_what_does_not_apply_is_refused(capsys, tmp_path, argv, words):
    """Bug caught: an option (or the file's task.hit_time) that cannot change the result accepted
    and dropped without a word: a policy with a fixed hit time, --starts for planners without
    starts, the rate-only settings in poses (58 poses either way), sim.* under the ideal truth
    (identical rows), CSV written into a .json file, a closed loop run on a file whose hit time it
    cannot honour, a seed with no random throws to draw. Each is refused before any work, in one
    line naming the option and value."""
    argv = [str(a).replace("{tmp}", str(tmp_path)) for a in argv]
    code, out, err = run_cli(capsys, *argv)
    refused(code, out, err, *(w.replace("{tmp}", str(tmp_path)) for w in words))
    assert not (tmp_path / "c.json").exists() and not (tmp_path / "bag.csv").exists()


@pytest.mark.parametrize("argv", [
    ["solve", "--plot", "{tmp}/x.gif", "--animate", "{tmp}/x.gif"],
    ["solve", "--plot", "{tmp}/x.gif", "--animate", "{tmp}/./x.gif"],
    ["solve", "--plot", "{tmp}/x.gif", "--animate", "{tmp}/link.gif"],
    ["simulate", "--throws", "1", "--plot", "{tmp}/x.gif", "--animate", "{tmp}/x.gif"],
    ["sweep", "--param", "task.restitution=0.5", "--throws", "1", "--csv", "{tmp}/x.png", "--plot", "{tmp}/x.png"],
    ["compare", "--random", "1", "--planners", "discretised", "--csv", "{tmp}/x.png", "--plot", "{tmp}/x.png"],
    ["export", "--format", "csv", "--out", "{tmp}/x.png", "--plot", "{tmp}/x.png"],
])
def test_one_file_given_to_two_outputs_is_refused(capsys, tmp_path, argv):
    """Bug caught: --plot X --animate X (or --csv/--out and --plot on one file) writing the second
    output over the first, also when the two names differ (./x, a symlink)."""
    (tmp_path / "x.gif").write_bytes(b"old")
    (tmp_path / "x.png").write_bytes(b"old")
    (tmp_path / "link.gif").symlink_to(tmp_path / "x.gif")
    code, out, err = run_cli(capsys, *(a.replace("{tmp}", str(tmp_path)) for a in argv))
    refused(code, out, err, "is the file of", "give each output its own file")
    assert (tmp_path / "x.gif").read_bytes() == b"old" and (tmp_path / "x.png").read_bytes() == b"old"


@pytest.mark.parametrize("argv", [
    ["sweep", "{tmp}/p.toml", "--param", "task.restitution=0.5", "--throws", "1", "--csv", "{tmp}/./p.toml"],
    ["compare", PINGPONG, "{tmp}/p.toml", "--planners", "discretised", "--csv", "{tmp}/p.toml"],
    ["solve", "{tmp}/p.toml", "--plot", "{tmp}/p.png"],   # p.png: a symlink to the problem file
])
def test_an_output_onto_the_problem_file_is_refused(capsys, tmp_path, argv):
    """Bug caught: --csv (which takes any name) or a plot through a symlink written over the
    problem file the command is reading: the user's problem lost."""
    text = (EXAMPLES / "fig5_6_ellipse.toml").read_text()
    (tmp_path / "p.toml").write_text(text)
    (tmp_path / "p.png").symlink_to(tmp_path / "p.toml")
    code, out, err = run_cli(capsys, *(str(a).replace("{tmp}", str(tmp_path)) for a in argv))
    refused(code, out, err, f"is the problem file {tmp_path}/p.toml, which writing it would destroy")
    assert (tmp_path / "p.toml").read_text() == text


# --- what applies changes the result ------------------------------------------------------------

def test_ignore_hit_time_scans_and_the_policy_then_applies(capsys):
    """The file's hit time 0.45 s honoured by default; --ignore-hit-time scans instead (the earliest
    feasible hit, 0.435 s in the file's comment and the README's speed table), and --policy
    min-energy then changes the plan (0.490 s there). Bug caught: --ignore-hit-time accepted but
    the file's hit time kept, or the policy still ignored once a scan runs."""
    t = {}
    for name, extra in (("file", []), ("earliest", ["--ignore-hit-time"]),
                        ("min-energy", ["--ignore-hit-time", "--policy", "min-energy"])):
        code, out, err = run_cli(capsys, "solve", PINGPONG, "--json", *extra)
        assert code == 0, err
        d = json.loads(out)
        t[name] = (d["t_hit"], d["energy"])
    assert t["file"][0] == 0.45
    assert t["earliest"][0] == pytest.approx(0.435, abs=1e-9)
    # a min-energy scan is at a later time and never above the earliest plan's energy (it scans a superset)
    assert t["min-energy"][0] > t["earliest"][0] and t["min-energy"][1] < t["earliest"][1]


def test_friction_applies_to_poses(capsys):
    """--friction is not refused by poses because it changes them: at t = 0.3 s of the default
    problem mu = 1 admits poses whose frictionless impact cannot reach the target (46 poses
    without friction, 145 with, measured). Bug caught: poses refusing --friction, or ignoring it."""
    n = {}
    for mu in (0.0, 1.0):
        code, out, err = run_cli(capsys, "poses", "--time", "0.3", "--friction", mu, "--json")
        assert code == 0, err
        n[mu] = len(json.loads(out)["poses"])
    assert n[0.0] < n[1.0]


def test_export_takes_the_format_given_over_an_extension_that_names_none(capsys, tmp_path):
    """--format csv with --out c.txt (an extension that is no format's) writes CSV there; without
    --format the extension says the format. Bug caught: the contradiction check refusing every
    extension but the format's own, or the inference broken by it."""
    code, _, err = run_cli(capsys, "export", "--format", "csv", "--out", tmp_path / "c.txt")
    assert code == 0, err
    rows = [line for line in (tmp_path / "c.txt").read_text().splitlines() if not line.startswith("#")]
    assert rows[0].startswith("t,q1,")
    code, _, err = run_cli(capsys, "export", "--out", tmp_path / "c.json")
    assert code == 0, err
    assert json.loads((tmp_path / "c.json").read_text())["meta"]["generator"] == "ruckig"


def test_the_sweep_library_refuses_sim_keys_under_the_ideal_truth():
    """Bug caught: bat_opt.analysis.sweep.run under truth "ideal" sweeping a [sim] key the ideal
    truth never reads (every row the same), when called without the CLI."""
    from bat_opt.analysis import sweep
    from bat_opt.sim.closed_loop import LoopSettings

    with pytest.raises(sweep.SweepError, match=r"--param sim\.drag_spread: does not apply under --truth ideal"):
        sweep.run(problem_data(None), [sweep.parse_param("sim.drag_spread=0,0.2")], 1, 0, LoopSettings())
