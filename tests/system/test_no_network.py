"""No packet leaves the machine: a short demo run, captured on every non-loopback interface.

Every process runs with ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST; with it, DDS (RTPS over
UDP, ports 7400 and up) must stay on loopback. Needs tcpdump and the right to capture;
skipped, with the reason, otherwise.
"""

import os
import shutil
import signal
import subprocess
import time

import pytest

RTPS_FILTER = "udp and portrange 7400-7999"


def _interfaces():
    """Names of the machine's non-loopback interfaces that are up (from /sys/class/net).

    An interface that is down carries no traffic at all (and tcpdump cannot open it).
    """
    root = "/sys/class/net"
    names = sorted(os.listdir(root)) if os.path.isdir(root) else []

    def up(name):
        try:
            with open(os.path.join(root, name, "operstate")) as fh:
                return fh.read().strip() != "down"
        except OSError:
            return True

    return [n for n in names if n != "lo" and up(n)]


@pytest.mark.slow
@pytest.mark.timeout(300)
def test_demo_sends_nothing_off_the_machine(processes, tmp_path):
    tcpdump = shutil.which("tcpdump")
    if tcpdump is None:
        pytest.skip("tcpdump is not installed: cannot capture traffic (install it to run this check)")
    interfaces = _interfaces()
    if not interfaces:
        pytest.skip("no non-loopback network interface on this machine: nothing can leave it")
    captures = []
    for name in interfaces:
        out = tmp_path / f"{name}.pcap"
        proc = subprocess.Popen([tcpdump, "-i", name, "-n", "-U", "-w", str(out), RTPS_FILTER],
                                stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
        captures.append((name, out, proc))
    time.sleep(1.0)
    for name, _, proc in captures:
        if proc.poll() is not None:
            err = proc.stderr.read().decode(errors="replace")
            for _, _, other in captures:
                if other.poll() is None:
                    other.kill()
            pytest.skip(f"tcpdump cannot capture on {name} (needs CAP_NET_RAW): {err.strip()[:200]}")
    try:
        demo = processes.start("cea_arm_bringup", "demo", ["--bag-dir", str(tmp_path / "bags"), "--no-plots"])
        code = demo.popen.wait(timeout=240)
        assert code in (0, 1), f"demo failed to run (exit {code}):\n{demo.log_text()[-3000:]}"
    finally:
        for _, _, proc in captures:
            if proc.poll() is None:
                proc.send_signal(signal.SIGINT)
                proc.wait(timeout=10)
    for name, out, _ in captures:
        read = subprocess.run([tcpdump, "-n", "-r", str(out)], capture_output=True, text=True, timeout=60)
        packets = [line for line in read.stdout.splitlines() if line.strip()]
        assert not packets, f"{len(packets)} RTPS packets on {name}, e.g. {packets[:3]}"
