"""Shared fixtures and helpers of the test suite."""

import contextlib
import fcntl
import io
import os
import select
import struct
import subprocess
import sys
import termios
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


def run_quiet(*argv):
    """``bat-opt ARGV`` in-process without capsys (for module-scoped fixtures): (code, stdout,
    stderr); argparse's usage errors count as exit codes."""
    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        try:
            code = main([str(a) for a in argv])
        except SystemExit as e:
            code = e.code
    return code, out.getvalue(), err.getvalue()


def write(tmp_path, text, name="p.toml"):
    """Write ``text`` to ``tmp_path / name`` and return the path."""
    p = tmp_path / name
    p.write_text(text)
    return p


@pytest.fixture
def numpy_path(monkeypatch):
    """The candidates computed by numpy, without the compiled kernels (BAT_OPT_KERNELS=0): for
    values pinned to the last digit from commits before the kernels, whose C math library differs
    from numpy's own arccos, arctan2 and hypot in the last bit (bat_opt.kernels)."""
    monkeypatch.setenv("BAT_OPT_KERNELS", "0")


@pytest.fixture
def run(capsys):
    """``run(*argv)``: the command line in-process, (exit code, stdout, stderr)."""
    return lambda *argv: run_cli(capsys, *argv)


def assert_png_drawn(path, min_width=400, min_height=300):
    """``path`` is a PNG image of at least min_width x min_height pixels that is not blank: its
    pixels vary (standard deviation > 0) and at least 1 % of them differ from the most common
    colour (the background). Returns the image array (rows, columns, channels)."""
    import numpy as np
    from matplotlib.image import imread

    path = Path(path)
    assert path.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n", f"{path}: not a PNG"
    img = imread(path)
    h, w = img.shape[:2]
    assert w >= min_width and h >= min_height, f"{path}: {w} x {h} px"
    assert float(np.std(img)) > 0.0, f"{path}: every pixel has the same value"
    # one integer per pixel (8 bits per channel), so that the most common colour is one bincount
    px = np.round(img.reshape(h * w, -1)[:, :4] * 255).astype(np.int64)
    code = np.zeros(h * w, dtype=np.int64)
    for c in range(px.shape[1]):
        code = code * 256 + px[:, c]
    colours, counts = np.unique(code, return_counts=True)
    drawn = 1.0 - counts.max() / code.size
    assert drawn >= 0.01, f"{path}: only {100 * drawn:.2f} % of the pixels differ from the background"
    return img


def run_on_terminal(argv, stdout=subprocess.DEVNULL, on_output=None, **popen):
    """``python -m bat_opt ARGV`` with standard error on a pseudo-terminal of 100 columns (tqdm draws
    its bar there), read until the process closes it or ends; ``on_output(seen, process)`` is called
    after each read with everything read so far. Returns (the process, after wait; the bytes)."""
    import pty

    master, slave = pty.openpty()
    fcntl.ioctl(slave, termios.TIOCSWINSZ, struct.pack("HHHH", 24, 100, 0, 0))
    p = subprocess.Popen([sys.executable, "-m", "bat_opt", *map(str, argv)], stdout=stdout, stderr=slave, **popen)
    os.close(slave)
    seen = b""
    while True:
        ready, _, _ = select.select([master], [], [], 0.2)
        if ready:
            try:
                data = os.read(master, 4096)
            except OSError:
                break
            if not data:
                break
            seen += data
            if on_output is not None:
                on_output(seen, p)
        elif p.poll() is not None:
            break
    p.wait()
    os.close(master)
    return p, seen


def random_throws(rng, n):
    """Hand-throw-like states (x, y, vx, vy, angle, omega): 3-4 m away, 5-9 m/s at 20-50 deg, any
    angle, spin +-15 rad/s (the flight filters' tests)."""
    import math

    out = []
    for _ in range(n):
        v, a = rng.uniform(5, 9), rng.uniform(math.radians(20), math.radians(50))
        out.append((rng.uniform(3, 4), rng.uniform(-0.2, 0.6), -v * math.cos(a), v * math.sin(a),
                    rng.uniform(0, 2 * math.pi), rng.uniform(-15, 15)))
    return out
