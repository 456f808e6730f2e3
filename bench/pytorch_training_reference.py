#!/usr/bin/python3
"""Plain PyTorch 1.13 reference for *training* TactileSGNet and SGCN at batch size 1.

Measures the wall time of one training step (forward + backward + Adam/AMSGrad step, lr 1e-3,
MSE between output spike rates and the one-hot label) per model, 1 thread by default, on the
first N real Ev-Objects training samples (read straight from ../shared/data/Ev-Objects.zip),
after 3 warm-up steps, and the implied seconds per epoch of 576 training samples. The models
start from the golden cases' weights (../shared/golden/*/weights.safetensors).

Models (as in ../shared/golden/README.md, */config.json, ../shared/notes/reference-training.md):
TAGConv(2->64, K=3; symmetric gcn_norm, no self loops; out = sum_k (P^k X) W_k^T + bias)
[SGCN: max_pool1d over time (5, 2) on the input first, tdBN after the conv] -> LIF -> flatten
node-major (39*64) -> fc1 128 -> LIF -> fc2 256 -> LIF -> fc3 classes -> LIF; output = spike
count / T'. LIF: mem = mem*0.2*(1-spike) + I, spike = mem > 0.5, surrogate 1 where
|mem-0.5| < 0.5. Layer-major evaluation: each layer's currents for all steps in one matmul
(the conv through a dense stack of P^k), then the LIF loop over time: the fastest honest form.

    python3 bench/pytorch_training_reference.py [--samples 40] [--threads 1]
    python3 bench/pytorch_training_reference.py --dump-gradients DIR

--dump-gradients checks the forward output against the golden expected_output.npy (SGCN: in
eval mode, as the golden was written), then does one training-mode forward/backward on golden
sample 0 (no optimizer step) and writes DIR[/sgcn]/{loss,output,<param key>}.npy (gradients,
torch layout), plus for SGCN bn1.running_{mean,var}_after.npy after that forward.
Needs Debian's python3-torch (/usr/bin/python3, not a pyenv python); shared dir from
TAXEL_SHARED_DIR, default ../../shared relative to this file.
"""
import os, sys

try:
    import numpy as np
    import torch
except ImportError:  # a python3 on PATH (pyenv) without Debian's torch: retry with the system one
    if sys.executable != "/usr/bin/python3" and os.path.exists("/usr/bin/python3"):
        os.execv("/usr/bin/python3", ["/usr/bin/python3"] + sys.argv)
    raise
import argparse, io, json, re, struct, time, zipfile

THRESH, DECAY, EPS, MOMENTUM = 0.5, 0.2, 1e-5, 0.1
SGNET, SGCN = "sgnet_objects_mst_k3", "sgcn_objects_mst_k3_w5s2_tdbn"


def load_safetensors(path):
    raw = open(path, "rb").read()
    n = struct.unpack("<Q", raw[:8])[0]
    header = json.loads(raw[8:8 + n])
    out = {}
    for key, info in header.items():
        if key == "__metadata__":
            continue
        assert info["dtype"] == "F32", (key, info["dtype"])
        a, b = info["data_offsets"]
        out[key] = torch.from_numpy(np.frombuffer(raw[8 + n + a:8 + n + b], dtype="<f4").reshape(info["shape"]).copy())
    return out


def hop_operators(edge_index, n, k):
    """[(K+1)*n, n] stack of dense P^0..P^K, P = D^-1/2 A D^-1/2 (P[i,j] for edge j->i), float64 then float32."""
    p = np.zeros((n, n))
    deg = np.bincount(np.asarray(edge_index[1]), minlength=n).astype(float)
    for s, t in zip(*edge_index):
        p[t, s] += 1.0 / np.sqrt(deg[s] * deg[t])
    powers = [np.linalg.matrix_power(p, h) for h in range(k + 1)]
    return torch.tensor(np.concatenate(powers), dtype=torch.float32)


class SpikeFn(torch.autograd.Function):
    @staticmethod
    def forward(ctx, mem):
        ctx.save_for_backward(mem)
        return (mem > THRESH).float()

    @staticmethod
    def backward(ctx, grad):
        (mem,) = ctx.saved_tensors
        return grad * ((mem - THRESH).abs() < 0.5).float()


def lif_over_time(currents):
    """currents [T, ...] -> spikes [T, ...]; mem and spike start at 0; reset term keeps its gradient."""
    mem = torch.zeros_like(currents[0])
    spike = torch.zeros_like(currents[0])
    spikes = []
    for current in currents.unbind(0):  # unbind, not currents[t]: select's backward is O(T) per step
        mem = mem * DECAY * (1.0 - spike) + current
        spike = SpikeFn.apply(mem)
        spikes.append(spike)
    return torch.stack(spikes)


class SpikingGraphNet:
    """Parameters live in a dict under the golden safetensors keys (nn.Module names can't hold dots)."""

    def __init__(self, case_dir):
        cfg = json.load(open(os.path.join(case_dir, "config.json")))
        w = load_safetensors(os.path.join(case_dir, "weights.safetensors"))
        self.k = cfg["tagconv"]["K"]
        self.pool = cfg["time_pool"] and (cfg["time_pool"]["window"], cfg["time_pool"]["stride"])
        self.tdbn = cfg["tdbn"] is not None
        self.n = cfg["graph"]["num_nodes"]
        self.hops = hop_operators(cfg["graph"]["edge_index"], self.n, self.k)
        self.buffers = {key: w.pop(key) for key in ("bn1.running_mean", "bn1.running_var") if key in w}
        self.params = {key: t.requires_grad_() for key, t in w.items()}
        self.labels, self.cfg, self.training = cfg["input"]["labels"], cfg, True

    def tdbn_layer(self, x):  # x [T, n, C]: per-channel statistics over (batch=1, time, taxels)
        p, b = self.params, self.buffers
        if self.training:
            mean = x.mean(dim=(0, 1))
            var = x.var(dim=(0, 1), unbiased=False)
            with torch.no_grad():
                m = x.shape[0] * x.shape[1]
                b["bn1.running_mean"].mul_(1 - MOMENTUM).add_(MOMENTUM * mean)
                b["bn1.running_var"].mul_(1 - MOMENTUM).add_(MOMENTUM * var * m / (m - 1))
        else:
            mean, var = b["bn1.running_mean"], b["bn1.running_var"]
        return 1.0 * THRESH * (x - mean) / torch.sqrt(var + EPS) * p["bn1.weight"] + p["bn1.bias"]

    def __call__(self, x):  # x [n, 2, T] -> rates [classes]
        p = self.params
        if self.pool:
            x = torch.nn.functional.max_pool1d(x, self.pool[0], self.pool[1])
        c, steps = x.shape[1], x.shape[2]
        z = self.hops @ x.permute(0, 2, 1).reshape(self.n, steps * c)  # [(K+1)*n, T*c]: all hops, all steps
        z = z.reshape(self.k + 1, self.n, steps, c).permute(2, 1, 0, 3).reshape(steps, self.n, (self.k + 1) * c)
        w = torch.cat([p[f"conv1.lins.{h}.weight"] for h in range(self.k + 1)], dim=1)  # [64, (K+1)*c]
        cur = z @ w.t() + p["conv1.bias"]  # [T, n, 64]
        if self.tdbn:
            cur = self.tdbn_layer(cur)
        spikes = lif_over_time(cur).reshape(steps, -1)  # node-major flatten
        for name in ("fc1", "fc2", "fc3"):
            spikes = lif_over_time(torch.nn.functional.linear(spikes, p[name + ".weight"], p[name + ".bias"]))
        return spikes.sum(0) / steps


def loss_fn(rates, label):
    target = torch.zeros_like(rates)
    target[label] = 1.0
    return torch.nn.functional.mse_loss(rates, target)


def train_samples(shared, count):
    with zipfile.ZipFile(os.path.join(shared, "data", "Ev-Objects.zip")) as zf:
        names = [nm for nm in zf.namelist() if re.search(r"/train/sample_\d+_label_\d+\.npy$", nm)]
        names.sort(key=lambda nm: int(re.search(r"sample_(\d+)_", nm).group(1)))
        out = []
        for nm in names[:count]:
            x = np.load(io.BytesIO(zf.read(nm))).astype(np.float32)
            out.append((torch.from_numpy(x), int(re.search(r"label_(\d+)\.npy$", nm).group(1))))
    return out


def time_training(shared, samples, warmup=3, epoch=576):
    data = train_samples(shared, samples)
    rows = []
    for title, case in (("TactileSGNet (T=250)", SGNET), ("SGCN w5s2+tdBN (T'=123)", SGCN)):
        net = SpikingGraphNet(os.path.join(shared, "golden", case))
        opt = torch.optim.Adam(net.params.values(), lr=1e-3, amsgrad=True)

        def step(x, label):
            opt.zero_grad()
            loss = loss_fn(net(x), label)
            loss.backward()
            opt.step()

        for i in range(warmup):
            step(*data[i % len(data)])
        start = time.perf_counter()
        for x, label in data:
            step(x, label)
        ms = 1e3 * (time.perf_counter() - start) / len(data)
        rows.append((title, ms, ms * epoch / 1e3))
    print(f"PyTorch {torch.__version__}, {torch.get_num_threads()} thread(s), batch 1, "
          f"{len(data)} timed training steps after {warmup} warm-up, Ev-Objects train")
    print(f"| model | ms per training step | s per epoch ({epoch} samples) |\n|---|---|---|")
    for title, ms, sec in rows:
        print(f"| {title} | {ms:.2f} | {sec:.1f} |")


def dump_gradients(shared, out_dir):
    for case, sub in ((SGNET, ""), (SGCN, "sgcn")):
        d = os.path.join(shared, "golden", case)
        net = SpikingGraphNet(d)
        gx = torch.from_numpy(np.load(os.path.join(d, "input.npy")))
        want = torch.from_numpy(np.load(os.path.join(d, "expected_output.npy")))
        net.training = False  # the goldens are eval mode (only matters for tdBN)
        with torch.no_grad():
            got = torch.stack([net(gx[b]) for b in range(gx.shape[0])])
        diff = (got - want).abs().max(dim=1).values
        print(f"{case}: forward vs golden expected_output, max abs diff sample 0: {diff[0].item():.3g}, "
              f"all {len(diff)} samples: {diff.max().item():.3g}" + (" (eval-mode tdBN)" if net.tdbn else ""))
        if diff[0].item() != 0.0:
            sys.exit(f"{case}: forward output of sample 0 does not reproduce the golden output")
        net.training = True
        rates = net(gx[0])
        loss = loss_fn(rates, net.labels[0])
        loss.backward()
        dst = os.path.join(out_dir, sub)
        os.makedirs(dst, exist_ok=True)
        np.save(os.path.join(dst, "loss.npy"), np.array([loss.item()], dtype=np.float32))
        np.save(os.path.join(dst, "output.npy"), rates.detach().numpy().astype(np.float32))
        for key, t in net.params.items():
            np.save(os.path.join(dst, key + ".npy"), t.grad.numpy().astype(np.float32))
        for key, t in net.buffers.items():
            np.save(os.path.join(dst, key + "_after.npy"), t.numpy().astype(np.float32))
        print(f"  training-mode loss {loss.item():.6g} (label {net.labels[0]}); wrote "
              f"{len(net.params) + len(net.buffers) + 2} files to {dst}")


def main():
    here = os.path.dirname(os.path.abspath(__file__))
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--shared", default=os.environ.get("TAXEL_SHARED_DIR", os.path.join(here, "..", "..", "shared")))
    ap.add_argument("--samples", type=int, default=40, help="timed training steps per model")
    ap.add_argument("--threads", type=int, default=1)
    ap.add_argument("--dump-gradients", metavar="DIR", help="write golden loss/gradients instead of timing")
    args = ap.parse_args()
    torch.set_num_threads(args.threads)
    if args.dump_gradients:
        dump_gradients(args.shared, args.dump_gradients)
    else:
        time_training(args.shared, args.samples)


if __name__ == "__main__":
    main()
