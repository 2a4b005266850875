"""Shared fixtures and helpers of the test suite."""

from pathlib import Path

import pytest

from bat_opt.cli import main
from bat_opt.model.arm import Arm

ROOT = Path(__file__).resolve().parents[1]
EXAMPLES = ROOT / "examples"
#: the arm of Table I
ARM = Arm()


def run_cli(capsys, *argv):
    """Run ``bat-opt ARGV`` in-process: (exit code, stdout, stderr)."""
    code = main([str(a) for a in argv])
    out, err = capsys.readouterr()
    return code, out, err


@pytest.fixture
def run(capsys):
    """``run(*argv)``: the command line in-process, (exit code, stdout, stderr)."""
    return lambda *argv: run_cli(capsys, *argv)
