"""node_main.exit_process: the process ends with the status given, its C and Python output
streams flushed first (log lines written through C's stdio reach a file or pipe)."""

import subprocess
import sys

SCRIPT = r"""
import ctypes, sys
from cea_arm_ros import node_main
libc = ctypes.CDLL(None)
libc.printf(b"from C stdio, still in its buffer\n")   # stdout is a pipe: fully buffered
sys.stdout.write("from Python, no newline")             # Python's buffer (no -u)
node_main.exit_process(3)
print("never reached")
"""


def test_exit_process_flushes_c_and_python_streams_and_keeps_the_status():
    done = subprocess.run([sys.executable, "-c", SCRIPT], capture_output=True, text=True, timeout=60,
                          env={k: v for k, v in __import__("os").environ.items() if k != "PYTHONUNBUFFERED"})
    assert done.returncode == 3, done.stderr
    assert "from C stdio, still in its buffer\n" in done.stdout, done.stdout
    assert "from Python, no newline" in done.stdout and "never reached" not in done.stdout, done.stdout
