"""The README's problem-file reference is the schema: it lists every key the schema accepts, its
uncommented lines are the built-in default problem, and each commented line is valid TOML when
uncommented. Catches: a key added to the schema but not documented, documented values that drift
from the default, reference lines a user cannot paste."""

import re
import tomllib

from bat_opt import default_problem, problem_from_dict
from bat_opt import problem as schema

from conftest import ROOT

README = (ROOT / "README.md").read_text()
BLOCK = re.search(r"```toml\n(\[object\].*?)```", README, re.S).group(1)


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


def test_the_uncommented_reference_is_the_default_problem():
    P = problem_from_dict(tomllib.loads(BLOCK), name=default_problem().name)
    assert P == default_problem()


def test_every_commented_key_line_is_valid_toml():
    for line in BLOCK.splitlines():
        m = re.match(r"# (\w+ = .*)$", line)
        if m:
            tomllib.loads(m.group(1))
