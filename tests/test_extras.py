"""The base install without its extras (bat_opt/extras.py): run as a process in which the extras'
packages cannot be imported (a meta-path finder refuses them, as an environment without them
would), `solve` and a CSV export work, and each command that needs an extra says which one in one
line, exit 2, with no traceback. `.ci/run` repeats the first part on a real base install.

Bugs caught: a module-level import of mujoco, dask or rosbags on the solve path (the base
install would be broken for every user), a missing extra surfacing as a traceback, the message
naming the wrong extra."""

import json
import os
import subprocess
import sys

import pytest

from conftest import ROOT

#: a python process with the extras' packages hidden, running bat-opt ARGV
BLOCKED = """
import sys
HIDDEN = {"mujoco", "dask", "distributed", "rosbags"}
class Hide:
    def find_spec(self, name, path=None, target=None):
        if name.split(".")[0] in HIDDEN:
            raise ModuleNotFoundError(f"No module named {name!r}", name=name)
        return None
sys.meta_path.insert(0, Hide())
from bat_opt.cli import main
code = main(sys.argv[1:])
assert not HIDDEN & {m.split(".")[0] for m in sys.modules}, "an extra's package was imported"
sys.exit(code)
"""


def bat_opt_without_extras(*argv):
    r = subprocess.run([sys.executable, "-c", BLOCKED, *map(str, argv)], capture_output=True, text=True,
                       cwd=ROOT, env=dict(os.environ, MPLBACKEND="Agg"))
    return r.returncode, r.stdout, r.stderr


def test_solve_and_a_csv_export_need_no_extra(tmp_path):
    """Bug caught: the base install broken by an extra imported on the planner's path."""
    code, out, err = bat_opt_without_extras("solve", "--json")
    assert code == 0, err
    assert json.loads(out)["status"] == "ok"
    code, out, err = bat_opt_without_extras("export", "--out", tmp_path / "c.csv")
    assert code == 0, err
    assert "\nt,q1," in (tmp_path / "c.csv").read_text()    # the CSV header after the plan's comment line


@pytest.mark.parametrize("argv, extra", [
    (("simulate", "--throws", "1", "--workers", "2"), "cluster"),
    (("simulate", "--throws", "1", "--truth", "realistic"), "sim"),
    (("export", "--format", "rosbag2", "--out", "{tmp}/bag"), "ros"),
])
def test_a_command_that_needs_an_extra_names_it_in_one_line(tmp_path, argv, extra):
    """Bug caught: a missing optional package as a traceback, or a message naming the wrong extra
    (the user would install the wrong one)."""
    code, out, err = bat_opt_without_extras(*(a.format(tmp=tmp_path) for a in argv))
    assert code == 2, err
    assert "Traceback" not in err
    lines = err.strip().splitlines()
    assert len(lines) == 1, err
    assert lines[0].startswith("bat-opt: error: ") and f"pip install 'bat_opt[{extra}]'" in lines[0]
    assert not (tmp_path / "bag").exists()
