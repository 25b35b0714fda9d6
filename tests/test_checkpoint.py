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
