"""Which code produced a result: conplan's version, the git commit and a hash of the sources.

The source hash is what decides whether a stored result still holds (a resumed batch runs again the
episodes of other code): it changes with every edit of the packages' Python files, committed or not,
and not with commits that touch only docs, tests or run scripts, which the git commit would.
"""

from __future__ import annotations

import functools
import hashlib
import subprocess
from importlib import metadata
from pathlib import Path

PACKAGES = ("sumo_scenarios", "bridge", "planner", "eval")
"""The packages whose Python sources the code hash covers (checkpoints and scenario files have their own)."""

ROOT = Path(__file__).resolve().parent.parent


def conplan_version() -> str:
    """The installed conplan's version (empty when it is not installed)."""
    try:
        return metadata.version("conplan")
    except metadata.PackageNotFoundError:
        return ""


def git_commit() -> str:
    """The commit checked out where conplan's sources lie (empty outside a git checkout)."""
    try:
        return subprocess.run(["git", "rev-parse", "HEAD"], cwd=ROOT, capture_output=True, text=True,
                              timeout=10).stdout.strip()
    except (OSError, subprocess.SubprocessError):
        return ""


@functools.cache
def code_sha256(root: Path = ROOT) -> str:
    """SHA-256 over the relative paths and bytes of every ``*.py`` file of ``PACKAGES`` under ``root``."""
    digest = hashlib.sha256()
    for package in PACKAGES:
        for path in sorted((root / package).rglob("*.py")):
            digest.update(path.relative_to(root).as_posix().encode() + b"\0" + path.read_bytes() + b"\0")
    return digest.hexdigest()


def project_versions() -> dict[str, str]:
    """conplan's version, the git commit and the source hash, as stored beside each episode row."""
    return {"conplan_version": conplan_version(), "git_hash": git_commit(), "code_sha256": code_sha256()}


CODE_KEYS = ("conplan_version", "code_sha256")
"""The entries of ``project_versions`` that must match for a stored result to stand for this code."""
