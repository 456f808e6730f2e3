"""Writes safetensors files from numpy arrays, in pure Python (no dependency beyond numpy)."""

import json
import os
import struct

import numpy as np

# numpy dtype -> safetensors dtype name
_DTYPES = {
    np.dtype(np.float64): "F64",
    np.dtype(np.float32): "F32",
    np.dtype(np.float16): "F16",
    np.dtype(np.int64): "I64",
    np.dtype(np.int32): "I32",
    np.dtype(np.int16): "I16",
    np.dtype(np.int8): "I8",
    np.dtype(np.uint64): "U64",
    np.dtype(np.uint32): "U32",
    np.dtype(np.uint16): "U16",
    np.dtype(np.uint8): "U8",
    np.dtype(np.bool_): "BOOL",
}


def export_state_dict(path, tensors, metadata=None):
    """Writes `tensors` (a dict name -> array) as a safetensors file that taxel reads as weights.

    Values may be numpy arrays or anything numpy.asarray takes (a CPU torch tensor too), so a
    PyTorch model saves with

        taxel.export_state_dict("model.safetensors",
                                {k: v.numpy() for k, v in model.state_dict().items()})

    `metadata` is an optional dict of strings stored in the header's __metadata__. The file is
    written to a temporary name and renamed, so a failed write leaves no partial file. Raises
    ValueError for names or values safetensors cannot hold.
    """
    if not isinstance(tensors, dict):
        raise ValueError("tensors: expected a dict of name -> array, found %s" % type(tensors).__name__)
    header = {}
    if metadata:
        if not all(isinstance(k, str) and isinstance(v, str) for k, v in metadata.items()):
            raise ValueError("metadata: expected a dict of str -> str")
        header["__metadata__"] = dict(metadata)
    blobs = []
    offset = 0
    for name, value in tensors.items():
        if not isinstance(name, str) or not name or name == "__metadata__":
            raise ValueError("tensor name %r: expected a non-empty string other than __metadata__" % (name,))
        array = np.asarray(value)
        native = np.dtype(array.dtype.kind + str(array.dtype.itemsize)) if array.dtype.kind in "biuf" else array.dtype
        if native not in _DTYPES:
            raise ValueError("tensor '%s': dtype %s has no safetensors equivalent (expected one of %s)"
                             % (name, array.dtype, ", ".join(sorted(str(d) for d in _DTYPES))))
        data = np.ascontiguousarray(array, dtype=native.newbyteorder("<")).tobytes()
        header[name] = {
            "dtype": _DTYPES[native],
            "shape": [int(d) for d in array.shape],
            "data_offsets": [offset, offset + len(data)],
        }
        blobs.append(data)
        offset += len(data)
    text = json.dumps(header, separators=(",", ":")).encode("utf-8")
    text += b" " * (-len(text) % 8)  # the data starts 8-byte aligned
    tmp = "%s.tmp.%d" % (path, os.getpid())
    try:
        with open(tmp, "wb") as f:
            f.write(struct.pack("<Q", len(text)))
            f.write(text)
            for data in blobs:
                f.write(data)
        os.replace(tmp, path)
    except BaseException:
        if os.path.exists(tmp):
            os.remove(tmp)
        raise
