"""What a trial trained with ``learner.update = "compiled"`` needs of its machine, and what its bits depend on.

``torch.compile``'s CPU backend writes C++ and builds it with the system compiler, then loads the shared objects
it built from a cache. So a compiled trial (1) refuses to start, in one line, where no C++ compiler is found
(never a silent fallback to the eager path: the path is part of the trial's identity); (2) keeps that cache in a
private folder of the project's ``build/`` (mode 0700, owned by the user, not a link), never the shared system
temporary folder, where another user could plant a shared object for it to load; (3) records in its meta.json
what its bits depend on (torch, the compiler and its version, the thread count, the CPU kind).
"""

from __future__ import annotations

import dataclasses
import os
import shutil
import stat
import subprocess
from pathlib import Path
from typing import Any

from ..config import RunConfig
from ..cpukind import cpu_kind
from .provenance import REPOSITORY

CACHE_DIR = REPOSITORY / "build" / "compile-cache"


def compiler() -> str | None:
    """The C++ compiler inductor builds with (``$CXX``, else g++), as a path; None where there is none."""
    return shutil.which(os.environ.get("CXX", "g++"))


def private_cache(folder: Path = CACHE_DIR) -> Path:
    """``folder``, created with mode 0700 if missing; a ValueError where it is a link, not a folder, not the user's
    or open to others (its shared objects are loaded and run)."""
    folder.parent.mkdir(parents=True, exist_ok=True)
    try:
        folder.mkdir(mode=0o700)
    except FileExistsError:
        pass
    info = os.lstat(folder)
    if stat.S_ISLNK(info.st_mode) or not stat.S_ISDIR(info.st_mode):
        raise ValueError(f"{folder}: the compile cache must be a real folder, not a link or a file; remove it")
    if info.st_uid != os.getuid() or info.st_mode & 0o077:
        raise ValueError(f"{folder}: the compile cache must be yours and private (chmod 700 {folder})")
    return folder


def prepare(config: RunConfig, cache: Path | None = None) -> None:
    """Before a compiled trial builds its learner: a compiler must exist, and the cache is the private folder
    (``cache``, else :data:`CACHE_DIR`)."""
    if config.learner.update != "compiled":
        return
    if compiler() is None:
        raise ValueError(
            "learner.update = 'compiled' needs a C++ compiler for torch.compile's CPU backend and found none "
            f'({os.environ.get("CXX", "g++")}): install one (apt-get install g++) or set learner.update = "reference"'
        )
    os.environ["TORCHINDUCTOR_CACHE_DIR"] = str(private_cache(cache or CACHE_DIR))


def compiled_variant(config: RunConfig) -> RunConfig:
    """``config`` on the compiled path, stored under its name with ``-compiled`` appended (a run of its own: the
    path is part of a trial's identity), for comparing the two paths on the same configuration and seeds."""
    learner = dataclasses.replace(config.learner, update="compiled")
    return dataclasses.replace(config, profile=f"{config.profile}-compiled", learner=learner)


def provenance(config: RunConfig) -> dict[str, Any]:
    """What a compiled trial's bits depend on besides its configuration and seed (empty for the reference path)."""
    if config.learner.update != "compiled":
        return {}
    import torch

    path = compiler()
    version = subprocess.run([path, "--version"], capture_output=True, text=True, timeout=30).stdout.splitlines()[:1]
    return {
        "compiled": {
            "torch": torch.__version__,
            "compiler": Path(path).name,
            "compiler_version": version[0] if version else "unknown",
            "torch_threads": torch.get_num_threads(),
            "cpu_kind": cpu_kind(),
        }
    }
