"""cea_arm_ros.netns (two hosts as network namespaces) and the discovery range of ros_environment.

The namespace tests need root (skipped with the reason otherwise): the two hosts reach
each other over the veth, only over it, and every namespace goes when the context ends,
also when the body raised.
"""

import subprocess
import sys
import time

import pytest

from cea_arm_ros.netns import ROBOT_ADDRESS, WORKSTATION_ADDRESS, TwoHosts, unavailable_reason
from cea_arm_ros.processes import ros_environment


def test_discovery_range_is_localhost_unless_asked():
    assert ros_environment(30, base={})["ROS_AUTOMATIC_DISCOVERY_RANGE"] == "LOCALHOST"
    assert ros_environment(30, base={"ROS_AUTOMATIC_DISCOVERY_RANGE": "SUBNET"})[
        "ROS_AUTOMATIC_DISCOVERY_RANGE"] == "LOCALHOST"
    assert ros_environment(30, base={}, discovery_range="SUBNET")["ROS_AUTOMATIC_DISCOVERY_RANGE"] == "SUBNET"
    with pytest.raises(ValueError, match=r"discovery_range: one of LOCALHOST, SUBNET, got 'SYSTEM_DEFAULT'"):
        ros_environment(30, base={}, discovery_range="SYSTEM_DEFAULT")


def test_prefix_must_fit_an_interface_name():
    with pytest.raises(ValueError, match=r"prefix: at most 13 characters"):
        TwoHosts("a" * 14)


@pytest.fixture
def root_only():
    reason = unavailable_reason()
    if reason is not None:
        pytest.skip(reason)


_RECEIVE = ("import socket, sys; s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM); s.bind(('0.0.0.0', 47999)); "
            "s.settimeout(float(sys.argv[1])); print(s.recvfrom(64)[0].decode())")
_SEND = ("import socket, sys, time; s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)\n"
         "for _ in range(20):\n    s.sendto(b'hello', (sys.argv[1], 47999)); time.sleep(0.05)")


def _udp_reaches(hosts, host, address, timeout=1.0):
    """True if a UDP datagram sent from ``host`` to ``address`` arrives (at the other host)."""
    other = TwoHosts.WORKSTATION if host == TwoHosts.ROBOT else TwoHosts.ROBOT
    receiver = subprocess.Popen([*hosts.exec_prefix(other), sys.executable, "-c", _RECEIVE, str(timeout)],
                                stdout=subprocess.PIPE, stderr=subprocess.DEVNULL, text=True)
    time.sleep(0.3)
    subprocess.run([*hosts.exec_prefix(host), sys.executable, "-c", _SEND, address], capture_output=True, timeout=30)
    out, _ = receiver.communicate(timeout=30)
    return out.strip() == "hello"


@pytest.mark.usefixtures("root_only")
def test_two_hosts_reach_each_other_over_the_veth_only():
    with TwoHosts() as hosts:
        assert hosts.exists()
        assert _udp_reaches(hosts, TwoHosts.ROBOT, WORKSTATION_ADDRESS)
        assert _udp_reaches(hosts, TwoHosts.WORKSTATION, ROBOT_ADDRESS)
        # Only loopback and the veth end in each namespace: no way to the machine's networks.
        for host in (TwoHosts.ROBOT, TwoHosts.WORKSTATION):
            links = subprocess.run(["ip", "-n", hosts.namespaces[host], "-o", "link"], capture_output=True,
                                   text=True, check=True).stdout
            names = sorted(line.split(":")[1].strip().split("@")[0] for line in links.splitlines())
            assert names == sorted(["lo", hosts.links[host]])
            routes = subprocess.run(["ip", "-n", hosts.namespaces[host], "route"], capture_output=True,
                                    text=True, check=True).stdout
            assert "default" not in routes
        hosts.set_link(False)
        assert not _udp_reaches(hosts, TwoHosts.ROBOT, WORKSTATION_ADDRESS)
        hosts.set_link(True)
        assert _udp_reaches(hosts, TwoHosts.ROBOT, WORKSTATION_ADDRESS, timeout=3.0)
    assert not hosts.exists()


@pytest.mark.usefixtures("root_only")
def test_namespaces_go_when_the_body_raises():
    with pytest.raises(RuntimeError, match="boom"):
        with TwoHosts() as hosts:
            assert hosts.exists()
            raise RuntimeError("boom")
    assert not hosts.exists()
