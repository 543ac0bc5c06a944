"""What produced a result: tracksim's commit and the versions of the interpreter, the numerical libraries and the
platform. Every results JSON tracksim writes records :func:`provenance` (``meta.json`` of a run, a sweep's records,
``field_check.json``, the ``validate`` and ``reproduce`` JSON, the bench tools' JSON), so a result that does not
reproduce can be traced to what changed.

MuJoCo's contact solver and numpy's reductions are deterministic for one build, not across builds: a patch release
of mujoco moves a field-check value by about 1e-3 relative. The versions recorded here are what a bit-for-bit rerun
must match (``requirements.lock`` pins them; ``make`` installs it).
"""

from __future__ import annotations

import platform
import subprocess
from collections.abc import Mapping
from functools import cache
from pathlib import Path as FsPath
from typing import Any

__all__ = ["PACKAGES", "git_hash", "provenance", "version_differences", "versions"]

#: The distributions whose versions are recorded (those that can change a number, and tracksim itself).
PACKAGES = ("tracksim", "numpy", "scipy", "mujoco", "dm-control", "filterpy", "scoringrules", "rerun-sdk",
            "matplotlib")


@cache
def git_hash() -> str | None:
    """The checkout's commit, ``-dirty`` with uncommitted changes to tracked files; None outside git."""
    repo = FsPath(__file__).resolve().parents[2]
    try:
        out = subprocess.run(["git", "-C", str(repo), "rev-parse", "HEAD"], capture_output=True, text=True,
                             timeout=5, check=False)
        if out.returncode != 0:
            return None
        dirty = subprocess.run(["git", "-C", str(repo), "status", "--porcelain", "--untracked-files=no"],
                               capture_output=True, text=True, timeout=5, check=False)
    except (OSError, subprocess.SubprocessError):
        return None
    return out.stdout.strip() + ("-dirty" if dirty.returncode == 0 and dirty.stdout.strip() else "")


def versions() -> dict[str, str]:
    """``python`` and each installed distribution of :data:`PACKAGES` → its version."""
    from importlib import metadata

    found = {"python": platform.python_version()}
    for package in PACKAGES:
        try:
            found[package] = metadata.version(package)
        except metadata.PackageNotFoundError:
            continue
    return found


def provenance() -> dict[str, Any]:
    """``{"git": commit or None, "versions": versions(), "platform": platform.platform()}``."""
    return {"git": git_hash(), "versions": versions(), "platform": platform.platform()}


def version_differences(recorded: Mapping[str, Any] | None, running: Mapping[str, Any] | None = None) -> list[str]:
    """``"name recorded → running"`` for each version that differs between a recorded :func:`provenance` and the
    running one (default: this process's). Not compared: tracksim's own version and commit (they change with every
    edit) and the platform string (it names the kernel release, which changes no number). Empty when nothing
    differs or nothing was recorded; ``["no versions recorded"]`` for a record without them."""
    if not recorded:
        return []
    if not recorded.get("versions"):
        return ["no versions recorded"]
    running = provenance() if running is None else running
    old, new = dict(recorded.get("versions") or {}), dict(running.get("versions") or {})
    return [f"{name} {old.get(name, 'absent')} → {new.get(name, 'absent')}"
            for name in sorted(set(old) | set(new)) if name != "tracksim" and old.get(name) != new.get(name)]
