"""``bat-opt simulate --truth`` and the world file from the command line: bad values are one
line and exit 2 before any work, the realistic truth reports its draws and a source per throw,
--truth ideal is the run without the option, and a problem file cannot hold the world."""

import json

import pytest

from conftest import EXAMPLES

BALL = (EXAMPLES / "fig8a_pingpong.toml").read_text()


def world_file(tmp_path, text, table="sim"):
    p = tmp_path / "w.toml"
    p.write_text(f"[{table}]\n" + text + "\n")
    return p


@pytest.mark.parametrize("line, words", [
    ("drag_spread = 2.0", "sim.drag_spread = 2.0: must be at most 0.9"),
    ("drag_spread = -0.1", "sim.drag_spread = -0.1: must be >= 0"),
    ("magnus = nan", "sim.magnus = nan: must be finite"),
    ("camera_latency = 11", "sim.camera_latency = 11: must be at most 10 frames"),
    ("calibration_offset = 1.0", "sim.calibration_offset = 1.0: must be at most 0.1 m"),
    ("calibration_rotation = -1e-3", "sim.calibration_rotation = -0.001: must be >= 0 rad"),
    ("frame_jitter = 0.01", "sim.frame_jitter = 0.01: must be at most 0.005 s"),
    ("drop = 1.0", "sim.drop = 1.0: must be in [0, 1)"),
    ("mu = 11", "sim.mu = 11: must be at most 10"),
    ('arm = "mujoco-typo"', 'sim.arm = "mujoco-typo": must be one of "ideal"'),
    ("arm = 1", "sim.arm = 1: must be a string"),
    ("latency = 1", "sim.latency: unknown key; allowed keys are arm, drag_spread"),
])
def test_bad_sim_values_are_one_line_and_exit_2(run, tmp_path, line, words):
    """Bug caught: a world's [sim] value the schema lets through (a negative sigma, a drop
    probability of 1 that empties the camera, a misspelt arm), or an error with a traceback."""
    world = world_file(tmp_path, line)
    code, out, err = run("simulate", EXAMPLES / "fig8a_pingpong.toml", "--truth", world, "--throws", "1")
    assert code == 2, (out, err)
    assert f"{world}: {words}" in err and "Traceback" not in err
    assert len(err.strip().splitlines()) == 1


@pytest.mark.parametrize("text, words", [
    ("[controller]\nlatency_cycles = -1", "controller.latency_cycles = -1: must be an integer in [0, 50]"),
    ("[controller]\nlatency_cycles = 1.5", "controller.latency_cycles = 1.5: must be an integer"),
    ("[controller]\nkp = [2500.0]", "controller.kp = [2500.0]: must be a list of 2 numbers"),
    ("[controller]\narmature = [-0.1, 0.03]", "controller.armature = [-0.1, 0.03]: must have both components in [0,"),
    ('[controller]\nfeedforward = "exact"', 'controller.feedforward = "exact": must be one of "plant", "planner", "none"'),
    ("[camera]\nlatency = 1", "camera: unknown table of a world file; allowed tables are sim, controller"),
    ("[sim\n", "malformed TOML"),
])
def test_bad_world_files_are_one_line_and_exit_2(run, tmp_path, text, words):
    """Bug caught: a controller the reader lets through (a negative latency, a one-joint gain), a
    table the world does not have silently ignored, a traceback."""
    world = tmp_path / "w.toml"
    world.write_text(text + "\n")
    code, out, err = run("simulate", EXAMPLES / "fig8a_pingpong.toml", "--truth", world, "--throws", "1")
    assert code == 2, (out, err)
    assert words in err and str(world) in err and "Traceback" not in err
    assert len(err.strip().splitlines()) == 1


def test_a_problem_file_with_the_world_in_it_points_to_the_world_file(run, tmp_path):
    """The problem holds what the robot knows; a [sim] table there is refused with one line saying
    where it goes. Bug caught: a problem file whose [sim] is silently read (the planner's input
    would then hold the truth) or silently ignored (the user's world would not run)."""
    p = tmp_path / "p.toml"
    p.write_text(BALL + "\n[sim]\ndrag_spread = 0.5\n")
    code, out, err = run("simulate", p, "--truth", "realistic", "--throws", "1")
    assert code == 2 and "[sim]: the world's error sources are not part of a problem" in err
    assert "--truth WORLD.toml" in err and "Traceback" not in err


def test_bad_truth_option_is_a_usage_error(run):
    """Bug caught: an unknown --truth silently running the ideal truth."""
    code, _, err = run("simulate", EXAMPLES / "fig8a_pingpong.toml", "--truth", "real")
    assert code == 2 and "--truth real: no such world file" in err and "realistic" in err


def test_realistic_json_reports_the_truth_and_a_source_per_throw(run):
    """The JSON of --truth realistic: the [sim] table and the calibration drawn, one record per
    throw and mode with its category and miss source, and the ideal truth's JSON has none of
    these keys (it is unchanged). Bug caught: per-throw records missing a mode, a miss without a
    source, the ideal JSON growing keys."""
    code, out, err = run("simulate", EXAMPLES / "fig8a_pingpong.toml", "--ignore-hit-time", "--truth", "realistic",
                         "--throws", "2", "--seed", "5", "--json")
    assert code == 0, err
    d = json.loads(out)
    assert d["truth"]["truth"] == "realistic" and d["truth"]["sim"]["drag_spread"] == 0.2
    assert d["truth"]["drop"] == 0.02
    assert set(d["throws"]) == {"plan-once", "replan"}
    for mode, rows in d["throws"].items():
        assert [r["index"] for r in rows] == [0, 1]
        for r in rows:
            assert (r["miss_source"] == "") == (r["category"] == "success")
            if r["category"] not in ("success", "no plan"):
                assert r["miss_source"] in r["attribution_target_error_m"]
    code, out, _ = run("simulate", EXAMPLES / "fig8a_pingpong.toml", "--ignore-hit-time", "--throws", "1", "--mode",
                       "plan-once", "--json")
    # the ideal truth's JSON has the same keys and per-throw records (its truth named, no draws)
    ideal = json.loads(out)
    assert code == 0 and set(ideal) == {"problem", "seed", "summaries", "paper_table_ii", "interrupted",
                                        "throws_done", "truth", "throws"}
    assert ideal["truth"]["truth"] == "ideal" and [r["index"] for r in ideal["throws"]["plan-once"]] == [0]
    assert set(ideal["throws"]["plan-once"][0]) == set(d["throws"]["plan-once"][0])
