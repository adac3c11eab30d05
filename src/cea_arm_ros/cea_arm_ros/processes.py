"""Start the project's nodes as separate processes, exactly as ``ros2 run`` finds them.

``ros2 run PKG EXE`` looks the package prefix up in the ament index and runs
``<prefix>/lib/PKG/EXE``; ``resolve_executable`` does the same. ``ProcessGroup`` owns
every process it starts and ends them all (SIGINT, then SIGTERM, then SIGKILL) when it
closes, so nothing is left running even when the caller fails.
Used by the demo and by the tests; no rclpy import here.
"""

from __future__ import annotations

import fcntl
import os
import signal
import subprocess
import tempfile
import time
from dataclasses import dataclass, field
from pathlib import Path


DOMAIN_RANGE = range(20, 100)
_LOCK_DIR = Path(tempfile.gettempdir()) / "cea_arm_domains"


def acquire_domain_id():
    """Lock and return (domain_id, lock_file) for the free id in DOMAIN_RANGE used least recently.

    The id stays reserved (an exclusive file lock) until ``lock_file`` is closed, so tests
    and demos running at the same time on this machine never share a domain. The least
    recently used one (its lock file's modification time, set when taken) is taken, so a
    domain is not reused while the participants of its last user may still be in the graph
    (a killed process's stays there until its DDS lease expires, 20 s by default).
    """
    _LOCK_DIR.mkdir(exist_ok=True)

    def last_used(did: int) -> int:
        try:
            return (_LOCK_DIR / f"{did}.lock").stat().st_mtime_ns
        except FileNotFoundError:
            return 0

    for did in sorted(DOMAIN_RANGE, key=last_used):
        fh = open(_LOCK_DIR / f"{did}.lock", "a")
        try:
            fcntl.flock(fh, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            fh.close()
            continue
        now = time.time_ns()  # exact (a file system's own time stamps are coarser than 1 ms)
        os.utime(fh.fileno(), ns=(now, now))
        return did, fh
    raise RuntimeError(f"no free ROS_DOMAIN_ID in {DOMAIN_RANGE}")


def domain_id_from_environment():
    """(domain_id, lock_file or None): the caller's ``ROS_DOMAIN_ID`` if set and not empty,
    else a free one reserved by ``acquire_domain_id`` (close the lock file to release it)."""
    value = os.environ.get("ROS_DOMAIN_ID", "").strip()
    if value:
        return int(value), None
    return acquire_domain_id()


class ExecutableNotFound(RuntimeError):
    """The package is not in the ament index, or it has no such executable."""


def resolve_executable(package: str, executable: str) -> Path:
    """``<prefix of package>/lib/<package>/<executable>``, as ``ros2 run`` resolves it."""
    from ament_index_python.packages import PackageNotFoundError, get_package_prefix

    try:
        prefix = Path(get_package_prefix(package))
    except (PackageNotFoundError, OSError) as err:
        raise ExecutableNotFound(f"package '{package}' is not in the ament index ({err})") from err
    path = prefix / "lib" / package / executable
    if not (path.is_file() and os.access(path, os.X_OK)):
        raise ExecutableNotFound(f"package '{package}' has no executable '{executable}' (looked for {path})")
    return path


#: ``ROS_AUTOMATIC_DISCOVERY_RANGE`` values ``ros_environment`` sets: LOCALHOST (this machine
#: only, the rule everywhere) or SUBNET (the attached networks: two hosts, doc/two_hosts.md).
DISCOVERY_RANGES = ("LOCALHOST", "SUBNET")


def ros_environment(domain_id: int | None = None, base: dict | None = None, *,
                    discovery_range: str = "LOCALHOST") -> dict:
    """A copy of ``base`` (default os.environ) with discovery kept on this machine.

    Sets ``ROS_AUTOMATIC_DISCOVERY_RANGE`` (``discovery_range``, LOCALHOST unless a split
    stack needs SUBNET), ``ROS_DOMAIN_ID`` when given, and unbuffered Python output so logs
    arrive in order: ``PYTHONUNBUFFERED`` also makes CPython set C's stdout and stderr
    unbuffered at start-up, so rcutils' console lines (stderr, or stdout with
    ``RCUTILS_LOGGING_USE_STDOUT=1``) are in the log file as soon as logged, and a node killed
    with SIGKILL loses none.
    """
    if discovery_range not in DISCOVERY_RANGES:
        raise ValueError(f"discovery_range: one of {', '.join(DISCOVERY_RANGES)}, got {discovery_range!r}")
    env = dict(os.environ if base is None else base)
    env["ROS_AUTOMATIC_DISCOVERY_RANGE"] = discovery_range
    if domain_id is not None:
        if not 0 <= int(domain_id) <= 232:
            raise ValueError(f"domain_id: must be in 0..232, got {domain_id}")
        env["ROS_DOMAIN_ID"] = str(int(domain_id))
    env["PYTHONUNBUFFERED"] = "1"
    use_discovery_profile(env)
    return env


#: The environment variables Fast DDS reads its XML profile file from (2.x; 3.x).
PROFILE_VARIABLES = ("FASTRTPS_DEFAULT_PROFILES_FILE", "FASTDDS_DEFAULT_PROFILES_FILE")


def discovery_profile() -> Path | None:
    """The installed Fast DDS profile of the stack's processes (share/cea_arm_ros/config/
    fastdds_profile.xml: a participant re-announced every 0.25 s), None if not installed."""
    from ament_index_python.packages import PackageNotFoundError, get_package_share_directory

    try:
        path = Path(get_package_share_directory("cea_arm_ros")) / "config" / "fastdds_profile.xml"
    except PackageNotFoundError:
        return None
    return path if path.is_file() else None


def use_discovery_profile(env) -> None:
    """Point ``env`` (a dict, or ``os.environ`` before the process's first participant) at
    ``discovery_profile()`` unless it already names a Fast DDS profile file of the user's."""
    if any(env.get(name) for name in PROFILE_VARIABLES):
        return
    path = discovery_profile()
    if path is not None:
        env["FASTRTPS_DEFAULT_PROFILES_FILE"] = str(path)


@dataclass
class NodeProcess:
    """One started process: its name, Popen handle and log file path."""

    name: str
    popen: subprocess.Popen
    log_path: Path | None

    @property
    def running(self) -> bool:
        return self.popen.poll() is None

    def log_text(self) -> str:
        """Everything the process wrote to stdout/stderr so far ('' without a log file)."""
        if self.log_path is None or not self.log_path.exists():
            return ""
        return self.log_path.read_text(errors="replace")


@dataclass
class ProcessGroup:
    """Processes started together and ended together (a context manager).

    ``env``: environment for every process (see ``ros_environment``).
    ``log_dir``: where each process's combined output goes (``<name>.log``); None
    inherits the caller's stdout/stderr.
    """

    env: dict
    log_dir: Path | None = None
    processes: list = field(default_factory=list)

    def start(self, package: str, executable: str, args=(), *, name: str | None = None) -> NodeProcess:
        """Start ``ros2 run package executable *args`` and return its handle."""
        path = resolve_executable(package, executable)
        return self.start_command([str(path), *map(str, args)], name=name or executable)

    def start_command(self, command, *, name: str) -> NodeProcess:
        """Start any command in its own process group (so its children end with it)."""
        log_path = None
        out = None
        if self.log_dir is not None:
            self.log_dir.mkdir(parents=True, exist_ok=True)
            log_path = Path(self.log_dir) / f"{name}.log"
            out = open(log_path, "ab")
        try:
            popen = subprocess.Popen(
                list(command), env=self.env, stdin=subprocess.DEVNULL, stdout=out,
                stderr=subprocess.STDOUT if out is not None else None, start_new_session=True,
            )
        finally:
            if out is not None:
                out.close()
        proc = NodeProcess(name=name, popen=popen, log_path=log_path)
        self.processes.append(proc)
        return proc

    @staticmethod
    def stop(proc: NodeProcess, timeout: float = 5.0) -> int | None:
        """End one process: SIGINT, then SIGTERM, then SIGKILL, each given ``timeout`` s."""
        for sig in (signal.SIGINT, signal.SIGTERM, signal.SIGKILL):
            if proc.popen.poll() is not None:
                break
            try:
                os.killpg(proc.popen.pid, sig)
            except ProcessLookupError:
                break
            try:
                proc.popen.wait(timeout=timeout)
            except subprocess.TimeoutExpired:
                continue
        try:
            # Children left in the process group (if any) go too.
            os.killpg(proc.popen.pid, signal.SIGKILL)
        except (ProcessLookupError, PermissionError):
            pass
        return proc.popen.poll()

    def close(self, timeout: float = 5.0) -> None:
        """End every process, newest first."""
        for proc in reversed(self.processes):
            self.stop(proc, timeout)

    def __enter__(self) -> "ProcessGroup":
        return self

    def __exit__(self, *exc) -> None:
        self.close()


def wait_for(predicate, timeout: float, interval: float = 0.02, spin=None) -> bool:
    """Poll ``predicate()`` (calling ``spin()`` between polls if given) until true or timeout [s]."""
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if predicate():
            return True
        if spin is not None:
            spin()
        else:
            time.sleep(interval)
    return bool(predicate())
