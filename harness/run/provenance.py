"""Provenance of a trial: the code's commit, the package versions, the time (its CPU: :mod:`harness.cpukind`)."""

from __future__ import annotations

import datetime as dt
import functools
import importlib.metadata
import subprocess
from pathlib import Path

DEPENDENCIES = ("numpy", "torch", "pybullet", "gymnasium", "pettingzoo", "pandas", "joblib", "scipy")


REPOSITORY = Path(__file__).resolve().parents[2]


@functools.cache
def code_commit() -> str:
    """HEAD of the checkout the code runs from, with '-dirty' when its code or configs differ from HEAD.

    Read once per process, when its first trial starts: a long-lived worker that outlives a commit keeps running
    the code it loaded, so later trials of that process report the commit of that code, not of the new HEAD.
    """

    def git(*args: str) -> str:
        command = ["git", "--no-optional-locks", *args]  # never takes .git/index.lock: a killed trial leaves no lock behind
        return subprocess.run(command, capture_output=True, text=True, cwd=REPOSITORY, timeout=10).stdout.strip()

    try:
        commit = git("rev-parse", "HEAD") or "unknown"
        code = ("envs", "algorithms", "harness", "configs", "pyproject.toml")
        return commit + ("-dirty" if git("status", "--porcelain", "--untracked-files=no", "--", *code) else "")
    except (OSError, subprocess.SubprocessError):
        return "unknown"


def versions() -> dict[str, str]:
    """Installed versions of the packages a trial's numbers depend on."""
    return {name: importlib.metadata.version(name) for name in DEPENDENCIES}


def now() -> str:
    """UTC, to the second."""
    return dt.datetime.now(dt.UTC).isoformat(timespec="seconds")
