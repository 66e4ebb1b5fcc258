"""Where a generated artefact came from: code version, machine, time, and a stable hash.

Label sets and models record these in their manifests (``data/`` of the repository), so that a
reader can tell what made them and a later run can tell whether it may continue them.
"""

from __future__ import annotations

import hashlib
import json
import os
import platform
import subprocess
from datetime import datetime, timezone
from pathlib import Path

from ._version import __version__

_PACKAGE = Path(__file__).resolve().parent
CACHE_ENV = "ADMPCC_CACHE"
"""Environment variable naming the folder of every cache of admpcc (downloaded tracks, compiled
MPCC libraries, driving lines); default ``${XDG_CACHE_HOME:-~/.cache}/admpcc``."""


def cache_folder(kind: str) -> Path:
    """The cache folder of one ``kind`` of artefact (it need not exist yet)."""
    root = os.environ.get(CACHE_ENV)
    if root:
        return Path(root).expanduser() / kind
    xdg = os.environ.get("XDG_CACHE_HOME")
    return (Path(xdg).expanduser() if xdg else Path.home() / ".cache") / "admpcc" / kind


def code_version() -> str:
    """``admpcc VERSION`` and, from a git checkout, its commit (``+dirty`` with local changes)."""
    try:
        root = _PACKAGE.parents[1]
        commit = subprocess.run(["git", "-C", str(root), "rev-parse", "--short=12", "HEAD"],
                                capture_output=True, text=True, timeout=5)
        if commit.returncode != 0:
            return f"admpcc {__version__}"
        dirty = subprocess.run(["git", "-C", str(root), "status", "--porcelain", "--untracked-files=no"],
                               capture_output=True, text=True, timeout=5).stdout.strip()
        return f"admpcc {__version__} ({commit.stdout.strip()}{'+dirty' if dirty else ''})"
    except (OSError, subprocess.SubprocessError):
        return f"admpcc {__version__}"


def machine() -> dict:
    """The machine in a few facts: host, processor model, cores, OS and Python."""
    model = platform.processor() or platform.machine()
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                model = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    return {"host": platform.node(), "cpu": model, "cores": os.cpu_count(),
            "os": f"{platform.system()} {platform.release()}", "python": platform.python_version()}


def now() -> str:
    """The current UTC time, ISO 8601 to the second."""
    return datetime.now(timezone.utc).isoformat(timespec="seconds")


def stable_hash(obj) -> str:
    """SHA-256 (hex, 16 digits) of ``obj`` as canonical JSON (sorted keys, floats by repr)."""
    text = json.dumps(obj, sort_keys=True, separators=(",", ":"), default=_plain)
    return hashlib.sha256(text.encode()).hexdigest()[:16]


def _plain(value):
    if hasattr(value, "tolist"):
        return value.tolist()
    raise TypeError(f"cannot hash a {type(value).__name__}")


def write_json(path: Path, data: dict) -> None:
    """``data`` as indented JSON at ``path``, replacing it atomically (write, then rename)."""
    path = Path(path)
    part = path.with_name(f".{path.name}.{os.getpid()}.part")
    part.write_text(json.dumps(data, indent=2, default=_plain) + "\n")
    os.replace(part, path)
