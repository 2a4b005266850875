"""Everything a user can type: huge numbers, wrong paths, counts without bounds, options that
cannot apply. Each case exits 2 with one line naming the field, the value and what is allowed,
and no traceback (the bugs: an OverflowError deep in the model, a numpy warning on stderr, a
file left half-written)."""

import pytest

from conftest import EXAMPLES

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
    ("arm", "phi", "[1e20, 1e20]", "arm.phi = [1e+20, 1e+20]: both limits must be in (0, 100000] rad/s^2"),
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
