"""`bat-opt export`: the command writes the WAM joint commands of a plan (bat_opt.cli.export),
and bad options and problems without a plan exit with 2 and 1."""

import json

import pytest

from bat_opt.cli import main
from bat_opt.trajectory.export import read

from conftest import ROOT, run_cli


def test_export_cli(capsys, tmp_path):
    out = tmp_path / "swing.csv"
    code, stdout, err = run_cli(capsys, "export", "--out", out)
    assert code == 0, err
    assert "peak bat-tip speed" in stdout and "checks    all passed" in stdout
    assert read(out)["meta"]["plan"]["planner"] == "discretised"
    code, stdout, err = run_cli(capsys, "export", "--format", "json")
    assert code == 0 and json.loads(stdout)["meta"]["generator"] == "ruckig" and "checks" in err


@pytest.mark.parametrize("argv, words", [
    (["export", "--out", "x.txt"], "cannot tell the format"),
    (["export", "--format", "npz"], "needs --out"),
    (["export", "--rate", "1"], "--rate 1.0"),
    (["export", "--out", "/nonexistent/x.csv"], "--out /nonexistent/x.csv: directory '/nonexistent' does not exist"),
    (["export", "--samples", "0"], "--samples 0"),
])
def test_export_bad_options_exit_2(capsys, argv, words):
    code, _, err = run_cli(capsys, *argv)
    assert code == 2 and words in err and "Traceback" not in err


def test_export_bad_generator_exit_2(capsys):
    with pytest.raises(SystemExit) as e:
        main(["export", "--generator", "magic"])
    assert e.value.code == 2


def test_export_no_plan_exit_1(capsys, tmp_path):
    P = tmp_path / "far.toml"
    P.write_text((ROOT / "bat_opt" / "data" / "default.toml").read_text()
                 .replace("target = [1.5, 0.1]", "target = [40.0, 0.1]"))
    code, _, err = run_cli(capsys, "export", P, "--out", tmp_path / "x.csv")
    assert code == 1 and "no plan to export" in err
