#!/usr/bin/env python3
"""Times TactileSGNet and SGCN in plain PyTorch (1 thread, batch 1) on real EvTouch test samples,
with the golden weights, for the side-by-side figures in docs/performance.md. Optional: needs
Debian's python3-torch and python3-numpy; nothing in the build or tests uses it.

    python3 bench/pytorch_reference.py [--shared ../shared] [--samples 20] [--trained]

--trained times the shipped trained models of models/ (their weights and spike rates) instead of
the golden cases' random weights; the golden check still runs on the golden weights first.
"""
import argparse, glob, json, os, re, struct, time

import numpy as np
import torch


def load_safetensors(path):
    # The golden cases ship some weights gzip-compressed (.safetensors.gz).
    import gzip
    raw = (gzip.open if path.endswith(".gz") else open)(path, "rb").read()
    n = struct.unpack("<Q", raw[:8])[0]
    header = json.loads(raw[8:8 + n])
    out = {}
    for name, info in header.items():
        if name == "__metadata__":
            continue
        a, b = info["data_offsets"]
        out[name] = torch.from_numpy(np.frombuffer(raw[8 + n + a:8 + n + b], dtype="<f4").reshape(info["shape"]).copy())
    return out


def propagation(edge_index, n):
    src, dst = edge_index
    deg = np.zeros(n)
    for t in dst:
        deg[t] += 1
    p = np.zeros((n, n))
    for s, t in zip(src, dst):
        p[t, s] += 1 / np.sqrt(deg[s] * deg[t])
    return torch.tensor(p, dtype=torch.float32)


class SpikingGraphNet(torch.nn.Module):
    """TAGConv(K) -> [tdBN] -> LIF -> fc1 -> LIF -> fc2 -> LIF -> fc3 -> LIF, spike-count readout."""

    def __init__(self, w, p, k, pool=None, tdbn=False, thresh=0.5, decay=0.2):
        super().__init__()
        self.w, self.p, self.k, self.pool, self.tdbn = w, p, k, pool, tdbn
        self.thresh, self.decay = thresh, decay

    def lif(self, mem, spike, current):
        mem = mem * self.decay * (1.0 - spike) + current
        return mem, (mem > self.thresh).float()

    def lif_over_time(self, currents):  # [T, ...] -> spikes [T, ...]
        mem = torch.zeros_like(currents[0])
        spike = torch.zeros_like(currents[0])
        out = torch.empty_like(currents)
        for t in range(currents.shape[0]):
            mem, spike = self.lif(mem, spike, currents[t])
            out[t] = spike
        return out

    def forward_layer_major(self, x):  # x [39, 2, T]: each layer over all steps, then the next
        w = self.w
        if self.pool:
            x = torch.nn.functional.max_pool1d(x, self.pool[0], self.pool[1])
        z = x.permute(2, 0, 1)  # [T, 39, 2]
        out = w["conv1.bias"].expand(z.shape[0], z.shape[1], -1).clone()
        for hop in range(self.k + 1):
            if hop:
                z = torch.matmul(self.p, z)
            out = out + torch.matmul(z, w[f"conv1.lins.{hop}.weight"].t())
        if self.tdbn:
            out = 0.5 * (out - w["bn1.running_mean"]) / torch.sqrt(w["bn1.running_var"] + 1e-5) * w["bn1.weight"] + w["bn1.bias"]
        spikes = self.lif_over_time(out).reshape(out.shape[0], -1)
        for name in ("fc1", "fc2", "fc3"):
            spikes = self.lif_over_time(torch.nn.functional.linear(spikes, w[name + ".weight"], w[name + ".bias"]))
        return spikes.sum(0) / spikes.shape[0]

    def forward(self, x):  # x [39, 2, T], step-major as the reference's per-step loop
        w = self.w
        if self.pool:
            x = torch.nn.functional.max_pool1d(x, self.pool[0], self.pool[1])
        steps = x.shape[2]
        state = {}
        counts = 0
        for t in range(steps):
            h = x[:, :, t]
            out = w["conv1.bias"].clone()
            z = h
            for hop in range(self.k + 1):
                if hop:
                    z = self.p @ z
                out = out + z @ w[f"conv1.lins.{hop}.weight"].t()
            if self.tdbn:
                out = 0.5 * (out - w["bn1.running_mean"]) / torch.sqrt(w["bn1.running_var"] + 1e-5) * w["bn1.weight"] + w["bn1.bias"]
            cur = out
            for name in ("c1", "fc1", "fc2", "fc3"):
                if name != "c1":
                    cur = torch.nn.functional.linear(cur.reshape(-1), w[name + ".weight"], w[name + ".bias"])
                mem, spk = state.get(name, (torch.zeros_like(cur), torch.zeros_like(cur)))
                mem, spk = self.lif(mem, spk, cur)
                state[name] = (mem, spk)
                cur = spk
            counts = counts + cur
        return counts / steps


def main():
    ap = argparse.ArgumentParser()
    here = os.path.dirname(os.path.abspath(__file__))
    ap.add_argument("--shared", default=os.environ.get("TAXEL_SHARED_DIR", os.path.join(here, "..", "..", "shared")))
    ap.add_argument("--data", default=os.path.join(here, "..", "build", "data", "Ev-Objects", "test"))
    ap.add_argument("--samples", type=int, default=20)
    ap.add_argument("--trained", action="store_true", help="time models/*_objects.safetensors")
    args = ap.parse_args()
    torch.set_num_threads(1)
    files = sorted(glob.glob(os.path.join(args.data, "sample_*_label_*.npy")),
                   key=lambda f: int(re.search(r"sample_(\d+)_", f).group(1)))[: args.samples]
    xs = [torch.from_numpy(np.load(f)) for f in files]
    results = {}
    trained = {"sgnet_objects_mst_k3": "tactile_sgnet_objects", "sgcn_objects_mst_k3_w5s2_tdbn": "sgcn_objects"}
    for case, pool, tdbn in (("sgnet_objects_mst_k3", None, False), ("sgcn_objects_mst_k3_w5s2_tdbn", (5, 2), True)):
        d = os.path.join(args.shared, "golden", case)
        cfg = json.load(open(os.path.join(d, "config.json")))
        net = SpikingGraphNet(load_safetensors(os.path.join(d, "weights.safetensors")),
                              propagation(cfg["graph"]["edge_index"], 39), cfg["tagconv"]["K"], pool, tdbn)
        timed = net
        if args.trained:  # same graph (the models' edge list is the golden MST), trained weights
            timed = SpikingGraphNet(load_safetensors(os.path.join(here, "..", "models", trained[case] + ".safetensors")),
                                    net.p, net.k, pool, tdbn)
            case = trained[case]
        with torch.no_grad():
            gx = torch.from_numpy(np.load(os.path.join(d, "input.npy")))
            want = torch.from_numpy(np.load(os.path.join(d, "expected_output.npy")))
            for mode, fn, timed_fn in (("step-major", net.forward, timed.forward),
                                       ("layer-major", net.forward_layer_major, timed.forward_layer_major)):
                got = torch.stack([fn(gx[b]) for b in range(gx.shape[0])])
                assert torch.equal(got, want), f"{case} {mode}: does not reproduce the golden output"
                fn = timed_fn
                fn(xs[0])
                start = time.perf_counter()
                for x in xs:
                    fn(x)
                ms = 1e3 * (time.perf_counter() - start) / len(xs)
                results[f"{case} {mode}"] = ms
                print(f"{case} {mode}: {ms:.2f} ms per sample (PyTorch {torch.__version__}, 1 thread, {len(xs)} samples)")
    print(json.dumps(results))


if __name__ == "__main__":
    main()
