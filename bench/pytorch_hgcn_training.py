#!/usr/bin/env python3
"""Times a training epoch of the static Allegro-hand networks (HGCN with hypergraph A-E, the GCN
baseline, the FNN baseline; models/{hgcn_*,gcn_*,fnn_*}.pbtxt) in plain PyTorch 1.13, for
side-by-side figures with taxel's trainer. The networks, their graphs and operator forms are
bench/pytorch_hgcn_reference.py's (imported, not copied; its golden check ties them to the
golden cases). Optional: needs Debian's python3-torch and python3-numpy (/usr/bin/python3) and,
for meaningful times, an optimised BLAS (libopenblas0-pthread). Nothing in the build or tests
uses this script.

    /usr/bin/python3 bench/pytorch_hgcn_training.py --model hgcn_A --features tacpos \\
        --synthetic 10000 --batch 32 --epochs 2 [--threads 1] [--form factored]
    /usr/bin/python3 bench/pytorch_hgcn_training.py --model gcn --data DIR --batch 32
    /usr/bin/python3 bench/pytorch_hgcn_training.py --model fnn --synthetic 10000 --max-frames 320

Training: float32, model.train(), torch.nn.BCELoss (mean over batch x 5 sigmoid outputs),
torch.optim.Adam(lr=1e-3, amsgrad=False), zero_grad(set_to_none=True) / forward / backward /
step per batch; an epoch is one pass over a fresh torch.randperm of the frames, in batches of
--batch (the last one may be smaller). One warm-up epoch is run first and not timed; the figure
is the median over --epochs timed epochs. Weights start from PyTorch's default init (--seed).

Data, either
  --data DIR       taxel's frame layout: DIR/train/*.safetensors (or .safetensors.gz; sorted by
                   name, concatenated; other tensors in the files are ignored),
                   each with float32 `tactile` [F,384,3], `positions` [F,384,3], `joints` [F,16],
                   `labels` [F,5]; x = tactile (tac), positions (pos) or both concatenated along
                   the last axis, [tactile, positions] (tacpos); read by the small numpy
                   safetensors reader below, all frames held in memory;
  --synthetic N    N random frames of the same shapes (x ~ U[0,2), joints ~ U[-1,1), labels 0/1
                   with probability 1/2): timing does not depend on the values.

--max-frames M times only the first M frames of each shuffled epoch (warm-up included) and scales
the epoch time by frames / M; the output then says "partial_epoch": true and gives the measured
time as well (pick M a multiple of --batch, or the short last batch skews the scaling). Use it
for the FNN (145 M weights, about 0.5-1 s a step at batch 32).

Output: one JSON line (also --json FILE): model, form, batch, threads, frames, seconds per epoch
(gather of the batch included), per-step time (forward, backward and Adam step, the gather
excluded: median over the timed epochs' steps), peak RSS = getrusage ru_maxrss (kB / 1024, so
MiB, reported as "MB"), the RSS after importing torch, CPU share while timing (below ~0.95: other
processes took the core), load average, BLAS.

Threads: OpenBLAS (pthread flavour) ignores torch.set_num_threads, so --threads is also put into
OMP/OPENBLAS/MKL_NUM_THREADS before torch loads. --malloc tuned re-executes the script with
glibc's mmap/trim thresholds raised to 1 GiB, as the inference reference's "tuned" rows.
"""
import argparse
import glob
import gzip
import json
import os
import resource
import struct
import sys
import time

MODELS = ["hgcn_A", "hgcn_B", "hgcn_C", "hgcn_D", "hgcn_E", "gcn", "fnn"]
FEATURES = {"tac": 3, "pos": 3, "tacpos": 6}
DEFAULT_FORM = {"hgcn": "factored", "gcn": "sparse"}  # the inference reference's fastest forms


def parse_args(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--model", required=True, choices=MODELS)
    ap.add_argument("--features", default="tacpos", choices=list(FEATURES))
    ap.add_argument("--form", help="operator form (pytorch_hgcn_reference.py): hgcn dense|sparse|csr|"
                                   "factored (default factored), gcn dense|sparse|scatter (default sparse)")
    src = ap.add_mutually_exclusive_group(required=True)
    src.add_argument("--data", metavar="DIR", help="frame folder: DIR/train/*.safetensors")
    src.add_argument("--synthetic", metavar="N", type=int, help="N random frames")
    ap.add_argument("--batch", type=int, default=32)
    ap.add_argument("--threads", type=int, default=1)
    ap.add_argument("--epochs", type=int, default=2, help="timed epochs, after 1 warm-up epoch")
    ap.add_argument("--max-frames", type=int, help="time only this many frames of each epoch and scale")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--malloc", choices=["default", "tuned"], default="default")
    ap.add_argument("--json", help="also write the JSON record here")
    return ap.parse_args(argv)


ARGS = parse_args() if __name__ == "__main__" else None

if ARGS is not None:
    # Before torch (and its BLAS) is loaded: thread pools, and glibc's tunables (read at exec).
    for _var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
        os.environ[_var] = str(ARGS.threads)
    _TUNED = {"MALLOC_MMAP_THRESHOLD_": str(1 << 30), "MALLOC_TRIM_THRESHOLD_": str(1 << 30)}
    if ARGS.malloc == "tuned" and any(os.environ.get(k) != v for k, v in _TUNED.items()):
        os.environ.update(_TUNED)
        os.execv(sys.executable, [sys.executable] + sys.argv)
    if ARGS.malloc == "default":
        for k in _TUNED:
            os.environ.pop(k, None)  # (only affects children; this process's malloc is set)

import numpy as np  # noqa: E402

sys.dont_write_bytecode = True  # leave no __pycache__ in bench/
sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import pytorch_hgcn_reference as ref  # noqa: E402  (imports torch, exits with a hint without it)

torch = ref.torch

# ----------------------------------------------------------------------------------------------
# A small safetensors reader (numpy only).

_ST_DTYPES = {"F64": "<f8", "F32": "<f4", "F16": "<f2", "I64": "<i8", "I32": "<i4", "I16": "<i2",
              "I8": "i1", "U8": "u1", "BOOL": "?"}


def read_safetensors(path):
    """{name: numpy array} of a safetensors file, or a gzip of one (.gz); copies, no __metadata__."""
    with (gzip.open if path.endswith(".gz") else open)(path, "rb") as f:
        raw = f.read()
    if len(raw) < 8:
        raise ValueError(f"{path}: too short for a safetensors file")
    n = struct.unpack("<Q", raw[:8])[0]
    if 8 + n > len(raw):
        raise ValueError(f"{path}: header length {n} past the end of the file")
    header = json.loads(raw[8:8 + n])
    data = memoryview(raw)[8 + n:]
    out = {}
    for name, info in header.items():
        if name == "__metadata__":
            continue
        if info["dtype"] not in _ST_DTYPES:
            raise ValueError(f"{path}: {name}: dtype {info['dtype']} not supported")
        a, b = info["data_offsets"]
        dt = np.dtype(_ST_DTYPES[info["dtype"]])
        shape = tuple(info["shape"])
        if not 0 <= a <= b <= len(data) or b - a != dt.itemsize * int(np.prod(shape, dtype=np.int64)):
            raise ValueError(f"{path}: {name}: bad data_offsets {a, b} for {info['dtype']} {list(shape)}")
        out[name] = np.frombuffer(data[a:b], dtype=dt).reshape(shape).copy()
    return out


def load_frames(folder, features):
    """(x [F,384,C], joints [F,16], labels [F,5]) float32 from folder/train/*.safetensors[.gz]."""
    files = sorted(glob.glob(os.path.join(folder, "train", "*.safetensors")) +
                   glob.glob(os.path.join(folder, "train", "*.safetensors.gz")))
    if not files:
        raise SystemExit(f"no {os.path.join(folder, 'train', '*.safetensors')}")
    want = {"tactile": (ref.NUM_NODES, 3), "positions": (ref.NUM_NODES, 3),
            "joints": (ref.NUM_JOINTS,), "labels": (ref.NUM_OUT,)}
    parts = {k: [] for k in want}
    for path in files:
        t = read_safetensors(path)
        frames = None
        for key, tail in want.items():
            if key not in t:
                raise SystemExit(f"{path}: no tensor '{key}'")
            a = t[key]
            if a.ndim != 1 + len(tail) or a.shape[1:] != tail or (frames is not None and a.shape[0] != frames):
                raise SystemExit(f"{path}: '{key}' has shape {list(a.shape)}, expected [F, "
                                 f"{', '.join(map(str, tail))}] with F the same for every tensor")
            frames = a.shape[0]
            parts[key].append(a.astype(np.float32, copy=False))
    cat = {k: np.concatenate(v) for k, v in parts.items()}
    x = {"tac": cat["tactile"], "pos": cat["positions"],
         "tacpos": np.concatenate([cat["tactile"], cat["positions"]], axis=2)}[features]
    return (torch.from_numpy(np.ascontiguousarray(x)), torch.from_numpy(cat["joints"]),
            torch.from_numpy(cat["labels"]), f"{folder}/train ({len(files)} files)")


def synthetic_frames(n, channels, seed):
    gen = torch.Generator().manual_seed(seed + 1)
    x = torch.rand(n, ref.NUM_NODES, channels, generator=gen) * 2
    joints = torch.rand(n, ref.NUM_JOINTS, generator=gen) * 2 - 1
    labels = (torch.rand(n, ref.NUM_OUT, generator=gen) < 0.5).float()
    return x, joints, labels, f"synthetic ({n} frames)"


# ----------------------------------------------------------------------------------------------

def reference_name(model, form):
    """Our --model / --form as pytorch_hgcn_reference.build's network name."""
    arch = model.split("_")[0]
    if arch == "fnn":
        if form:
            raise SystemExit("--form applies to hgcn and gcn only")
        return "fnn", "-"
    form = form or DEFAULT_FORM[arch]
    forms = ref.HGCN_FORMS if arch == "hgcn" else ref.GCN_FORMS
    if form not in forms:
        raise SystemExit(f"--form for {arch}: one of {', '.join(forms)}")
    return (f"hgcn_{form}_{model.split('_')[1]}" if arch == "hgcn" else f"gcn_{form}"), form


def median(v):
    v = sorted(v)
    m = len(v) // 2
    return v[m] if len(v) % 2 else 0.5 * (v[m - 1] + v[m])


def main(args):
    if args.batch < 1 or args.epochs < 1 or args.threads < 1:
        raise SystemExit("--batch, --epochs and --threads must be >= 1")
    torch.set_num_threads(args.threads)
    torch.manual_seed(args.seed)
    rss_import = ref.vm_status("VmRSS")
    load_start = os.getloadavg()[0]
    channels = FEATURES[args.features]
    name, form = reference_name(args.model, args.form)
    model, graph, source = ref.build(name, channels)
    model.train()
    params = sum(p.numel() for p in model.parameters())
    if args.data:
        x, joints, labels, data_desc = load_frames(args.data, args.features)
    else:
        if args.synthetic < 1:
            raise SystemExit("--synthetic N needs N >= 1")
        x, joints, labels, data_desc = synthetic_frames(args.synthetic, channels, args.seed)
    frames = x.shape[0]
    per_epoch = min(frames, args.max_frames) if args.max_frames else frames
    if per_epoch < 1:
        raise SystemExit("--max-frames must be >= 1")
    partial = per_epoch < frames

    loss_fn = torch.nn.BCELoss()
    opt = torch.optim.Adam(model.parameters(), lr=1e-3, amsgrad=False)
    shuffle = torch.Generator().manual_seed(args.seed + 2)

    def epoch():
        perm = torch.randperm(frames, generator=shuffle)[:per_epoch]
        steps, losses = [], []
        start = time.perf_counter()
        for s in range(0, per_epoch, args.batch):
            idx = perm[s:s + args.batch]
            xb, jb, yb = x[idx], joints[idx], labels[idx]
            t0 = time.perf_counter()
            opt.zero_grad(set_to_none=True)
            loss = loss_fn(model(xb, jb), yb)
            loss.backward()
            opt.step()
            steps.append(time.perf_counter() - t0)
            losses.append(loss.item())
        return time.perf_counter() - start, steps, float(np.mean(losses))

    print(f"  {name} {args.features}: {params:,} parameters, {data_desc}, batch {args.batch}, "
          f"{args.threads} thread(s), {per_epoch} of {frames} frames per epoch; warm-up epoch ...",
          file=sys.stderr, flush=True)
    warm_s, _, warm_loss = epoch()
    epoch_s, step_s, losses = [], [], []
    cpu0, wall0 = time.process_time(), time.perf_counter()
    for e in range(args.epochs):
        print(f"  timed epoch {e + 1}/{args.epochs} (warm-up took {warm_s:.1f} s) ...", file=sys.stderr, flush=True)
        t, steps, loss = epoch()
        epoch_s.append(t)
        step_s += steps
        losses.append(loss)
    cpu_share = (time.process_time() - cpu0) / (time.perf_counter() - wall0) / args.threads
    usage = resource.getrusage(resource.RUSAGE_SELF)
    measured = median(epoch_s)
    rec = {
        "model": f"{args.model}_{args.features}", "network": name, "form": form, "graph": graph,
        "graph_source": source, "params": params, "batch": args.batch, "threads": args.threads,
        "frames": frames, "data": data_desc,
        "frames_timed_per_epoch": per_epoch, "partial_epoch": partial,
        "steps_per_epoch": -(-frames // args.batch), "steps_timed_per_epoch": -(-per_epoch // args.batch),
        "epochs_timed": args.epochs,
        "seconds_per_epoch": measured * frames / per_epoch,
        "seconds_per_epoch_measured": measured,
        "scaling": (f"measured {per_epoch} frames per epoch, scaled by {frames}/{per_epoch}"
                    if partial else "full epochs, not scaled"),
        "epoch_seconds": epoch_s, "warmup_epoch_seconds": warm_s,
        "ms_per_step_median": median(step_s) * 1e3,
        "ms_per_step_min": min(step_s) * 1e3,
        "ms_per_frame": measured / per_epoch * 1e3,
        "mean_loss": {"warmup": warm_loss, "timed": losses},
        "peak_rss_mb": usage.ru_maxrss / 1024.0,
        "rss_after_import_torch_mb": rss_import,
        "cpu_share": cpu_share, "load_average": [load_start, os.getloadavg()[0]],
        "malloc": args.malloc, "torch": torch.__version__, "blas": ref.blas_library(),
        "dtype": "float32", "loss": "BCELoss(mean over batch x 5)", "optimizer": "Adam(lr=1e-3, amsgrad=False)",
    }
    line = json.dumps(rec)
    print(line, flush=True)
    if args.json:
        with open(args.json, "w") as f:
            f.write(line + "\n")


if __name__ == "__main__":
    main(ARGS)
