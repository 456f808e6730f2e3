#!/usr/bin/env python3
"""Runs a trained spiking model over an EvTouch test split from Python: accuracy, a confusion
matrix, and the time per sample against batch size.

    PYTHONPATH=build/python python3 examples/python/evtouch_accuracy.py \
        models/sgcn_objects.pbtxt build/data/Ev-Objects/test

MODEL is a model file (compiled here) or a plan file; DATA is a folder of
sample_<i>_label_<c>.npy files, as the EvTouch zips unpack (scripts/unpack_data.sh).
"""

import argparse
import os
import re
import sys
import time

import numpy as np

import taxel


def load_split(folder):
    """All samples of a folder, ordered by index: x [N, taxels, channels, T] and labels [N]."""
    pattern = re.compile(r"sample_(\d+)_label_(\d+)\.npy$")
    found = []
    for name in os.listdir(folder):
        m = pattern.match(name)
        if m:
            found.append((int(m.group(1)), int(m.group(2)), os.path.join(folder, name)))
    if not found:
        sys.exit("%s: expected EvTouch samples named sample_<i>_label_<c>.npy, found none" % folder)
    found.sort()
    x = np.stack([np.load(path) for _, _, path in found]).astype(np.float32, copy=False)
    return np.ascontiguousarray(x), np.array([label for _, label, _ in found])


def main():
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("model", help="model file (.pbtxt) or plan file (.plan)")
    parser.add_argument("data", help="folder of sample_<i>_label_<c>.npy files")
    parser.add_argument("--threads", type=int, default=1)
    args = parser.parse_args()

    plan = taxel.load(args.model) if args.model.endswith(".plan") else taxel.compile(args.model)
    x, labels = load_split(args.data)
    classes = plan.num_outputs
    print("%s: %d samples %s, %d classes, taxel %s" % (plan.name, len(x), list(x.shape[1:]), classes,
                                                       taxel.__version__))

    result = plan.run(x, threads=args.threads)
    predicted = result.predictions.astype(np.int64)
    print("accuracy: %.2f%% (%d/%d)" % (100.0 * np.mean(predicted == labels), np.sum(predicted == labels), len(x)))

    confusion = np.zeros((classes, classes), dtype=np.int64)
    np.add.at(confusion, (labels, predicted), 1)
    print("confusion matrix (row: true class, column: predicted; '.' = 0):")
    print("    " + "".join("%3d" % c for c in range(classes)))
    for r in range(classes):
        print("%3d " % r + "".join("%3s" % (confusion[r, c] if confusion[r, c] else ".") for c in range(classes)))

    print("time per sample against batch size (%d thread%s; best of 3):" % (args.threads,
                                                                          "" if args.threads == 1 else "s"))
    for batch in [1, 4, 16, 64, len(x)]:
        if batch > len(x):
            continue
        best = float("inf")
        for _ in range(3):
            start = time.perf_counter()
            for begin in range(0, len(x) - batch + 1, batch):
                plan.run(x[begin:begin + batch], threads=args.threads)
            runs = (len(x) // batch) * batch
            best = min(best, (time.perf_counter() - start) / runs)
        print("  batch %4d: %.3f ms per sample" % (batch, 1e3 * best))


if __name__ == "__main__":
    main()
