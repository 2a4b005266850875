"""The problem-file reference (docs/problem-files.md) is the schema: it lists every key the schema
accepts, its uncommented lines are the built-in default problem, and each commented line is valid
TOML when uncommented. The README's quick start is what CI runs, with the lock. Catches: a key
added to the schema but not documented, documented values that drift from the default, reference
lines a user cannot paste, a quick start CI does not prove."""

import re
import tomllib

from bat_opt import default_problem, problem_from_dict
from bat_opt import problem as schema

from conftest import ROOT

README = (ROOT / "README.md").read_text()
#: the problem-file reference: the page that holds the full schema, every key written out
REFERENCE = (ROOT / "docs" / "problem-files.md").read_text()
BLOCK = re.search(r"```toml\n(\[object\].*?)```", REFERENCE, re.S).group(1)


def test_the_reference_lists_every_key_of_the_schema():
    documented = {}
    table = None
    for line in BLOCK.splitlines():
        m = re.match(r"\[(\w+)\]", line)
        if m:
            table = m.group(1)
            continue
        m = re.match(r"#?\s*(\w+) = ", line)
        if m:
            documented.setdefault(table, set()).add(m.group(1))
    for table, keys in schema._TABLES.items():
        assert set(keys) == documented.get(table, set()), table


def test_the_page_is_what_the_schema_writes():
    """The reference blocks and the key tables of docs/problem-files.md (the problem file) and
    docs/truth.md (the world file) are what tools/write_reference.py writes from the key
    declarations now. Bug caught: a key whose bound,
    default, unit, help or flag changed in the code while the page still shows the old one (the
    reference is generated, so it can only drift by not being regenerated)."""
    import importlib.util

    spec = importlib.util.spec_from_file_location("write_reference", ROOT / "tools" / "write_reference.py")
    tool = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(tool)
    for page, path in tool.PAGES.items():
        text = path.read_text()
        for name, body in tool.generated(page).items():
            m = tool.region(name).search(text)
            assert m, f"{path.name} has no generated region {name}"
            assert m.group(1) == body, f"{path.name}'s {name} is stale: run python tools/write_reference.py"


def test_the_uncommented_reference_is_the_default_problem():
    P = problem_from_dict(tomllib.loads(BLOCK), name=default_problem().name)
    assert P == default_problem()


def test_every_commented_key_line_is_valid_toml():
    for line in BLOCK.splitlines():
        m = re.match(r"# (\w+ = .*)$", line)
        if m:
            tomllib.loads(m.group(1))


def test_ci_runs_the_quick_start_exactly():
    """The README's two quick-start commands are lines of `.ci/run` (there with `--quiet`, the one
    difference allowed), and both install with the lock. Bug caught: a quick start that drifts
    from what CI proves (a new user's first command untested), or a lock the README forgets."""
    block = re.search(r"## Quick start.*?```sh\n(.*?)```", README, re.S).group(1).strip().splitlines()
    ci = (ROOT / ".ci" / "run").read_text().replace(" --quiet", "").splitlines()
    assert len(block) == 2
    for command in block:
        assert command in ci, command
    assert "-c constraints.txt '.[test]'" in block[0]
    assert (ROOT / "constraints.txt").exists()


def test_the_lock_pins_every_dependency():
    """constraints.txt pins, with ==, every package pyproject.toml asks for, in the base install and
    in every extra. Bug caught: a dependency added to pyproject.toml without re-locking (the quick
    start would then install whatever is newest, and the README's numbers would not reproduce)."""
    import tomllib

    project = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]
    wanted = list(project["dependencies"]) + [r for rs in project["optional-dependencies"].values() for r in rs]
    norm = lambda name: re.sub(r"[-_.]+", "-", name).lower()   # noqa: E731  (PEP 503)
    pinned = {norm(m[1]) for m in re.finditer(r"^([A-Za-z0-9_.\-]+)==\S+$", (ROOT / "constraints.txt").read_text(), re.M)}
    names = {norm(re.match(r"[A-Za-z0-9_.\-]+", r).group(0)) for r in wanted}
    names.discard("bat-opt")          # the extras' own reference to the project ("bat_opt[all]")
    assert names and names <= pinned, sorted(names - pinned)
