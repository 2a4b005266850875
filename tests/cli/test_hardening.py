"""Everything a user can type: huge numbers, wrong paths, counts without bounds, options that
cannot apply. Each case exits 2 with one line naming the field, the value and what is allowed,
and no traceback (the bugs: an OverflowError deep in the model, a numpy warning on stderr, a
file left half-written)."""

import pytest

from conftest import EXAMPLES, assert_png_drawn

DEFAULT = (EXAMPLES / "fig5_6_ellipse.toml").read_text()


def problem_file(tmp_path, text, name="p.toml"):
    p = tmp_path / name
    p.write_text(text)
    return p


def with_line(table, key, value):
    """The Figs. 5-6 problem with ``key = value`` set in ``[table]`` (replacing the key if there)."""
    lines, out, inside, done = DEFAULT.splitlines(), [], None, False
    for line in lines:
        if line.startswith("["):
            if inside == table and not done:
                out.append(f"{key} = {value}")
                done = True
            inside = line.strip("[] ")
        elif inside == table and line.split("=")[0].strip() == key:
            continue
        out.append(line)
    if not done:
        if inside != table:
            out.append(f"[{table}]")
        out.append(f"{key} = {value}")
    return "\n".join(out) + "\n"


@pytest.mark.parametrize("table, key, value, words", [
    ("throw", "velocity", "[-1e308, 1e308]", "throw.velocity = [-1e+308, 1e+308]: must be a speed <= 50 m/s"),
    ("throw", "velocity", "[-1e200, 0.0]", "must be a speed <= 50 m/s"),
    ("throw", "position", "[1e200, 0.7]", "throw.position = [1e+200, 0.7]: must have both components in [-100, 100] m"),
    ("object", "mass", "1e308", "object.mass = 1e+308: must be at most 1000 kg"),
    ("task", "target", "[1e308, 0]", "task.target = [1e+308, 0]: must have both components in [-100, 100] m"),
    ("task", "hit_time", "1e308", "task.hit_time = 1e+308: must be at most 60 s"),
    ("arm", "phi", "[1e20, 1e20]", "arm.phi = [1e+20, 1e+20]: must have both components in (0, 100000] rad/s^2"),
    ("model", "gravity", "1e300", "model.gravity = 1e+300: must be at most 100 m/s^2"),
    ("object", "semi_axes", "[1e300, 0.05]", "object.semi_axes = [1e+300, 0.05]: must be at most 10 m in magnitude"),
    ("task", "target", "[0.0, 0.0]", "task.target = [0.0, 0.0]: must be farther from J1 than the bat reaches (1.165 m"),
    ("task", "target", "[0.05, 0.05]", "must be farther from J1 than the bat reaches"),
])
@pytest.mark.parametrize("command", ["solve", "compare", "simulate"])
def test_huge_or_meaningless_numbers_are_rejected_before_any_work(run, tmp_path, table, key, value, words, command):
    code, out, err = run(command, problem_file(tmp_path, with_line(table, key, value)))
    assert code == 2, (out, err)
    assert words in err and "Traceback" not in err and "Warning" not in err
    assert len(err.strip().splitlines()) == 1


# --- counts, seeds and paths: refused before any work ---------------------------------------

@pytest.mark.parametrize("argv, words", [
    (["compare", "--random", "2", "--seed", "-1"], "argument --seed: -1: must be an integer in [0, "),
    (["simulate", "--throws", "2", "--seed", "-1"], "argument --seed: -1: must be an integer in [0, "),
    (["compare", "--random", "1000000000"], "argument --random: 1000000000: must be an integer in [0, 100000]"),
    (["simulate", "--throws", "1000000000"], "argument --throws: 1000000000: must be an integer in [1, 100000]"),
    (["poses", "--time", "0.39", "--plot", "{tmp}/p.png", "--plot-times", "0.3", "0.5", "100000"],
     "--plot-times 0.3 0.5 100000: need START <= END and a whole COUNT in [1, 200]"),
    (["poses", "--time", "0.39", "--plot-times", "0.3", "0.5", "3"], "--plot-times: applies to --plot only"),
    (["compare", "--random", "2", "--csv", "{tmp}"], "is a directory; give a file name inside it"),
    (["compare", "--random", "2", "--csv", "-"], "--csv -: give a file name"),
    (["solve", "--plot", "{tmp}"], "--plot {tmp}: is a directory"),
    (["solve", "--plot", "{tmp}/noext"], "unknown image format '(no extension)'"),
    (["export", "--out", "{tmp}"], "--out {tmp}: is a directory"),
    (["solve", "--planner", "nlp-free-time", "--hit-time", "0.39"],
     "--hit-time 0.39: does not apply to --planner nlp-free-time, which chooses the hit time itself"),
    (["solve", "--hit-time", "1e308"], "--hit-time 1e+308 (task.hit_time): must be at most 60 s"),
    (["solve", "--vertex-normals", "5"], "--vertex-normals 5: does not apply to shape = \"ellipse\""),
    (["solve", str(EXAMPLES / "fig8b_hexagon.toml"), "--samples", "50"], "--samples 50: does not apply to shape = \"polygon\""),
    (["solve", "--planner", "discretised-min-energy", "--policy", "earliest"], "whose scan policy is min-energy"),
])
def test_bad_counts_paths_and_conflicts_exit_2_at_once(run, tmp_path, argv, words):
    code, out, err = run(*[a.replace("{tmp}", str(tmp_path)) for a in argv])
    assert code == 2 and words.replace("{tmp}", str(tmp_path)) in err and "Traceback" not in err
    assert out == ""   # nothing was planned or printed before the error


def test_simulate_a_throw_that_never_comes_within_reach_says_so_in_one_line(run, tmp_path):
    far = with_line("throw", "position", "[5.0, 3.0]").replace("velocity = [-2.8, 1.2]", "velocity = [1.0, 0.0]")
    code, out, err = run("simulate", problem_file(tmp_path, far), "--throws", "2")
    assert code == 1 and "nothing to simulate" in err and "never comes within the bat's reach" in err
    assert "Traceback" not in err and len(err.strip().splitlines()) == 1


def test_a_failed_write_leaves_the_old_file_and_no_temporary_file(tmp_path):
    """A full disk in the middle of a write (simulated by a writer that fails after the first
    bytes): the previous file is intact, nothing else is left in the directory, one-line error."""
    from bat_opt.cli.common import UsageError, write_file

    target = tmp_path / "rows.csv"
    target.write_text("old contents\n")

    def full_disk(f):
        f.write(b"new, half")
        raise OSError(28, "No space left on device")

    with pytest.raises(UsageError, match=r"--csv .*rows.csv: cannot write \(No space left on device\)"):
        write_file("--csv", target, full_disk)
    assert target.read_text() == "old contents\n"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["rows.csv"]
    write_file("--csv", target, "new contents\n")
    assert target.read_text() == "new contents\n"


# --- outputs that cannot be written: one line before any work, nothing half-written ----------

@pytest.mark.parametrize("argv, flag, words", [
    (["solve", "--plot", "/proc/x.png"], "--plot /proc/x.png", "directory '/proc' is not writable"),
    (["solve", "--animate", "/proc/x.gif"], "--animate /proc/x.gif", "directory '/proc' is not writable"),
    (["export", "--out", "/sys/x.csv"], "--out /sys/x.csv", "directory '/sys' is not writable"),
    (["compare", "--random", "1", "--csv", "/sys/rows.csv"], "--csv /sys/rows.csv", "directory '/sys' is not writable"),
    (["simulate", "--throws", "1", "--plot", "/proc/x.png"], "--plot /proc/x.png", "directory '/proc' is not writable"),
])
def test_an_unwritable_directory_is_refused_before_any_work(run, argv, flag, words):
    """/proc and /sys refuse new files even to root, whom os.access calls able to write anywhere
    (bug caught: the check asked os.access, so the solve ran and the write then died with a
    FileNotFoundError or PermissionError traceback)."""
    code, out, err = run(*argv)
    assert code == 2 and out == "", err
    assert err.startswith(f"bat-opt: error: {flag}: {words} (") and len(err.strip().splitlines()) == 1


def test_the_writability_check_leaves_nothing_behind(tmp_path):
    """The check creates a file to know it can, and removes it (bug caught: a probe file left
    beside the user's outputs)."""
    from bat_opt.cli.common import check_output_path

    assert check_output_path("--csv", tmp_path / "rows.csv") == tmp_path / "rows.csv"
    assert list(tmp_path.iterdir()) == []


def test_a_directory_gone_between_the_check_and_the_write_is_one_line(tmp_path):
    """The write's own temporary file fails (the directory removed after the check): a one-line
    UsageError, not a FileNotFoundError traceback."""
    from bat_opt.cli.common import UsageError, write_file

    with pytest.raises(UsageError, match=r"--csv .*gone/rows.csv: cannot write \(No such file or directory\)"):
        write_file("--csv", tmp_path / "gone" / "rows.csv", "a,b\n")


def _closed_stdout(argv):
    """``bat-opt ARGV >&-``: standard output closed in the child (file descriptor 1 not open)."""
    import os
    import subprocess
    import sys

    return subprocess.run([sys.executable, "-m", "bat_opt", *argv], stderr=subprocess.PIPE, text=True,
                          preexec_fn=lambda: os.close(1))


@pytest.mark.parametrize("argv", [["solve", "--json"], ["export"], ["compare", "--random", "2"],
                                  ["simulate", "--throws", "1", "--mode", "plan-once"]])
def test_a_closed_standard_output_is_one_line_and_exit_2(argv):
    """Bug caught: an AttributeError traceback (sys.stdout is None) after the whole run."""
    r = _closed_stdout(argv)
    assert r.returncode == 2, r.stderr
    assert r.stderr == ("bat-opt: error: standard output is closed; redirect it (>/dev/null to discard the report, "
                        "or to a file)\n")


def test_a_closed_standard_error_keeps_errors_out_of_the_data():
    """``2>&-``: an error goes nowhere rather than into standard output (print(file=None) writes
    to stdout), and the exit code still says it."""
    import os
    import subprocess
    import sys

    r = subprocess.run([sys.executable, "-m", "bat_opt", "solve", "--hit-time", "1e308", "--json"],
                       stdout=subprocess.PIPE, text=True, preexec_fn=lambda: os.close(2))
    assert r.returncode == 2 and r.stdout == ""


@pytest.mark.parametrize("argv", [["solve", "--json"], ["export"], ["compare", "--random", "1"]])
def test_a_full_standard_output_is_one_line_and_exit_2(argv):
    import subprocess
    import sys

    with open("/dev/full", "w") as full:
        r = subprocess.run([sys.executable, "-m", "bat_opt", *argv], stdout=full, stderr=subprocess.PIPE, text=True)
    assert r.returncode == 2, r.stderr
    assert r.stderr.strip() == "bat-opt: error: cannot write standard output (No space left on device)"


# --- answers that must not be silent nonsense -------------------------------------------------

def test_poses_and_solve_agree_on_the_swing_branch(run):
    """Fig. 7 at t = 0.45: the only feasible poses are mirrored; solve finds no pose in the swing's
    branch, and poses now says so (and exits 1, as solve does) instead of listing them as if usable."""
    fig7 = EXAMPLES / "fig7_polygon.toml"
    code_p, out_p, _ = run("poses", fig7, "--time", "0.45")
    code_s, out_s, _ = run("solve", fig7, "--hit-time", "0.45")
    assert code_p == code_s == 1
    assert "0 of them in the standard Theta_2 branch the swing runs in" in out_p and "mirrored" in out_p
    assert "in the Theta_2 branch the swing runs in" in out_s


def test_empty_statistics_print_none_not_nan(run, tmp_path):
    far = with_line("throw", "position", "[5.0, 3.0]").replace("velocity = [-2.8, 1.2]", "velocity = [1.0, 0.0]")
    code, out, _ = run("compare", problem_file(tmp_path, far), "--planners", "discretised,nlp")
    assert code == 0 and "nan" not in out.lower() and "none" in out


def test_export_with_the_nlp_planner_works_on_the_default_problem(run, tmp_path):
    """The documented default command: the plan is made for the swing model Ruckig can follow."""
    code, out, err = run("export", "--planner", "nlp", "--out", tmp_path / "x.csv")
    assert code == 0, err
    assert "planned with --swing-model jerk-limited" in out and "checks    all passed" in out
    # an explicit choice is kept, and fails as it must
    code, _, err = run("export", "--planner", "nlp", "--swing-model", "paper", "--out", tmp_path / "y.csv")
    assert code == 1 and "plan with [model] swing = \"jerk-limited\"" in err


@pytest.mark.parametrize("command, extra", [("solve", []), ("poses", ["--time", "0.39"]),
                                            ("export", ["--out", "{tmp}/x.csv"]), ("compare", []),
                                            ("simulate", ["--throws", "1", "--mode", "plan-once"])])
def test_every_plot_says_where_it_went(run, tmp_path, command, extra):
    argv = [command, str(EXAMPLES / "fig5_6_ellipse.toml"), *[e.replace("{tmp}", str(tmp_path)) for e in extra],
            "--plot", str(tmp_path / "fig.png")]
    code, out, err = run(*argv)
    assert code in (0, 1), err
    assert f"plot      {tmp_path / 'fig.png'}" in out + err
    # not just a PNG header: an image of a sensible size with something drawn on it (bug caught:
    # a command saving an empty figure, e.g. before drawing or after clearing it)
    assert_png_drawn(tmp_path / "fig.png")


# --- help -------------------------------------------------------------------------------------

def test_help_shows_every_option_with_a_line_its_default_and_the_exit_codes(capsys):
    from bat_opt.cli import build_parser
    from bat_opt.cli.common import exit_codes

    parser = build_parser()
    sub = next(a for a in parser._actions if a.__class__.__name__ == "_SubParsersAction")
    for name, p in sub.choices.items():
        for action in p._actions:
            if action.option_strings and action.dest != "help":
                assert action.help, f"{name} {action.option_strings[0]} has no help line"
        # its own exit codes, 130 included (bug caught: every command's --help saying "1 no
        # feasible hit", simulate's too, which exited 0 with no throw planned)
        assert p.epilog == exit_codes(name) and "130 interrupted (Ctrl-C)" in p.epilog, name
        assert " ".join(p.format_help().split()).endswith(" ".join(exit_codes(name).split())), name
    assert "1 no feasible hit" in sub.choices["solve"].epilog
    assert "1 none was planned" in sub.choices["simulate"].epilog
    for name in ("compare", "sweep"):   # they exit 0 whatever the planners found: no 1 to document
        assert " 1 " not in sub.choices[name].epilog, name
    solve_help = sub.choices["solve"].format_help()
    assert "(default: discretised)" in solve_help
    assert "(default: 100)" in sub.choices["simulate"].format_help()


def test_a_simulation_without_any_plan_prints_none_not_nan_and_exits_1(run, tmp_path):
    """No throw can be planned with a crawling arm: the summary says none, never nan%, and the
    exit code is 1 with the commonest reason, as solve's for no feasible hit (bug caught: exit 0
    with 0 of N throws planned)."""
    slow = with_line("arm", "omega", "[0.01, 0.01]")
    code, out, err = run("simulate", problem_file(tmp_path, slow), "--throws", "2", "--mode", "plan-once")
    assert code == 1, err
    assert "nan" not in out.lower() and "0 of 2 throws planned" in out and "median target error none" in out
    assert err.startswith("bat-opt: no throw was planned (2 throws); the commonest reason (2 of them): ")
    assert len(err.strip().splitlines()) == 1


def test_a_polygon_with_too_many_vertices_is_refused(run, tmp_path):
    """101 vertices x 1000 normals would put 1e5 contacts in one hit time: beyond the memory
    bound of the candidates, so the schema refuses it (and says the limit)."""
    import math

    n = 101
    verts = [[0.05 * math.cos(2 * math.pi * k / n), 0.05 * math.sin(2 * math.pi * k / n)] for k in range(n)]
    text = DEFAULT.replace('shape = "ellipse"', 'shape = "polygon"').replace("semi_axes = [0.075, 0.05]",
                                                                          f"vertices = {verts}")
    code, _, err = run("solve", problem_file(tmp_path, text))
    assert code == 2 and "has 101 vertices; at most 100" in err


def test_written_files_get_the_umask_permissions_not_the_temporary_files(run, tmp_path):
    """The atomic write goes through a private (0600) temporary file: the result must not stay
    private."""
    import os

    umask = os.umask(0o022)
    try:
        code, _, err = run("solve", "--plot", tmp_path / "p.png")
    finally:
        os.umask(umask)
    assert code == 0, err
    assert (tmp_path / "p.png").stat().st_mode & 0o777 == 0o644


def test_workers_with_a_scheduler_address_cannot_apply(run):
    code, _, err = run("compare", "--random", "1", "--scheduler", "tcp://127.0.0.1:9", "--workers", "3")
    assert code == 2 and "--workers 3: applies to --scheduler local only" in err


def test_an_unreachable_scheduler_is_one_line_naming_it(run, monkeypatch):
    from bat_opt import parallel

    monkeypatch.setattr(parallel, "CONNECT_TIMEOUT", 1.0)
    code, _, err = run("compare", "--random", "1", "--scheduler", "tcp://127.0.0.1:9")
    assert code == 2 and err.startswith("bat-opt: error: --scheduler tcp://127.0.0.1:9: cannot connect")
    assert len(err.strip().splitlines()) == 1 and "standard output" not in err
