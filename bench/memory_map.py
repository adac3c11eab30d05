"""What a process's resident memory is: its RSS split by what is mapped (``/proc/<pid>/smaps``).

Categories (``CATEGORIES``): the shared libraries of numba and LLVM, of numpy / scipy /
OpenBLAS, of rclpy / rmw / Fast DDS / the message packages, the rest of the libraries
(the interpreter, libc, libstdc++, ...), Fast DDS's shared-memory segments and ports, the
heap and anonymous memory (Python objects, arrays, numba's compiled code and type data,
the middleware's histories), and other files. A library's pages count in the RSS of every
process that maps them but are in memory once: the proportional set size (PSS) divides each
page among the processes sharing it, so the PSS of a set of processes adds up to what they
take from the machine.
"""

from __future__ import annotations

import collections
import re

#: (category, test on a mapping's path); the first that matches names the mapping.
CATEGORIES = (
    ("Fast DDS shared memory", lambda p: p.startswith("/dev/shm/")),
    ("numba + LLVM libraries", lambda p: "/llvmlite/" in p or "/numba/" in p),
    ("numpy, scipy, OpenBLAS libraries", lambda p: any(k in p for k in ("/numpy", "/scipy", "openblas"))),
    ("rclpy, rmw, Fast DDS, message libraries", lambda p: any(k in p for k in (
        "/ros", "rclpy", "rmw", "rcl", "fastdds", "fastrtps", "fastcdr", "rosidl", "_msgs", "/install/"))
        and ".so" in p),
    ("interpreter and other libraries", lambda p: ".so" in p),
    ("heap and anonymous", lambda p: p in ("", "[heap]", "[stack]") or p.startswith("[anon")),
)
MAPPING = re.compile(r"^[0-9a-f]+-[0-9a-f]+ \S+ \S+ \S+ \S+\s*(.*)$")


def breakdown(pid: int) -> tuple[dict, float, float]:
    """({category: resident MB}, RSS MB, PSS MB) of process ``pid``; raises OSError if it is gone."""
    rss: dict = collections.Counter()
    pss = 0.0
    category = None
    with open(f"/proc/{pid}/smaps") as smaps:
        for line in smaps:
            match = MAPPING.match(line)
            if match:
                path = match.group(1).strip()
                category = next((name for name, test in CATEGORIES if test(path)), "other files")
            elif line.startswith("Rss:"):
                rss[category] += int(line.split()[1]) / 1024
            elif line.startswith("Pss:"):
                pss += int(line.split()[1]) / 1024
    return dict(rss), sum(rss.values()), pss


def describe(categories: dict) -> str:
    """``"heap and anonymous 80, numba + LLVM libraries 69, ..."`` [MB], largest first."""
    return ", ".join(f"{name} {mb:.0f}" for name, mb in sorted(categories.items(), key=lambda kv: -kv[1])
                     if mb >= 0.5)
