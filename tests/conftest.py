"""Shared fixtures and helpers of the test suite."""

from pathlib import Path

import pytest

from bat_opt.cli import main
from bat_opt.model.arm import Arm

# (the tests of formulations/ live in tests/nlp/: a folder named tests/formulations/ would be a
# namespace package "formulations" on pytest's sys.path, shadowing the project's own package)
ROOT = Path(__file__).resolve().parents[1]

EXAMPLES = ROOT / "examples"
#: the arm of Table I
ARM = Arm()


def run_cli(capsys, *argv):
    """Run ``bat-opt ARGV`` in-process: (exit code, stdout, stderr); argparse's usage errors
    (SystemExit) count as exit codes too."""
    try:
        code = main([str(a) for a in argv])
    except SystemExit as e:
        code = e.code
    out, err = capsys.readouterr()
    return code, out, err


def write(tmp_path, text, name="p.toml"):
    """Write ``text`` to ``tmp_path / name`` and return the path."""
    p = tmp_path / name
    p.write_text(text)
    return p


@pytest.fixture
def run(capsys):
    """``run(*argv)``: the command line in-process, (exit code, stdout, stderr)."""
    return lambda *argv: run_cli(capsys, *argv)
