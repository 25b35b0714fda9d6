"""The CPU kind a trial's numbers belong to: its model name and the widest vector instructions it offers.

The same code and seed give the same trajectory bit for bit only where numpy, torch and MKL take the same code
paths, and they choose those paths at run time from the CPU's instruction sets (and MKL by vendor). A model name
alone does not say which: two machines both reporting "AMD EPYC", one with AVX-512 (family 26) and one with AVX2
only, give different episodes from the first random draw's cosine on (seen 2026-12-21: the random policy's episode
22 differs, while the AVX-512 AMD machine equals the AVX-512 Intel one there). So every comparison "was this trial
made on this kind?" (the reproduction guard, the CI baseline, the figure bytes) keys on :func:`cpu_kind`.

Imports nothing of either wing: the runner records the kind, the analysis compares by it.
"""

from __future__ import annotations

import functools
import platform
from collections.abc import Mapping
from pathlib import Path
from typing import Any

SIMD_LEVELS = (("avx512f", "AVX-512"), ("avx2", "AVX2"))
"""The /proc/cpuinfo flag and the name of each vector level the numerical libraries dispatch on, widest first."""
LEGACY_KINDS = {
    "AMD EPYC": "AMD EPYC (AVX2)",
    "Intel(R) Xeon(R) Processor": "Intel(R) Xeon(R) Processor (AVX-512)",
    "Intel(R) Xeon(R) Processor @ 2.00GHz": "Intel(R) Xeon(R) Processor @ 2.00GHz (AVX-512)",
}
"""The kind of trials recorded before the kind was (model name only), for the machines this project ran on: the
Intel ones offered AVX-512 (their sessions' notes); the AMD one did not, since its random-policy episodes differ from
those of an AVX-512 AMD machine, which equal the Intel ones (above). Any other model name is of unknown kind."""


def _cpuinfo() -> str:
    try:
        return Path("/proc/cpuinfo").read_text()
    except OSError:
        return ""


def cpu_model() -> str:
    """The CPU's model name (/proc/cpuinfo), as the runtime tables show it."""
    for line in _cpuinfo().splitlines():
        if line.startswith("model name"):
            return line.split(":", 1)[1].strip()
    return platform.processor() or "unknown"


def simd_level(cpuinfo: str) -> str:
    """The widest of :data:`SIMD_LEVELS` whose flag the first CPU's ``flags`` line lists, else "no AVX2"."""
    flags = next((line.split(":", 1)[1].split() for line in cpuinfo.splitlines() if line.startswith("flags")), [])
    return next((name for flag, name in SIMD_LEVELS if flag in flags), "no AVX2")


@functools.cache
def cpu_kind() -> str:
    """This machine's kind: ``"<model name> (<vector level>)"``, e.g. ``"AMD EPYC (AVX-512)"``."""
    return f"{cpu_model()} ({simd_level(_cpuinfo())})"


def recorded_kind(meta: Mapping[str, Any]) -> str:
    """The kind a trial's ``meta.json`` records: its ``cpu_kind``, or for a trial from before it was recorded, the
    kind of its model name by :data:`LEGACY_KINDS` (``"<model name> (unknown)"`` for a name not there)."""
    kind = meta.get("cpu_kind")
    if isinstance(kind, str) and kind:
        return kind
    return LEGACY_KINDS.get(str(meta["cpu"]), f"{meta['cpu']} (unknown)")
