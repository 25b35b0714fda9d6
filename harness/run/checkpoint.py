"""Checkpoints that can neither run code nor resume damaged: tensors and plain data only, with a content hash.

A checkpoint file is one JSON header line - format, size and SHA-256 of the payload - then the payload, a
``torch.save`` of tensors, numbers, strings, lists and dicts (numpy arrays travel as tensors, marked so that
they come back as arrays). Loading checks the size and hash first and then unpickles with
``torch.load(weights_only=True)``, which refuses anything but tensors and plain data: a crafted or garbled file
is refused with its path and what to do, and nothing in it runs.
"""

from __future__ import annotations

import hashlib
import io
import json
from pathlib import Path
from typing import Any

import numpy as np
import torch

from ..store import atomic_write_bytes

FORMAT = "cd-maddpg-checkpoint/1"
ARRAY = "__ndarray__"


class CheckpointError(ValueError):
    """A checkpoint that is damaged, of another format, or holds what a checkpoint may not."""


def to_plain(value: Any) -> Any:
    """``value`` with numpy arrays as marked tensors and numpy scalars as Python numbers (what weights_only loads)."""
    if isinstance(value, np.ndarray):
        return {ARRAY: torch.from_numpy(np.ascontiguousarray(value))}
    if isinstance(value, np.generic):
        return value.item()
    if isinstance(value, dict):
        return {key: to_plain(item) for key, item in value.items()}
    if isinstance(value, (list, tuple)):
        return type(value)(to_plain(item) for item in value)
    return value


def from_plain(value: Any) -> Any:
    """The inverse of :func:`to_plain`."""
    if isinstance(value, dict):
        if set(value) == {ARRAY}:
            return value[ARRAY].numpy()
        return {key: from_plain(item) for key, item in value.items()}
    if isinstance(value, (list, tuple)):
        return type(value)(from_plain(item) for item in value)
    return value


def save_checkpoint_file(path: Path, payload: dict[str, Any]) -> None:
    """Writes ``payload`` atomically as a self-verifying checkpoint."""
    buffer = io.BytesIO()
    torch.save(to_plain(payload), buffer)
    data = buffer.getvalue()
    header = json.dumps({"format": FORMAT, "size": len(data), "sha256": hashlib.sha256(data).hexdigest()}).encode()
    atomic_write_bytes(path, header + b"\n" + data)


def load_checkpoint_file(path: Path) -> dict[str, Any]:
    """The payload of a checkpoint written by :func:`save_checkpoint_file`; raises :class:`CheckpointError` naming the
    file and the remedy when it is damaged, truncated, of another format, or holds anything but tensors and data."""
    remedy = f"delete {path} to restart this trial from scratch"
    raw = Path(path).read_bytes()
    head, _, data = raw.partition(b"\n")
    try:
        header = json.loads(head)
        valid = isinstance(header, dict) and header.get("format") == FORMAT
    except (UnicodeDecodeError, json.JSONDecodeError):
        valid = False
    if not valid:
        raise CheckpointError(f"{path} is not a checkpoint of this harness (no valid header): {remedy}")
    if len(data) != header.get("size") or hashlib.sha256(data).hexdigest() != header.get("sha256"):
        raise CheckpointError(f"{path} is damaged (its size or SHA-256 differs from its header): {remedy}")
    try:
        payload = torch.load(io.BytesIO(data), weights_only=True)
    except Exception as error:  # noqa: BLE001 - whatever the unpickler refuses, the file is refused
        raise CheckpointError(f"{path} holds more than tensors and plain data ({type(error).__name__}): {remedy}") from None
    return from_plain(payload)
