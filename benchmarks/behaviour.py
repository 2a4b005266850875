"""Record the tool's observable behaviour, or check it against a recording.

A restructuring or a speed-up must not change a result. This script runs the command line
(so it does not depend on the package's internal layout) on the example problems and on
seeded random throws, and stores every JSON answer and exit code::

    python benchmarks/behaviour.py record DIR     # before the change
    python benchmarks/behaviour.py check DIR      # after: statuses equal, numbers within 1e-9

Timings (any key that measures wall time) are ignored; every other number must agree within
``--atol`` (default 1e-9), every string and status exactly.
"""
from __future__ import annotations

import argparse
import json
import math
import re
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
EXAMPLES = sorted(str(p.relative_to(ROOT)) for p in (ROOT / "examples").glob("*.toml"))
# keys that hold wall-clock measurements; everything else is a result
TIMING = re.compile(r"(solve_time|time_fixed|_ms$|time_ratio|wall|elapsed|planning_time)")


def _runs() -> dict[str, list[str]]:
    runs = {
        "compare": ["compare", *EXAMPLES, "--random", "150", "--random-version", "1", "--seed", "5",
                    "--planners", "discretised,nlp,discretised-min-energy", "--json"],
    }
    for problem in [None, *EXAMPLES]:
        name = "default" if problem is None else Path(problem).stem
        extra = [] if problem is None else [problem]
        for planner in ("discretised", "nlp", "nlp-free-time"):
            runs[f"solve-{name}-{planner}"] = ["solve", *extra, "--planner", planner, "--json"]
        for planner in ("discretised", "nlp"):
            runs[f"export-{name}-{planner}"] = ["export", *extra, "--planner", planner,
                                                "--swing-model", "jerk-limited",
                                                "--format", "json"]
    # the impact models, friction and the selections, which branch apart inside the planners
    for planner in ("discretised", "nlp"):
        for name, flags in {"paper-impact": ["--impact", "paper", "--energy", "paper"],
                            "friction": ["--friction", "0.3"],
                            "robust": ["--selection", "robust"],
                            "friction-robust": ["--friction", "0.2", "--selection", "robust"]}.items():
            for problem in ("examples/fig8a_pingpong.toml", "examples/fig8b_hexagon.toml"):
                runs[f"solve-{Path(problem).stem}-{planner}-{name}"] = [
                    "solve", problem, "--planner", planner, *flags, "--json"]
    # the closed loop under both truths (same machine, same process layout: deterministic)
    for problem in (None, "examples/fig8a_pingpong.toml", "examples/fig8b_hexagon.toml"):
        name = "default" if problem is None else Path(problem).stem
        extra = [] if problem is None else [problem, "--ignore-hit-time"]
        for truth, throws in (("ideal", "6"), ("realistic", "4")):
            runs[f"simulate-{name}-{truth}"] = ["simulate", *extra, "--truth", truth,
                                                "--throws", throws, "--seed", "2", "--json"]
    return runs


def _bat_opt() -> list[str]:
    exe = Path(sys.executable).with_name("bat-opt")
    return [str(exe)] if exe.exists() else [sys.executable, "-m", "bat_opt.cli"]


def record(directory: Path) -> None:
    directory.mkdir(parents=True, exist_ok=True)
    for name, args in _runs().items():
        proc = subprocess.run([*_bat_opt(), *args], cwd=ROOT, capture_output=True, text=True)
        try:
            output = json.loads(proc.stdout) if proc.stdout.strip() else None
        except json.JSONDecodeError:
            output = {"unparsed": proc.stdout}
        (directory / f"{name}.json").write_text(
            json.dumps({"args": args, "returncode": proc.returncode, "output": output}))
        print(f"{name:45s} exit {proc.returncode}", flush=True)


def _diff(a, b, path: str, atol: float, out: list[str]) -> None:
    if isinstance(a, dict) and isinstance(b, dict):
        for key in sorted(set(a) | set(b)):
            if TIMING.search(key):
                continue
            if key not in a or key not in b:
                out.append(f"{path}.{key}: present in only one")
                continue
            _diff(a[key], b[key], f"{path}.{key}", atol, out)
    elif isinstance(a, list) and isinstance(b, list):
        if len(a) != len(b):
            out.append(f"{path}: length {len(a)} != {len(b)}")
            return
        for i, (x, y) in enumerate(zip(a, b)):
            _diff(x, y, f"{path}[{i}]", atol, out)
    elif isinstance(a, bool) or isinstance(b, bool) or isinstance(a, str) or a is None:
        if a != b:
            out.append(f"{path}: {a!r} != {b!r}")
    elif isinstance(a, (int, float)) and isinstance(b, (int, float)):
        if math.isnan(a) and math.isnan(b):
            return
        if not abs(a - b) <= atol * max(1.0, abs(a)):
            out.append(f"{path}: {a!r} != {b!r} (diff {abs(a - b):.3g})")
    elif a != b:
        out.append(f"{path}: {a!r} != {b!r}")


def check(directory: Path, atol: float) -> int:
    """Replay every recorded run (its stored arguments) and compare."""
    with_diffs = 0
    recorded = sorted(directory.glob("*.json"))
    if not recorded:
        print(f"{directory}: no recorded runs (record them first with: behaviour.py record {directory})",
              file=sys.stderr)
        return 2
    missing = sorted(set(_runs()) - {p.stem for p in recorded})
    if missing:
        print(f"not in the recording (recorded by an older behaviour.py?): {', '.join(missing)}", file=sys.stderr)
    for path in recorded:
        name, reference = path.stem, json.loads(path.read_text())
        args = reference["args"]
        proc = subprocess.run([*_bat_opt(), *args], cwd=ROOT, capture_output=True, text=True)
        output = json.loads(proc.stdout) if proc.stdout.strip() else None
        diffs: list[str] = []
        if proc.returncode != reference["returncode"]:
            diffs.append(f"exit {proc.returncode} != {reference['returncode']}")
        _diff(reference["output"], output, "", atol, diffs)
        print(f"{name:45s} {'same' if not diffs else f'{len(diffs)} differences'}", flush=True)
        for line in diffs[:10]:
            print(f"    {line}")
        with_diffs += bool(diffs)
    print(f"{with_diffs} of {len(recorded)} runs differ")
    return 1 if with_diffs else 0


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("action", choices=["record", "check"])
    parser.add_argument("directory", type=Path)
    parser.add_argument("--atol", type=float, default=1e-9)
    args = parser.parse_args()
    if args.action == "record":
        record(args.directory)
        return 0
    return check(args.directory, args.atol)


if __name__ == "__main__":
    sys.exit(main())
