"""Process set-up shared by the benchmarks that run ``sim`` against the G(q) responder."""

from __future__ import annotations

import contextlib
import sys
import tempfile
from pathlib import Path

from cea_arm_ros.processes import ProcessGroup, domain_id_from_environment, ros_environment


@contextlib.contextmanager
def bench_processes(name: str):
    """Yield (domain id, ProcessGroup) on $ROS_DOMAIN_ID if set, else on a free test domain
    (released at exit), the processes' logs in a new temporary folder ``<name>_*``."""
    domain, lock = domain_id_from_environment()
    try:
        log_dir = Path(tempfile.mkdtemp(prefix=name + "_"))
        with ProcessGroup(env=ros_environment(domain), log_dir=log_dir) as group:
            yield domain, group
    finally:
        if lock is not None:
            lock.close()


def start_responder(group: ProcessGroup):
    """Start ``python -m cea_arm_control.gravity_responder`` (effort = G(q)) in ``group``."""
    return group.start_command([sys.executable, "-m", "cea_arm_control.gravity_responder"], name="responder")


def last_diagnostics(sim, bench: str) -> str | None:
    """Print and return the last ``diagnostics:`` line of the sim process's log; if it wrote
    none, print that (prefixed ``bench``) with the log's tail and return None."""
    lines = [x for x in sim.log_text().splitlines() if "diagnostics:" in x]
    if not lines:
        print(f"{bench}: no diagnostics line; sim log:\n" + sim.log_text()[-2000:])
        return None
    print(lines[-1])
    return lines[-1]
