"""The command line: the default problem, every example, the JSON schema, exit codes 0/1/2, and
bad input rejected with a message naming the key, the value and what is allowed."""

import csv
import json
import subprocess
import sys

import pytest

from bat_opt.cli import main
from bat_opt.model.constants import TARGET_TOL

from conftest import EXAMPLES, run_cli, write

#: every example problem file
TOMLS = sorted(EXAMPLES.glob("*.toml"))

GOOD = """
[object]
shape = "ellipse"
semi_axes = [0.075, 0.05]
mass = 0.0175
inertia = 3.55e-5
[throw]
position = [1.5, 0.7]
velocity = [-2.8, 1.2]
angle = 0.0
angular_velocity = 10.0
[task]
target = [1.5, 0.1]
"""

POLYGON = """
[object]
shape = "polygon"
vertices = {vertices}
mass = 0.0175
inertia = 2.67e-5
[throw]
position = [1.9, 0.9]
velocity = [-3.0, 1.5]
[task]
target = [1.5, 0.1]
"""


JSON_KEYS = {"status", "planner", "model", "t_hit", "theta", "theta_dot", "tau", "tau1", "tau2", "energy",
             "contact", "v_bn", "object_after", "flight_time", "target_error", "impact_mode", "solve_time_s"}


def test_default_problem_solves(capsys):
    code, out, err = run_cli(capsys, "solve")
    assert code == 0, err
    assert "re-simulated" in out and "mm from the target" in out


def test_json_schema(capsys):
    code, out, _ = run_cli(capsys, "solve", "--json")
    d = json.loads(out)
    assert code == 0
    assert JSON_KEYS <= set(d)
    assert d["status"] == "ok" and d["planner"] == "discretised"
    assert d["model"] == {"impact": "rigid", "energy": "rigid", "friction": 0.0}
    assert d["impact_mode"] == "frictionless"
    assert len(d["theta"]) == 2 and len(d["theta_dot"]) == 2
    assert set(d["contact"]) == {"point", "normal"} and len(d["contact"]["normal"]) == 2
    assert set(d["object_after"]) == {"velocity", "angular_velocity"}
    assert d["target_error"] < TARGET_TOL
    assert d["tau"] <= d["t_hit"] - 0.005 + 1e-12


def test_fixed_hit_time_and_models(capsys):
    code, out, _ = run_cli(capsys, "solve", "--hit-time", 0.39, "--impact", "paper", "--energy", "paper", "--json")
    d = json.loads(out)
    assert code == 0 and d["t_hit"] == 0.39
    assert d["model"] == {"impact": "paper", "energy": "paper", "friction": 0.0}
    assert d["target_error"] < TARGET_TOL


#: the exit code of `bat-opt solve examples/NAME` for every example file (measured with the
#: command). Every example is built to have a plan (docs/architecture.md, "A new shape": "a
#: problem that has a plan"), so all are 0; an infeasible example added here would need a 1 and a
#: comment saying which condition removes its last candidate.
EXPECTED_EXIT = {
    "capsule.toml": 0,           # scan hits at t = 0.37 s
    "fig5_6_ellipse.toml": 0,    # the built-in default problem, a scan
    "fig7_polygon.toml": 0,      # scan hits at t = 0.415 s (hit_time unset)
    "fig8a_pingpong.toml": 0,    # hit_time = 0.45 s, with tau_p = 0.0025 s
    "fig8b_hexagon.toml": 0,     # hit_time = 0.3 s
}


def test_every_example_has_an_expected_exit_code():
    """Bug caught: an example file added (or renamed) without its expected exit code, which the
    test below would then not check."""
    assert {p.name for p in TOMLS} == set(EXPECTED_EXIT)


@pytest.mark.parametrize("path", TOMLS, ids=[p.name for p in TOMLS])
def test_every_example(capsys, path):
    """Bug caught: an example that silently stopped (or started) having a plan; the old test
    accepted exit 0 or 1 for every example."""
    want = EXPECTED_EXIT[path.name]
    code, out, err = run_cli(capsys, "solve", path, "--json")
    assert code == want, (code, err)
    d = json.loads(out)
    if want == 0:
        assert d["status"] == "ok" and d["target_error"] < TARGET_TOL
    else:
        assert d["status"] == "infeasible" and d["reason"] and "eliminated" in d
    # the summary output exits with the same code
    code, _, err = run_cli(capsys, "solve", path)
    assert code == want, (code, err)


def test_examples_exist():
    names = {p.name for p in TOMLS}
    assert {"fig5_6_ellipse.toml", "fig7_polygon.toml", "fig8a_pingpong.toml", "fig8b_hexagon.toml"} <= names


def test_infeasible_never_in_reach(capsys, tmp_path):
    p = write(tmp_path, GOOD.replace("position = [1.5, 0.7]", "position = [5.0, 3.0]")
              .replace("velocity = [-2.8, 1.2]", "velocity = [1.0, 0.0]"))
    code, out, _ = run_cli(capsys, "solve", p, "--json")
    d = json.loads(out)
    assert code == 1 and d["status"] == "infeasible" and d["status_detail"] == "out_of_reach"
    assert "never comes within reach" in d["reason"]


def test_infeasible_target_out_of_range(capsys, tmp_path):
    """A target 40 m away needs more bat speed than Omega allows."""
    p = write(tmp_path, GOOD.replace("target = [1.5, 0.1]", "target = [40.0, 0.1]"))
    code, out, _ = run_cli(capsys, "solve", p)
    assert code == 1
    assert "no feasible hit" in out and "reason" in out


def test_poses(capsys):
    code, out, _ = run_cli(capsys, "poses", "--time", 0.29, "--json")
    d = json.loads(out)
    assert code == 0 and d["poses"]
    assert {"theta", "branch", "contact", "normal"} <= set(d["poses"][0])


@pytest.mark.parametrize("text, key, words", [
    ("[object\nshape=1", "malformed TOML", ""),
    (GOOD.replace('target = [1.5, 0.1]', ''), "task.target", "missing"),
    (GOOD.replace("[throw]", "[trow]"), "trow", "unknown table"),
    (GOOD.replace('mass = 0.0175', 'mass = 0.0175\ncolour = "red"'), "object.colour", "unknown key"),
    (GOOD.replace('mass = 0.0175', 'mass = "heavy"'), "object.mass", "must be a number"),
    (GOOD.replace('mass = 0.0175', 'mass = -1.0'), "object.mass = -1.0", "must be > 0 kg"),
    (GOOD.replace('inertia = 3.55e-5', 'inertia = 0.0'), "object.inertia = 0.0", "must be > 0"),
    (GOOD + "restitution = 1.5\n", "task.restitution = 1.5", "[0, 1]"),
    (GOOD.replace("angle = 0.0", "angle = nan"), "throw.angle = nan", "finite"),
    (GOOD.replace("velocity = [-2.8, 1.2]", "velocity = [-inf, 1.2]"), "throw.velocity[0] = -inf", "finite"),
    (GOOD.replace("velocity = [-2.8, 1.2]", "velocity = [-2.8]"), "throw.velocity", "list of 2"),
    (GOOD + "initial_pose = [4.0, 3.0]\n", "task.initial_pose[0] = 4.0", "theta1_range"),
    (GOOD + "initial_pose = [0.0, 3.3]\n", "task.initial_pose[1] = 3.3", "theta2_range"),
    (GOOD + "hit_time = 0.001\n", "task.hit_time = 0.001", "planning_latency"),
    (GOOD.replace('shape = "ellipse"', 'shape = "square"'), "object.shape", '"ellipse"'),
    (GOOD.replace('semi_axes = [0.075, 0.05]', 'radius = 0.02'), "object.semi_axes", "missing"),
    (POLYGON.format(vertices="[[0.0, 0.0], [0.0, 0.05], [0.05, 0.05], [0.05, 0.0]]"), "object.vertices", "clockwise"),
    (POLYGON.format(vertices="[[0.0, 0.0], [0.05, 0.0], [0.01, 0.01], [0.0, 0.05]]"), "object.vertices", "not convex"),
    (POLYGON.format(vertices="[[0.0, 0.0], [0.05, 0.0]]"), "object.vertices", "at least 3"),
    (GOOD + "[planner]\nsamples = 1\n", "planner.samples = 1", "integer in"),
    (GOOD + "[model]\nimpact = \"soft\"\n", "model.impact", '"rigid"'),
])
def test_bad_input_exit_2(capsys, tmp_path, text, key, words):
    code, out, err = run_cli(capsys, "solve", write(tmp_path, text))
    assert code == 2
    assert key in err and words in err
    assert "Traceback" not in err and out == ""


@pytest.mark.parametrize("argv, words", [
    (["solve", "--samples", "0"], "--samples 0 (planner.samples)"),
    (["solve", "--hit-time", "-1"], "--hit-time -1.0 (task.hit_time): must be > 0"),
    (["solve", "/nonexistent/p.toml"], "cannot read"),
    (["solve", "--plot", "out.xyz"], "unknown image format"),
    (["poses", "--time", "0.001"], "--time 0.001"),
    (["solve", "--solver", "ipopt"], "--solver ipopt: does not apply to --planner discretised"),
    (["solve", "--planner", "nlp", "--solver", "snopt"], "argument --solver: invalid choice: 'snopt'"),
    (["compare", "--random", "1", "--planners", "discretised", "--solver", "sqp"], "--solver sqp: does not apply"),
])
def test_bad_options_exit_2(capsys, argv, words):
    code, _, err = run_cli(capsys, *argv)
    assert code == 2 and words in err and "Traceback" not in err


def test_usage_errors_exit_2(capsys):
    with pytest.raises(SystemExit) as e:
        main(["solve", "--planner", "magic"])
    assert e.value.code == 2
    err = capsys.readouterr().err
    assert "unknown planner 'magic'" in err and "choose from discretised" in err


def test_console_script_has_no_traceback(tmp_path):
    """The installed entry point, as a user runs it."""
    p = write(tmp_path, GOOD.replace('mass = 0.0175', 'mass = -1.0'))
    r = subprocess.run([sys.executable, "-m", "bat_opt.cli", "solve", str(p)], capture_output=True, text=True)
    assert r.returncode == 2 and "object.mass = -1.0: must be > 0 kg" in r.stderr and "Traceback" not in r.stderr
    r = subprocess.run([sys.executable, "-m", "bat_opt.cli", "solve", "--json"], capture_output=True, text=True)
    assert r.returncode == 0 and json.loads(r.stdout)["status"] == "ok"


def test_compare_json_and_csv(capsys, tmp_path):
    csv_path = tmp_path / "rows.csv"
    code, out, err = run_cli(capsys, "compare", EXAMPLES / "fig8b_hexagon.toml", "--random", 3, "--seed", 1,
                             "--planners", "discretised,nlp", "--csv", csv_path)
    assert code == 0, err
    assert "nlp vs discretised" in out and "solve time median" in out
    lines = csv_path.read_text().splitlines()
    assert lines[0].startswith("problem,planner,status,energy,t_hit,target_error,solve_time_s")
    assert len(lines) == 1 + 4 * 2
    code, out, _ = run_cli(capsys, "compare", EXAMPLES / "fig8b_hexagon.toml", "--planners", "discretised,nlp", "--json")
    d = json.loads(out)
    assert code == 0 and {r["planner"] for r in d["rows"]} == {"discretised", "nlp"}
    c = d["summary"]["comparisons"]["nlp vs discretised"]
    assert c["also_found"] == c["reference_found"] == 1 and c["worse"] == 0


@pytest.mark.parametrize("argv, words", [
    (["compare", "--random", "2", "--planners", "magic"], "--planners magic"),
    (["compare"], "no problems"),
    (["compare", "--random", "-1"], "argument --random: -1: must be an integer in [0, 100000]"),
    (["compare", "--random", "1", "--json", "--csv", "x.csv"], "choose one"),
])
def test_compare_bad_options_exit_2(capsys, argv, words):
    code, _, err = run_cli(capsys, *argv)
    assert code == 2 and words in err


def test_solve_with_the_nlp_planners(capsys):
    for planner in ("nlp", "nlp-free-time"):
        code, out, _ = run_cli(capsys, "solve", "--planner", planner, "--json")
        d = json.loads(out)
        assert code == 0 and d["planner"] == planner and d["target_error"] < TARGET_TOL
        assert d["solver_status"] == "Solve_Succeeded" and d["starts"] >= 1


def test_solver_option_reaches_the_nlps(capsys, tmp_path):
    """Bug caught: --solver parsed but not passed to the planner (every plan the default's), or
    compare dropping it on its way to the workers."""
    for solver, label in (("ipopt", "Ipopt"), ("sqp", "sqpmethod")):
        code, out, _ = run_cli(capsys, "solve", "--planner", "nlp", "--solver", solver, "--json")
        d = json.loads(out)
        assert code == 0 and d["solver"] == label
    code, out, _ = run_cli(capsys, "solve", "--planner", "nlp", "--solver", "ipopt")
    assert code == 0 and "(Ipopt Solve_Succeeded" in out
    csv_path = tmp_path / "rows.csv"
    code, _, err = run_cli(capsys, "compare", EXAMPLES / "fig5_6_ellipse.toml", "--planners", "discretised,nlp",
                           "--solver", "ipopt", "--csv", csv_path)
    assert code == 0, err
    rows = list(csv.DictReader(csv_path.open()))
    assert [r["iterations"] for r in rows if r["planner"] == "nlp"] != ["0"]
    code, out, _ = run_cli(capsys, "compare", EXAMPLES / "fig5_6_ellipse.toml", "--planners", "nlp", "--json",
                           "--solver", "ipopt")
    ip = json.loads(out)["rows"][0]
    code, out, _ = run_cli(capsys, "compare", EXAMPLES / "fig5_6_ellipse.toml", "--planners", "nlp", "--json",
                           "--solver", "sqp")
    sq = json.loads(out)["rows"][0]
    assert ip["iterations"] != sq["iterations"] and abs(ip["energy"] - sq["energy"]) <= 1e-6


def test_simulate_cli(capsys):
    code, out, err = run_cli(capsys, "simulate", EXAMPLES / "fig8a_pingpong.toml", "--ignore-hit-time", "--throws", 3,
                             "--seed", 2, "--mode", "plan-once", "--json")
    assert code == 0, err
    d = json.loads(out)
    s = d["summaries"][0]
    assert s["throws"] == 3 and set(s["table_ii"]) == {"missed object", "missed target", "close", "success"}
    assert d["paper_table_ii"]["success"] == 11


@pytest.mark.parametrize("argv, words", [
    (["simulate", "--throws", "0"], "argument --throws: 0: must be an integer in [1, 100000]"),
    (["simulate", "--workers", "0"], "argument --workers: 0: must be an integer in [1, 64]"),
    (["simulate", "--drop", "1.5"], "--drop 1.5"),
])
def test_simulate_bad_options_exit_2(capsys, argv, words):
    code, _, err = run_cli(capsys, *argv)
    assert code == 2 and words in err


def test_solving_on_the_command_line_does_not_import_scipy():
    """`bat-opt solve` (discretised and nlp, a fresh process) never imports scipy: its import alone
    costs about 0.6 s of the one-shot CLI's 0.35 s budget (issue 10). Bug caught: a module on the
    solve path importing bat_opt.model.drag (scipy.integrate) at module level, as bat_opt.kernels
    once did for its RK4 kernel."""
    import subprocess
    import sys

    code = ("import sys; from bat_opt.cli import main; "
            "main(['solve', '--json']); main(['solve', '--planner', 'nlp', '--json']); "
            "sys.stderr.write(str(sorted(m for m in sys.modules if m.split('.')[0] == 'scipy')))")
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert r.returncode == 0, r.stderr[-2000:]
    assert r.stderr.strip().endswith("[]"), r.stderr[-500:]
