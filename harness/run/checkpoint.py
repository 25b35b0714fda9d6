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
import zipfile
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


MAX_DEPTH = 64
MAX_NODES = 5_000_000
"""How deep and how many containers and values a checkpoint may hold once loaded (a 20,000-episode trial's holds
about half a million): a small file of shared references nested 60 deep, which expands exponentially, is refused in
milliseconds."""


def from_plain(value: Any, depth: int = 0, budget: list[int] | None = None) -> Any:
    """The inverse of :func:`to_plain`; a :class:`CheckpointError` past :data:`MAX_DEPTH` or :data:`MAX_NODES`."""
    budget = [MAX_NODES] if budget is None else budget  # read at call time (a test lowers it)
    budget[0] -= 1
    if budget[0] < 0 or depth > MAX_DEPTH:
        raise CheckpointError(f"nested deeper than {MAX_DEPTH} or more than {MAX_NODES:,} values: not a checkpoint")
    if isinstance(value, dict):
        if set(value) == {ARRAY}:
            return value[ARRAY].numpy()
        return {key: from_plain(item, depth + 1, budget) for key, item in value.items()}
    if isinstance(value, (list, tuple)):
        return type(value)(from_plain(item, depth + 1, budget) for item in value)
    return value


OUTSIDE_CAP_BYTES = 4 * 1024**3
"""The largest checkpoint an outside learner's trial may load (its replay is its own business: a fixed cap)."""


def size_cap(config: Any, outside: bool) -> int:
    """The largest checkpoint a trial of ``config`` (a RunConfig) can write, with room to spare: a 512-byte replay row
    per ``learner.buffer_size`` (the cast stores about 200 bytes a row: states, action, reward, priorities), 256 MiB
    for networks, optimizers, the forward model and the rows so far; :data:`OUTSIDE_CAP_BYTES` for an outside learner."""
    return OUTSIDE_CAP_BYTES if outside else config.learner.buffer_size * 512 + 256 * 1024**2


def save_checkpoint_file(path: Path, payload: dict[str, Any]) -> None:
    """Writes ``payload`` atomically as a self-verifying checkpoint."""
    buffer = io.BytesIO()
    torch.save(to_plain(payload), buffer)
    data = buffer.getvalue()
    header = json.dumps({"format": FORMAT, "size": len(data), "sha256": hashlib.sha256(data).hexdigest()}).encode()
    atomic_write_bytes(path, header + b"\n" + data)


def load_checkpoint_file(path: Path, max_bytes: int = OUTSIDE_CAP_BYTES) -> dict[str, Any]:
    """The payload of a checkpoint written by :func:`save_checkpoint_file`; raises :class:`CheckpointError` naming the
    file and the remedy when it is damaged, truncated, of another format, larger than ``max_bytes`` (on disk or once
    its entries are unpacked: torch writes them stored, so a compressed entry is refused unread), or holds anything
    but tensors and data, nested too deep or too many (:data:`MAX_NODES`)."""
    from ..store import StoreError, read_bounded

    remedy = f"delete {path} to restart this trial from scratch"
    try:
        raw = read_bounded(Path(path), max_bytes)
    except StoreError as error:
        raise CheckpointError(f"{error} ({remedy})") from None
    if raw is None:
        raise FileNotFoundError(path)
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
        with zipfile.ZipFile(io.BytesIO(data)) as archive:
            entries = archive.infolist()
    except zipfile.BadZipFile:
        raise CheckpointError(f"{path} holds no torch archive: {remedy}") from None
    if any(e.compress_type != zipfile.ZIP_STORED for e in entries) or sum(e.file_size for e in entries) > max_bytes:
        raise CheckpointError(f"{path} unpacks past {max_bytes:,} bytes or holds compressed entries: {remedy}")
    try:
        payload = torch.load(io.BytesIO(data), weights_only=True)
    except Exception as error:  # noqa: BLE001 - whatever the unpickler refuses, the file is refused
        raise CheckpointError(f"{path} holds more than tensors and plain data ({type(error).__name__}): {remedy}") from None
    try:
        return from_plain(payload)
    except CheckpointError as error:
        raise CheckpointError(f"{path}: {error}: {remedy}") from None
