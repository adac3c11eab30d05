"""The repository as a whole: its LICENSE, what git ignores, and docs that stay inside it."""

from __future__ import annotations

import hashlib
import os
import re
import shutil
import subprocess
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[2]
# What runs, set-up and git create, not the repository's own files (a worktree's .git is a file).
NOT_OURS = {".git", ".venv", "build", "install", "log", "__pycache__", ".pytest_cache"}
TEXT_SUFFIXES = {".md", ".py", ".xml", ".yaml", ".yml", ".sh", ".txt", ".cfg", ".ini", ".toml", ""}
# A path outside the repository: the steering folders next to the checkout, absolute paths
# of this machine (system locations such as ~/.ros are documented defaults, not files of ours).
OUTSIDE = re.compile(r"/work/|(?<![\w-])shared/|(?<![\w.~])/(?:tmp|home|root)/")
MD_LINK = re.compile(r"\]\(([^)\s]+)\)")
# A document named in code or config (``doc/robot.md``, ``README.md``): a path token ending in .md
# (not a glob's tail such as ``src/*/README.md``).
MD_NAME = re.compile(r"(?<![\w./*-])([\w./-]*\w\.md)\b")
# sha256 of the Apache License 2.0 text as the ASF publishes it (LICENSE-2.0.txt).
APACHE_2_SHA256 = "cfc7749b96f63bd31c3c42b5c471bf756814053e847c10f3eb003417bc523d30"


def _candidate_files() -> list[Path]:
    """In a git checkout, the files git tracks or would track (what runs leave, such as the
    demo's folders in bags/, is ignored by .gitignore and is not the repository's); elsewhere
    every file outside the ``NOT_OURS`` folders."""
    if shutil.which("git") and (REPO / ".git").exists():
        listed = subprocess.run(["git", "ls-files", "-z", "--cached", "--others", "--exclude-standard"],
                                cwd=REPO, capture_output=True, check=True).stdout
        return [REPO / name for name in listed.decode().split("\0") if name]
    files = []
    for folder, dirs, names in os.walk(REPO):
        dirs[:] = [d for d in dirs if d not in NOT_OURS]
        files += [Path(folder) / name for name in names if name not in NOT_OURS]
    return files


def repository_text_files() -> list[Path]:
    """The repository's own text files (binaries and files deleted from a checkout left out)."""
    files = []
    for path in _candidate_files():
        if path.suffix in TEXT_SUFFIXES and path != Path(__file__).resolve() and path.is_file():
            try:
                path.read_text()
            except UnicodeDecodeError:
                continue
            files.append(path)
    return sorted(files)


def test_license_is_the_apache_2_text_the_manifests_declare():
    assert hashlib.sha256((REPO / "LICENSE").read_bytes()).hexdigest() == APACHE_2_SHA256, \
        "LICENSE is not the unmodified Apache License 2.0 text"
    for manifest in sorted(REPO.glob("src/*/package.xml")):
        assert "<license>Apache-2.0</license>" in manifest.read_text(), manifest
    for setup_py in sorted(REPO.glob("src/*/setup.py")):
        assert 'license="Apache-2.0"' in setup_py.read_text(), setup_py


def test_no_file_names_a_path_outside_the_repository():
    found = [f"{path.relative_to(REPO)}:{n}: {line.strip()}"
             for path in repository_text_files()
             for n, line in enumerate(path.read_text().splitlines(), 1) if OUTSIDE.search(line)]
    assert not found, "paths outside the repository:\n" + "\n".join(found)


def test_every_doc_link_resolves_inside_the_repository():
    bad = []
    for doc in (p for p in repository_text_files() if p.suffix == ".md"):
        for target in MD_LINK.findall(doc.read_text()):
            path = target.split("#")[0]
            if not path or re.match(r"[a-z]+://", path):
                continue
            resolved = (doc.parent / path).resolve()
            if not resolved.is_relative_to(REPO) or not resolved.exists():
                bad.append(f"{doc.relative_to(REPO)}: ({target})")
    assert not bad, "links that leave the repository or lead nowhere:\n" + "\n".join(bad)


def test_every_document_named_in_code_is_in_the_repository():
    """A ``.md`` named in a source, test or config file exists: at that path from the
    repository's root or the file's own folder, or in the file's package (whose code may
    name its ``doc/`` files by their name): no citation of a document a user of the
    repository does not have."""
    bad = []
    for path in repository_text_files():
        if path.suffix == ".md":
            continue
        package = next((p for p in path.parents if (p / "package.xml").exists()), REPO)
        for n, line in enumerate(path.read_text().splitlines(), 1):
            for name in MD_NAME.findall(line):
                in_package = package != REPO and any(package.rglob(name))
                if not (in_package or (REPO / name).exists() or (path.parent / name).exists()):
                    bad.append(f"{path.relative_to(REPO)}:{n}: {name}")
    assert not bad, "documents named but not in the repository:\n" + "\n".join(bad)


# What the runs write by default: the recorder (bags/<UTC time>.mcap), the demo
# (bags/demo_<stamp>.mcap and its folder bags/demo_<stamp>/), `bag plot` (<bag>_plots/),
# `bag export` (<bag>_csv/), `bag recover` (<bag>.recovered.mcap), `reproduce` (reproduce_out/).
RUN_OUTPUTS = [
    "bags/20260101_120000.mcap",
    "bags/demo_20260101_120000.mcap",
    "bags/demo_20260101_120000/plots/joint_positions.png",
    "bags/demo_20260101_120000/summary.json",
    "bags/sample_demo_plots/joint_positions.png",
    "bags/sample_demo_csv/joint_states.csv",
    "bags/sample_demo.recovered.mcap",
    "elsewhere/run_plots/joint_positions.png",
    "elsewhere/run_csv/joint_states.csv",
    "elsewhere/run.recovered.mcap",
    "reproduce_out/fig_q13.png",
]
TRACKED = ["bags/README.md", "bags/sample_demo.mcap", "LICENSE", "README.md", "src/cea_arm_bag/package.xml"]


@pytest.mark.skipif(shutil.which("git") is None or not (REPO / ".git").exists(), reason="not a git checkout")
def test_gitignore_covers_run_outputs_and_keeps_the_samples():
    def ignored(path: str) -> bool:
        return subprocess.run(["git", "check-ignore", "--no-index", "-q", path], cwd=REPO).returncode == 0

    assert [p for p in RUN_OUTPUTS if not ignored(p)] == []
    assert [p for p in TRACKED if ignored(p)] == []
