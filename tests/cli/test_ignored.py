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
