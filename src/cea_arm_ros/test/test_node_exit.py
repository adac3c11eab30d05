"""node_main.exit_process: the process ends with the status given, its atexit functions run
and its C and Python output streams flushed first (log lines written through C's stdio reach
a file or pipe); SIGUSR1 and the exit deadline write every thread's stack."""

import subprocess
import sys

SCRIPT = r"""
import atexit, ctypes, sys
from cea_arm_ros import node_main
atexit.register(lambda: sys.stdout.write("atexit function ran\n"))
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
    assert "atexit function ran" in done.stdout, done.stdout


STUCK = r"""
import os, signal, sys, time
from cea_arm_ros import node_main
node_main.EXIT_DEADLINE = 0.5
node_main.init([])
os.kill(os.getpid(), signal.SIGUSR1)  # every thread's stack to stderr; the process goes on
time.sleep(0.2)
print("still running after SIGUSR1", flush=True)
os.kill(os.getpid(), signal.SIGINT)   # the stop flag, and the exit deadline armed
time.sleep(0.05)
print("flag", node_main.received, flush=True)


def a_shutdown_that_hangs():
    time.sleep(30)


a_shutdown_that_hangs()
"""


def test_sigusr1_dumps_stacks_and_a_stop_past_its_deadline_exits_1_with_them():
    import time

    t0 = time.monotonic()
    done = subprocess.run([sys.executable, "-c", STUCK], capture_output=True, text=True, timeout=60)
    took = time.monotonic() - t0
    assert done.returncode == 1, (done.returncode, done.stdout, done.stderr)
    assert "still running after SIGUSR1" in done.stdout and "flag [2]" in done.stdout, done.stdout
    dumps = done.stderr.split("most recent call first")
    assert len(dumps) >= 3, done.stderr  # one dump on SIGUSR1, one at the deadline
    assert "a_shutdown_that_hangs" in dumps[-1] and "a_shutdown_that_hangs" not in dumps[1], done.stderr
    assert took < 20, f"{took:.1f} s: the deadline did not end the process"
