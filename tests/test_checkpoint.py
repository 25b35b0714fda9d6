"""harness.run.checkpoint: a checkpoint holds tensors, arrays and plain values only; a crafted or garbled one is
refused with its path and runs nothing."""

import json
import os
import pickle

import pytest
from harness_helpers import (
    tiny_config,
)
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from harness.run.checkpoint import CheckpointError, load_checkpoint_file, save_checkpoint_file
from harness.run.group import run_trial


class _Payload:
    """Unpickling this runs a shell command (the attack of a crafted checkpoint)."""

    def __init__(self, marker):
        self.marker = marker

    def __reduce__(self):
        return os.system, (f"touch {self.marker}",)


def test_a_crafted_checkpoint_is_refused_and_runs_nothing(tmp_path):
    import torch

    marker = tmp_path / "pwned"
    for path, write in (
        (tmp_path / "raw.pt", lambda p: p.write_bytes(pickle.dumps(_Payload(marker)))),
        (tmp_path / "torch.pt", lambda p: torch.save({"agent": _Payload(marker)}, p)),
    ):
        write(path)
        with pytest.raises(CheckpointError, match="delete .* to restart this trial from scratch"):
            load_checkpoint_file(path)
    # a checkpoint with a valid header and hash whose payload still smuggles code: the unpickler refuses it
    import hashlib
    import io

    buffer = io.BytesIO()
    torch.save({"agent": _Payload(marker)}, buffer)
    data = buffer.getvalue()
    header = json.dumps({"format": "cd-maddpg-checkpoint/1", "size": len(data), "sha256": hashlib.sha256(data).hexdigest()})
    (tmp_path / "signed.pt").write_bytes(header.encode() + b"\n" + data)
    with pytest.raises(CheckpointError, match="more than tensors and plain data"):
        load_checkpoint_file(tmp_path / "signed.pt")
    assert not marker.exists()


@pytest.fixture(scope="module")
def checkpoint_bytes(tmp_path_factory):
    folder = tmp_path_factory.mktemp("ckpt")
    config = tiny_config("train.episodes=4", "train.checkpoint_every=2")
    import harness.run.trial as trial

    captured = {}
    real = trial.save_checkpoint_file

    def keep(path, payload):
        real(path, payload)
        captured.setdefault("bytes", path.read_bytes())

    trial.save_checkpoint_file = keep
    try:
        run_trial("cd_maddpg", 0, config, folder / "t")
    finally:
        trial.save_checkpoint_file = real
    return captured["bytes"]


@settings(max_examples=40, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(data=st.data())
def test_every_garbled_checkpoint_is_refused_with_its_path(tmp_path, checkpoint_bytes, data):
    garbled = bytearray(checkpoint_bytes)
    start = data.draw(st.integers(0, len(garbled) - 1))
    for offset in range(start, min(start + 64, len(garbled))):
        garbled[offset] = data.draw(st.integers(0, 255))
    cut = data.draw(st.sampled_from([None, len(garbled) // 2, 10]))
    if bytes(garbled) == checkpoint_bytes and cut is None:
        return  # the draw changed nothing
    path = tmp_path / "checkpoint.pt"
    path.write_bytes(bytes(garbled[:cut] if cut else garbled))
    with pytest.raises(CheckpointError, match=str(path)):
        load_checkpoint_file(path)


def test_checkpoints_round_trip_numpy_arrays_numbers_and_tensors(tmp_path):
    import numpy as np
    import torch

    payload = {"a": np.arange(5, dtype=np.int64), "b": [np.float64(1.5), (True, None)], "t": torch.ones(2), "big": 2**100}
    save_checkpoint_file(tmp_path / "c.pt", payload)
    back = load_checkpoint_file(tmp_path / "c.pt")
    assert isinstance(back["a"], np.ndarray) and back["a"].tolist() == [0, 1, 2, 3, 4] and back["b"] == [1.5, (True, None)]
    assert torch.equal(back["t"], torch.ones(2)) and back["big"] == 2**100


def _with_header(path, data: bytes) -> None:
    import hashlib

    from harness.run.checkpoint import FORMAT

    header = json.dumps({"format": FORMAT, "size": len(data), "sha256": hashlib.sha256(data).hexdigest()}).encode()
    path.write_bytes(header + b"\n" + data)


def test_a_small_checkpoint_of_shared_references_nested_deep_is_refused_at_once(tmp_path, monkeypatch):
    """Round-3 attack 6: 1.8 kB with a valid header, a list of shared references nested 60 deep, passed the
    weights-only load and expanded exponentially (3.2 GB at 60 s). Now the expansion stops at its node budget (here
    lowered from 5 million to 200,000, so the test takes a second)."""
    import io
    import time

    import torch

    from harness.run import checkpoint

    monkeypatch.setattr(checkpoint, "MAX_NODES", 200_000)
    nested: list = []
    for _ in range(60):
        nested = [nested, nested]
    buffer = io.BytesIO()
    torch.save({"agent": nested}, buffer)
    _with_header(tmp_path / "checkpoint.pt", buffer.getvalue())
    started = time.perf_counter()
    with pytest.raises(CheckpointError, match="nested deeper|more than"):
        load_checkpoint_file(tmp_path / "checkpoint.pt")
    assert time.perf_counter() - started < 30  # refused, not expanded (it took minutes and gigabytes before)


def test_a_checkpoint_whose_entries_are_compressed_or_too_large_is_refused_unread(tmp_path):
    """Round-3 attack 7: a 1.9 MB file whose zip entries were deflated inflated to 2.36 GB. torch writes entries
    stored: a compressed entry is refused before anything is loaded, and so is a file over the cap."""
    import io
    import zipfile

    import torch

    from harness.run.checkpoint import to_plain

    buffer = io.BytesIO()
    torch.save(to_plain({"x": torch.zeros(100_000)}), buffer)
    squeezed = io.BytesIO()
    with zipfile.ZipFile(io.BytesIO(buffer.getvalue())) as source, zipfile.ZipFile(squeezed, "w", zipfile.ZIP_DEFLATED) as out:
        for entry in source.infolist():
            out.writestr(entry.filename, source.read(entry))
    _with_header(tmp_path / "deflated.pt", squeezed.getvalue())
    with pytest.raises(CheckpointError, match="compressed entries"):
        load_checkpoint_file(tmp_path / "deflated.pt")
    save_checkpoint_file(tmp_path / "big.pt", {"x": torch.zeros(100_000)})
    with pytest.raises(CheckpointError, match="larger than|over"):
        load_checkpoint_file(tmp_path / "big.pt", max_bytes=100_000)
    assert load_checkpoint_file(tmp_path / "big.pt", max_bytes=1_000_000)["x"].shape == (100_000,)
