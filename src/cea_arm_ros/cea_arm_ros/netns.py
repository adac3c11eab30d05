"""Two "hosts" on one machine: two network namespaces joined by a veth pair (needs root).

``TwoHosts`` makes namespaces ``<prefix>r`` ("robot") and ``<prefix>w`` ("workstation"),
each with its loopback up and one end of a veth pair (addresses ``ROBOT_ADDRESS`` and
``WORKSTATION_ADDRESS`` on ``SUBNET``, multicast routed on the veth), and removes them all
when it closes, whatever happened meanwhile. A process started with ``exec_prefix(host)``
in front of its command runs inside that namespace: it sees only that host's loopback and
its end of the veth, so DDS discovery with ``ROS_AUTOMATIC_DISCOVERY_RANGE=SUBNET`` there
reaches exactly the other namespace, and nothing it sends can leave the two namespaces.
Used by the two-hosts system test and benchmark; no rclpy here.
"""

from __future__ import annotations

import os
import shutil
import subprocess
import uuid

SUBNET = "10.231.0.0/24"
ROBOT_ADDRESS = "10.231.0.1"
WORKSTATION_ADDRESS = "10.231.0.2"
_PREFIX_LEN = 24
_IP_TIMEOUT = 10.0


class NamespaceError(RuntimeError):
    """A namespace or link command failed (its command line and stderr in the message)."""


def _ip(*args: str, check: bool = True) -> subprocess.CompletedProcess:
    done = subprocess.run(["ip", *args], capture_output=True, text=True, timeout=_IP_TIMEOUT)
    if check and done.returncode != 0:
        raise NamespaceError(f"'ip {' '.join(args)}' failed (exit {done.returncode}): {done.stderr.strip()}")
    return done


def unavailable_reason() -> str | None:
    """Why two namespaces cannot be made here (no ``ip``, not root, creation refused), or None.

    Tries for real: adds a namespace of a unique name, runs ``true`` in it, removes it.
    """
    if shutil.which("ip") is None:
        return "the 'ip' command (iproute2) is not installed"
    if os.geteuid() != 0:
        return "making network namespaces needs root (CAP_SYS_ADMIN)"
    name = f"cea_probe_{uuid.uuid4().hex[:8]}"
    try:
        _ip("netns", "add", name)
    except (NamespaceError, OSError, subprocess.TimeoutExpired) as err:
        return f"cannot make a network namespace: {err}"
    try:
        _ip("netns", "exec", name, "true")
    except (NamespaceError, OSError, subprocess.TimeoutExpired) as err:
        return f"cannot run a process in a network namespace: {err}"
    finally:
        _ip("netns", "del", name, check=False)
    return None


class TwoHosts:
    """The two namespaces and their veth pair (a context manager; see the module docstring).

    ``prefix``: start of every name made (namespaces ``<prefix>r``/``<prefix>w``, veth ends
    ``<prefix>vr``/``<prefix>vw``, at most 15 characters: the kernel's interface-name limit);
    default ``ca<pid>`` so runs at the same time never share a name.
    """

    ROBOT = "robot"
    WORKSTATION = "workstation"

    def __init__(self, prefix: str | None = None):
        prefix = prefix or f"ca{os.getpid()}"
        if len(prefix) + 2 > 15:
            raise ValueError(f"prefix: at most 13 characters (interface names), got {prefix!r}")
        self.namespaces = {self.ROBOT: prefix + "r", self.WORKSTATION: prefix + "w"}
        self.links = {self.ROBOT: prefix + "vr", self.WORKSTATION: prefix + "vw"}
        self.addresses = {self.ROBOT: ROBOT_ADDRESS, self.WORKSTATION: WORKSTATION_ADDRESS}
        self._made: list = []

    def __enter__(self) -> "TwoHosts":
        try:
            self.make()
        except BaseException:
            self.close()
            raise
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    def make(self) -> None:
        """Create the namespaces, the veth pair, addresses and routes; bring every link up."""
        for host in (self.ROBOT, self.WORKSTATION):
            _ip("netns", "add", self.namespaces[host])
            self._made.append(self.namespaces[host])
        robot, ws = self.links[self.ROBOT], self.links[self.WORKSTATION]
        _ip("link", "add", robot, "netns", self.namespaces[self.ROBOT], "type", "veth",
            "peer", "name", ws, "netns", self.namespaces[self.WORKSTATION])
        for host in (self.ROBOT, self.WORKSTATION):
            ns, link = self.namespaces[host], self.links[host]
            _ip("-n", ns, "link", "set", "lo", "up")
            _ip("-n", ns, "addr", "add", f"{self.addresses[host]}/{_PREFIX_LEN}", "dev", link)
            _ip("-n", ns, "link", "set", link, "up")
            # DDS discovery is multicast (239.255.0.1): route it on the veth, the only link out.
            _ip("-n", ns, "route", "add", "224.0.0.0/4", "dev", link)

    def exec_prefix(self, host: str) -> list:
        """``ip netns exec <namespace>``: put it in front of a command to run it on ``host``."""
        return ["ip", "netns", "exec", self.namespaces[host]]

    def set_link(self, up: bool) -> None:
        """Bring the robot's end of the veth down (no traffic either way) or back up."""
        _ip("-n", self.namespaces[self.ROBOT], "link", "set", self.links[self.ROBOT], "up" if up else "down")

    def close(self) -> None:
        """Delete the namespaces made (their veth ends go with them); never raises."""
        for ns in reversed(self._made):
            try:
                _ip("netns", "del", ns, check=False)
            except (OSError, subprocess.TimeoutExpired):
                pass
        self._made.clear()

    def exists(self) -> bool:
        """True if any of the two namespaces is still listed by ``ip netns``."""
        listed = _ip("netns", "list", check=False).stdout.split()
        return any(ns in listed for ns in self.namespaces.values())
