"""Progress on a terminal, none elsewhere: a scan that runs longer than about two seconds shows a
progress bar when standard error is a terminal, and a run whose standard error is not a terminal
shows none. Catches: a bar forced on pipes and logs, or long runs that show nothing."""

import fcntl
import os
import pty
import select
import struct
import subprocess
import sys
import termios

from conftest import EXAMPLES

SLOW = (EXAMPLES / "fig5_6_ellipse.toml").read_text() + """
[planner]
samples = 12000
time_step = 0.001
policy = "min-energy"
"""


def _run_with_terminal_stderr(argv):
    master, slave = pty.openpty()
    fcntl.ioctl(slave, termios.TIOCSWINSZ, struct.pack("HHHH", 24, 100, 0, 0))   # a terminal of 100 columns
    p = subprocess.Popen([sys.executable, "-m", "bat_opt", *argv], stdout=subprocess.DEVNULL, stderr=slave)
    os.close(slave)
    out = b""
    while True:
        ready, _, _ = select.select([master], [], [], 0.2)
        if ready:
            try:
                data = os.read(master, 4096)
            except OSError:
                break
            if not data:
                break
            out += data
        elif p.poll() is not None:
            break
    p.wait()
    os.close(master)
    return p.returncode, out.decode(errors="replace")


def test_a_long_scan_shows_progress_on_a_terminal_and_none_on_a_pipe(tmp_path):
    problem = tmp_path / "slow.toml"
    problem.write_text(SLOW)
    code, err = _run_with_terminal_stderr(["solve", str(problem)])
    assert code == 0 and "hit times" in err and "chunk" in err
    r = subprocess.run([sys.executable, "-m", "bat_opt", "solve", str(problem)], capture_output=True, text=True)
    assert r.returncode == 0 and r.stderr == ""
