#!/usr/bin/env python3
"""Writes the folder fuzz targets' seeds: fuzz/corpus/frames_folder/*.txt, small frames folders for
the static seed model (x [4, 3], joints [2], labels [2]), as the "==> path <==" container
fuzz/fuzz_folder.h reads; and, given a sweep folder, fuzz/corpus/run_folder/*.txt from it.

  fuzz/make_folder_seeds.py frames
  fuzz/make_folder_seeds.py run SWEEP_DIR    # e.g. from `taxel sweep` of fuzz/corpus/model/spiking_tiny.pbtxt
"""
import json
import os
import struct
import sys

HERE = os.path.dirname(os.path.abspath(__file__))


def safetensors(tensors, metadata=None):
    header, blobs, offset = {}, [], 0
    for name, (shape, values) in tensors.items():
        blob = struct.pack("<%df" % len(values), *values)
        header[name] = {"dtype": "F32", "shape": shape, "data_offsets": [offset, offset + len(blob)]}
        blobs.append(blob)
        offset += len(blob)
    if metadata:
        header["__metadata__"] = metadata
    text = json.dumps(header, separators=(",", ":")).encode()
    return struct.pack("<Q", len(text)) + text + b"".join(blobs)


def trial(frames, seed, label):
    values = [((seed * 7 + i * 3) % 11) / 5.0 - 1.0 for i in range(frames * 12)]
    joints = [((seed + i) % 5) / 4.0 for i in range(frames * 2)]
    labels = [float(v) for _ in range(frames) for v in label]
    return safetensors({"x": ([frames, 4, 3], values), "joints": ([frames, 2], joints),
                        "labels": ([frames, 2], labels)}, {"object": "o%d" % seed})


def container(files):
    out = b""
    for i, (path, body) in enumerate(files):
        out += ("" if i == 0 else "\n").encode() + ("==> %s <==\n" % path).encode() + body
    return out


def frames():
    manifest = json.dumps({"format": "taxel-frames/1", "simulated": True, "split": "trial",
                           "properties": ["a", "b"]}).encode()
    full = [("dataset.json", manifest)]
    for t, label in enumerate([[1, 0], [0, 1], [1, 0], [0, 1]]):
        full.append(("train/t%d.safetensors" % t, trial(2, t, label)))
    full.append(("test/t0.safetensors", trial(1, 9, [1, 1])))
    bare = [("train/a.safetensors", trial(1, 1, [0, 1])), ("test/b.safetensors", trial(1, 2, [1, 0]))]
    out = os.path.join(HERE, "corpus", "frames_folder")
    for name, files in (("four_trials.txt", full), ("no_manifest.txt", bare)):
        with open(os.path.join(out, name), "wb") as f:
            f.write(container(files))


def run(sweep_dir):
    def read(path):
        with open(os.path.join(sweep_dir, path), "rb") as f:
            return f.read()
    runs = sorted(d for d in os.listdir(sweep_dir) if os.path.isfile(os.path.join(sweep_dir, d, "run.json")))
    first = runs[0]
    files = [("sweep.json", read("sweep.json")), ("run.json", read(os.path.join(first, "run.json"))),
             ("state.safetensors", read(os.path.join(first, "state.safetensors")))]
    for r in runs[:2]:
        for name in ("run.json", "metrics.csv", "summary.json"):
            if os.path.exists(os.path.join(sweep_dir, r, name)):
                files.append(("%s/%s" % (r, name), read(os.path.join(r, name))))
    with open(os.path.join(HERE, "corpus", "run_folder", "sweep_of_two_runs.txt"), "wb") as f:
        f.write(container(files))
    with open(os.path.join(HERE, "corpus", "run_folder", "failed_run.txt"), "wb") as f:
        f.write(container([("sweep.json", read("sweep.json")),
                           ("%s/failed.txt" % first, b"the node was lost\n"),
                           ("%s/metrics.csv" % first, read(os.path.join(first, "metrics.csv")))]))


if __name__ == "__main__":
    if sys.argv[1:] == ["frames"]:
        frames()
    elif len(sys.argv) == 3 and sys.argv[1] == "run":
        run(sys.argv[2])
    else:
        sys.exit(__doc__)
