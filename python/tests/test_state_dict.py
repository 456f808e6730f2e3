"""taxel.export_state_dict writes safetensors that taxel reads as the same weights."""

import json
import os
import struct

import numpy as np
import pytest

import taxel


def read_safetensors(path):
    """An independent reader of the format: 8-byte header length, JSON header, raw data."""
    with open(path, "rb") as f:
        blob = f.read()
    (length,) = struct.unpack("<Q", blob[:8])
    header = json.loads(blob[8:8 + length])
    data = blob[8 + length:]
    dtypes = {"F32": "<f4", "F64": "<f8", "F16": "<f2", "I64": "<i8", "I32": "<i4", "U8": "u1", "BOOL": "?"}
    tensors = {}
    for name, entry in header.items():
        if name == "__metadata__":
            continue
        begin, end = entry["data_offsets"]
        tensors[name] = np.frombuffer(data[begin:end], dtype=dtypes[entry["dtype"]]).reshape(entry["shape"])
    return header, tensors, len(blob) - 8 - length


def test_round_trip_gives_the_same_plan_results(source_dir, tmp_path):
    model = os.path.join(source_dir, "models", "sgcn_objects.pbtxt")
    _, original, _ = read_safetensors(os.path.join(source_dir, "models", "sgcn_objects.safetensors"))
    # As a PyTorch user would hand them over: float64 copies of some, in another order.
    state = {name: (t.astype(np.float64) if i % 2 else t) for i, (name, t) in enumerate(reversed(list(original.items())))}
    path = str(tmp_path / "exported.safetensors")
    taxel.export_state_dict(path, state, metadata={"source": "test"})

    header, read_back, data_bytes = read_safetensors(path)
    assert header["__metadata__"] == {"source": "test"}
    with open(path, "rb") as f:
        (length,) = struct.unpack("<Q", f.read(8))
    assert length % 8 == 0  # data starts aligned
    assert data_bytes == sum(t.nbytes for t in read_back.values())
    for name, t in state.items():
        assert np.array_equal(read_back[name], t)

    rng = np.random.default_rng(0)
    x = (rng.random((2, 39, 2, 250)) < 0.05).astype(np.float32)
    expected = taxel.compile(model).run(x).scores
    assert np.array_equal(taxel.compile(model, weights=path).run(x).scores, expected)
    assert os.listdir(tmp_path) == ["exported.safetensors"]  # no temporary file left


def test_values_safetensors_cannot_hold_are_refused(tmp_path):
    path = str(tmp_path / "bad.safetensors")
    with pytest.raises(ValueError, match="complex128 has no safetensors equivalent"):
        taxel.export_state_dict(path, {"w": np.zeros(3, np.complex128)})
    with pytest.raises(ValueError, match="non-empty string"):
        taxel.export_state_dict(path, {"": np.zeros(3, np.float32)})
    with pytest.raises(ValueError, match="expected a dict"):
        taxel.export_state_dict(path, [np.zeros(3)])
    assert not os.listdir(tmp_path)
