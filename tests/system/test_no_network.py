"""No packet leaves the machine: the demo runs, captured on every non-loopback interface.

Every process runs with ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST; with it, DDS (RTPS over
UDP, ports 7400 and up) must stay on loopback. The capture (conftest.OffMachineCapture) runs
from the demo's own tests (test_demo.py, before this file) on; when none of them ran in this
session, a short demo run of its own. Needs tcpdump and the right to capture; skipped, with
the reason, otherwise.
"""

import pytest


@pytest.mark.slow
@pytest.mark.timeout(300)
def test_demo_sends_nothing_off_the_machine(processes, tmp_path, off_machine_capture):
    capture = off_machine_capture
    if capture.skip_reason:
        pytest.skip(capture.skip_reason)
    if capture.demos == 0:
        demo = processes.start("cea_arm_bringup", "demo", ["--bag-dir", str(tmp_path / "bags"), "--no-plots"])
        code = demo.popen.wait(timeout=240)
        assert code in (0, 1), f"demo failed to run (exit {code}):\n{demo.log_text()[-3000:]}"
        capture.demos += 1
    for name, packets in capture.packets().items():
        assert not packets, f"{len(packets)} RTPS packets on {name} during {capture.demos} demo runs, e.g. {packets[:3]}"
