# A tiny EvTouch-layout data set: 9 taxels x 2 polarities x 16 bins, 3 classes; class c fires on
# taxels 3c..3c+2 often and elsewhere rarely. Plain Python (no numpy): .npy written by hand.
import os, random, struct, sys
out, n_train, n_test = sys.argv[1], int(sys.argv[2]), int(sys.argv[3])
rng = random.Random(1)
def write_npy(path, values, shape):
    header = "{'descr': '<f4', 'fortran_order': False, 'shape': (%s), }" % ", ".join(map(str, shape))
    header += " " * (64 - (10 + len(header) + 1) % 64) + "\n"
    with open(path, "wb") as f:
        f.write(b"\x93NUMPY\x01\x00" + struct.pack("<H", len(header)) + header.encode())
        f.write(struct.pack("<%df" % len(values), *values))
for split, count in (("train", n_train), ("test", n_test)):
    os.makedirs(os.path.join(out, split), exist_ok=True)
    for i in range(count):
        label = i % 3
        values = [1.0 if rng.random() < (0.5 if n // 3 == label else 0.02) else 0.0
                  for n in range(9) for _ in range(32)]
        write_npy(os.path.join(out, split, "sample_%d_label_%d.npy" % (i, label)), values, (9, 2, 16))
