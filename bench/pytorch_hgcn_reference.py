#!/usr/bin/env python3
"""Times the static Allegro-hand networks (HGCN, its GCN baseline and the FNN baseline) in plain
PyTorch, 1 thread, float32, eval mode, for side-by-side figures with taxel. Optional: needs
Debian's python3-torch and python3-numpy (run with /usr/bin/python3, which is where Debian
installs them) and, for meaningful matmul times, an optimised BLAS such as libopenblas0-pthread
(python3-torch alone pulls in the netlib reference BLAS, about 15x slower on these GEMMs; the
output names the BLAS that was loaded). Nothing in the build or tests uses this script.

    /usr/bin/python3 bench/pytorch_hgcn_reference.py [--config A D] [--reps 50] [--fnn-reps 10]
        [--json results.json] [--check-golden ../shared/golden]

Every network is timed in a fresh subprocess (the script re-invokes itself with --only NAME) so
that the peak resident memory reported for a network is that network's alone, not the maximum
over everything run before it in one process. Peak RSS is given twice, as ru_maxrss and as
VmHWM, next to the RSS right after importing torch (a floor of every row).

Propagation forms (the same weights, only the operator G differs):
  dense     G as a dense [384, 384] tensor, one GEMM per layer
  sparse    G as a coalesced torch.sparse_coo tensor, torch.sparse.mm
  csr       G as torch.sparse_csr (beta in 1.13), torch.sparse.mm
  factored  HGCN only: G = L R with L = Dv^-1/2 H W Be^-1, R = H^T Dv^-1/2, two sparse products
  scatter   GCN only: PyG's message passing without torch_sparse (gather by source,
            index_add_ by target), which is what GCNConv really executes
All forms keep activations node-major, [nodes, batch, channels], so that a batch is propagated
by one product over [nodes, batch*channels] (what PyG achieves by batching graphs into one
block-diagonal graph) instead of a loop over samples.

Allocator: PyTorch's CPU allocator hands every intermediate to glibc malloc, which returns large
freed blocks to the kernel, so each forward pass page-faults its activations in again. On this
VM a fault costs several microseconds and that can triple a batch-16 forward pass. --malloc
both (the default) therefore times each network twice: with glibc's defaults (what a user gets)
and with MALLOC_MMAP_THRESHOLD_ / MALLOC_TRIM_THRESHOLD_ raised so freed memory is kept and
reused (the best plain PyTorch can do without a different allocator).
"""
import argparse
import gzip
import json
import os
import resource
import struct
import subprocess
import sys
import time
import warnings

# OpenBLAS (pthread flavour) sizes its own thread pool and ignores torch.set_num_threads, so the
# 1-thread limit must be in the environment before torch loads the library.
for _var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")

try:
    import numpy as np
    import torch
    import torch.nn.functional as F
except ImportError as e:  # the pyenv python3 on PATH has neither
    sys.exit(f"{e}: run with /usr/bin/python3 after apt-get install python3-torch python3-numpy")

# 1.13 warns on every CSR construction that the layout is beta; the csr form is timed knowingly.
warnings.filterwarnings("ignore", message="Sparse CSR tensor support is in beta")

REPO = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
NUM_NODES = 384
NUM_JOINTS = 16
NUM_OUT = 5
CONV_CHANNELS = (14, 28, 56, 112, 112)
CONV_POOLS = (1, 1, 2, 4, 16)         # 1-D max pool over features after each conv's relu
FC_SIZES = (1536, 384, 96)            # each followed by relu and a pool of 2
FNN_SIZES = (32768, 4096, 1024)       # same pattern, then fc 5 and sigmoid
# glibc tunables (read once at process start, hence set in the child's environment): serve every
# allocation from the heap and never trim it, so steady-state forward passes stop page-faulting.
TUNED_MALLOC_ENV = {"MALLOC_MMAP_THRESHOLD_": str(1 << 30), "MALLOC_TRIM_THRESHOLD_": str(1 << 30)}
HGCN_FORMS = ("dense", "sparse", "csr", "factored")
GCN_FORMS = ("dense", "sparse", "scatter")


# ----------------------------------------------------------------------------------------------
# Graphs. The hand's layout (22 patches: 4 fingertips of 4x6 taxels, then 18 patches of 4x4,
# contiguous and row-major) is shared by every model; scripts/make_allegro_models.py is the
# project's source for the hypergraph configurations and the GCN graph, the fallback below only
# reproduces configuration A and the grid so the script still runs without it.

def patch_layout():
    """[(start, rows, cols)] for the 22 patches."""
    shapes = [(4, 6)] * 4 + [(4, 4)] * 18
    layout, start = [], 0
    for rows, cols in shapes:
        layout.append((start, rows, cols))
        start += rows * cols
    assert start == NUM_NODES
    return layout


def fallback_hypergraph_a():
    """Configuration A: one hyperedge per patch, unit weights."""
    return [list(range(s, s + r * c)) for s, r, c in patch_layout()], [1.0] * 22


def fallback_grid_edges():
    """4-neighbour grid inside each patch, both directions, none between patches, in the order
    the gcn_allegro_patchgrid golden lists them (right neighbour, then lower, each as u->v, v->u)."""
    src, dst = [], []
    for s, rows, cols in patch_layout():
        for r in range(rows):
            for c in range(cols):
                u = s + r * cols + c
                for rr, cc in ((r, c + 1), (r + 1, c)):
                    if rr < rows and cc < cols:
                        v = s + rr * cols + cc
                        src += [u, v]
                        dst += [v, u]
    return src, dst


def import_model_script():
    sys.dont_write_bytecode = True  # leave no __pycache__ in the source tree
    sys.path.insert(0, os.path.join(REPO, "scripts"))
    try:
        import make_allegro_models
    except Exception as e:  # absent, or broken while its author is still editing it
        return None, f"{type(e).__name__}: {e}"
    finally:
        sys.path.pop(0)
    return make_allegro_models, None


def load_hypergraph(config):
    """(hyperedges as node lists, hyperedge weights, where they came from)."""
    mod, err = import_model_script()
    if mod is not None:
        got = hypergraph_from_module(mod, config)
        if got is not None:
            return got[0], got[1], "scripts/make_allegro_models.py"
        err = "no usable hypergraph function"
    if config != "A":
        raise SystemExit(f"hypergraph config {config} needs scripts/make_allegro_models.py ({err})")
    edges, weights = fallback_hypergraph_a()
    return edges, weights, f"FALLBACK (built-in config A; make_allegro_models: {err})"


def load_gcn_edges():
    """(src list, dst list, where they came from)."""
    mod, err = import_model_script()
    if mod is not None:
        got = gcn_edges_from_module(mod)
        if got is not None:
            return got[0], got[1], "scripts/make_allegro_models.py"
        err = "no usable GCN edge-list function"
    src, dst = fallback_grid_edges()
    return src, dst, f"FALLBACK (built-in in-patch grid only; make_allegro_models: {err})"


def hypergraph_from_module(mod, config):
    """(hyperedges, weights) from make_allegro_models, None if its API is not there. Its
    hypergraphs carry no hyperedge weights, so W = I as in the golden case."""
    if not hasattr(mod, "hyperedge_lists"):
        return None
    edges = mod.hyperedge_lists(config)
    return edges, [1.0] * len(edges)


def gcn_edges_from_module(mod):
    """(src, dst) from make_allegro_models (the in-patch grid plus the links between
    neighbouring patches), None if its API is not there."""
    if not hasattr(mod, "gcn_edges"):
        return None
    src, dst = mod.gcn_edges()
    return list(src), list(dst)


def linear_shapes_from_module(arch, channels, config):
    """[(in, out)] of every conv and linear layer in make_allegro_models' model file, so a
    change of the taxel-side network cannot silently leave this script timing another one."""
    mod, _ = import_model_script()
    if mod is None or not hasattr(mod, "network"):
        return None
    shapes = []
    for _, kind, _, params in mod.network(arch, channels, config):
        if "in_channels" in params:
            shapes.append((params["in_channels"], params["out_channels"]))
        elif "in_features" in params:
            shapes.append((params["in_features"], params["out_features"]))
    return shapes


# ----------------------------------------------------------------------------------------------
# Operators, built in float64 and rounded once, so every form starts from the same float32 G.

def safe_inv(v):
    out = np.zeros_like(v)
    np.divide(1.0, v, out=out, where=v != 0)
    return out


def hypergraph_factors(hyperedges, weights, n=NUM_NODES):
    """L = Dv^-1/2 H W Be^-1 and R = H^T Dv^-1/2, so that G = L R."""
    h = np.zeros((n, len(hyperedges)))
    for e, nodes in enumerate(hyperedges):
        h[nodes, e] = 1.0
    w = np.asarray(weights, dtype=np.float64)
    dv_isqrt = np.sqrt(safe_inv(h @ w))
    be_inv = safe_inv(h.sum(0))
    left = dv_isqrt[:, None] * h * (w * be_inv)[None, :]
    right = h.T * dv_isqrt[None, :]
    return left, right


def gcn_matrix(src, dst, n=NUM_NODES):
    """D^-1/2 (A + I) D^-1/2 with A[i, j] = number of edges j -> i, as PyG's gcn_norm."""
    a = np.eye(n)
    np.add.at(a, (np.asarray(dst), np.asarray(src)), 1.0)
    d_isqrt = np.sqrt(safe_inv(a.sum(1)))
    return d_isqrt[:, None] * a * d_isqrt[None, :]


def f32(a, dtype=torch.float32):
    """A float64 numpy operator as a torch tensor, rounded once to dtype (float32 by default)."""
    return torch.from_numpy(np.ascontiguousarray(a, dtype=np.float64)).to(dtype)


def propagation(form, g=None, left=None, right=None, gcn_edges=None, dtype=torch.float32):
    """A function [N, K] -> [N, K] applying the operator in the requested form, its operator
    tensors in dtype (float32; float64 for bench/pytorch_hgcn_gradients.py). Every form is
    differentiable with respect to its dense argument (bench/pytorch_hgcn_training.py)."""
    t = lambda a: f32(a, dtype)
    if form == "dense":
        gd = t(g)
        return lambda z: torch.mm(gd, z)
    if form == "sparse":
        gs = t(g).to_sparse().coalesce()
        return lambda z: torch.sparse.mm(gs, z)
    if form == "csr":
        gc = t(g).to_sparse_csr()
        return lambda z: torch.sparse.mm(gc, z)
    if form == "factored":
        ls, rs = t(left).to_sparse().coalesce(), t(right).to_sparse().coalesce()
        return lambda z: torch.sparse.mm(ls, torch.sparse.mm(rs, z))
    if form == "scatter":
        # PyG appends one self loop per node after the edges and weighs each message by
        # (d_src d_dst)^-1/2; the weights are read off the same float64 matrix as the other forms.
        src, dst = gcn_edges
        src = list(src) + list(range(NUM_NODES))
        dst = list(dst) + list(range(NUM_NODES))
        deg = np.bincount(dst, minlength=NUM_NODES).astype(np.float64)
        norm = 1.0 / np.sqrt(deg[src] * deg[dst])
        si, di = torch.tensor(src), torch.tensor(dst)
        wn = t(norm)[:, None]
        return lambda z: torch.zeros_like(z).index_add_(0, di, z[si] * wn)
    raise ValueError(form)


# ----------------------------------------------------------------------------------------------
# Networks

def pool_features(x, k):
    """Max over groups of k consecutive features (the last axis); kernel = stride = k."""
    return x if k == 1 else x.reshape(*x.shape[:-1], -1, k).amax(-1)


class GraphNet(torch.nn.Module):
    """HGCN's network: 5 graph convs X' = relu(G (X Theta^T) + b) with feature pools, node-major
    flatten, concat joints, fc/relu/pool x3, fc, sigmoid. The GCN baseline is the same network
    with the GCN operator in G."""

    def __init__(self, propagate, in_channels):
        super().__init__()
        self.propagate = propagate
        chans = (in_channels,) + tuple(c // p for c, p in zip(CONV_CHANNELS, CONV_POOLS))
        self.convs = torch.nn.ModuleList(torch.nn.Linear(chans[i], CONV_CHANNELS[i]) for i in range(5))
        fc_in = (NUM_NODES * chans[-1] + NUM_JOINTS,) + tuple(s // 2 for s in FC_SIZES)
        self.fcs = torch.nn.ModuleList(torch.nn.Linear(fc_in[i], s) for i, s in enumerate(FC_SIZES))
        self.out = torch.nn.Linear(fc_in[-1], NUM_OUT)

    def forward(self, x, joints, trace=None):  # x [B, N, C], joints [B, 16]
        """trace, if a list, receives (layer name, pre-activation, pool ratio) of every layer
        followed by relu and a pool (the conv ones node-major [N, B, C]), for diagnostics."""
        b, n = x.shape[0], x.shape[1]
        h = x.transpose(0, 1)  # node-major [N, B, C]
        for i, (conv, k) in enumerate(zip(self.convs, CONV_POOLS), 1):
            z = F.linear(h, conv.weight)  # the bias comes after propagation
            z = self.propagate(z.reshape(n, -1)).view(n, b, -1) + conv.bias
            if trace is not None:
                trace.append((f"conv{i}", z, k))
            h = pool_features(torch.relu(z), k)
        # Node-major flatten: feature index = node * 7 + f.
        h = torch.cat([h.transpose(0, 1).reshape(b, -1), joints], 1)
        for i, fc in enumerate(self.fcs, 1):
            z = fc(h)
            if trace is not None:
                trace.append((f"fc{i}", z, 2))
            h = pool_features(torch.relu(z), 2)
        return torch.sigmoid(self.out(h))


class FNN(torch.nn.Module):
    """Fully connected baseline on the flattened taxels and the joints."""

    def __init__(self, in_channels):
        super().__init__()
        ins = (NUM_NODES * in_channels + NUM_JOINTS,) + tuple(s // 2 for s in FNN_SIZES)
        self.fcs = torch.nn.ModuleList(torch.nn.Linear(ins[i], s) for i, s in enumerate(FNN_SIZES))
        self.out = torch.nn.Linear(ins[-1], NUM_OUT)

    def forward(self, x, joints):
        h = torch.cat([x.reshape(x.shape[0], -1), joints], 1)
        for fc in self.fcs:
            h = pool_features(torch.relu(fc(h)), 2)
        return torch.sigmoid(self.out(h))


def build(name, in_channels, dtype=torch.float32):
    """name: hgcn_<form>_<config>, gcn_<form> or fnn -> (model, graph description, source).
    Parameters and operators in dtype, parameters with PyTorch's default init (the caller seeds)."""
    model, graph, source = _build(name, in_channels, dtype)
    model.to(dtype)
    parts = name.split("_")
    expected = linear_shapes_from_module(parts[0], in_channels, parts[2] if parts[0] == "hgcn" else None)
    if expected is not None:
        ours = [(m.in_features, m.out_features) for m in model.modules() if isinstance(m, torch.nn.Linear)]
        if ours != expected:
            raise SystemExit(f"{name}: layer shapes {ours} differ from make_allegro_models' {expected}")
    return model, graph, source


def _build(name, in_channels, dtype):
    parts = name.split("_")
    if parts[0] == "fnn":
        return FNN(in_channels), "-", "-"
    if parts[0] == "hgcn":
        form, config = parts[1], parts[2]
        hyperedges, weights, source = load_hypergraph(config)
        left, right = hypergraph_factors(hyperedges, weights)
        g = left @ right
        prop = propagation(form, g=g, left=left, right=right, dtype=dtype)
        desc = (f"hypergraph {config}, {len(hyperedges)} hyperedges, nnz G {np.count_nonzero(g)}, "
                f"nnz L+R {np.count_nonzero(left) + np.count_nonzero(right)}")
        return GraphNet(prop, in_channels), desc, source
    if parts[0] == "gcn":
        src, dst, source = load_gcn_edges()
        g = gcn_matrix(src, dst)
        prop = propagation(parts[1], g=g, gcn_edges=(src, dst), dtype=dtype)
        desc = f"GCN graph, {len(src)} directed edges, nnz G {np.count_nonzero(g)}"
        return GraphNet(prop, in_channels), desc, source
    raise ValueError(name)


# ----------------------------------------------------------------------------------------------
# Measurement, in the child process

def vm_status(key):
    with open("/proc/self/status") as f:
        for line in f:
            if line.startswith(key + ":"):
                return int(line.split()[1]) / 1024.0  # kB -> MiB
    return None


def blas_library():
    """The BLAS shared object torch actually loaded (the Debian alternative decides it)."""
    with open("/proc/self/maps") as f:
        libs = {line.split()[-1] for line in f if "blas" in line.lower() and ".so" in line}
    return ", ".join(sorted(os.path.basename(l) for l in libs)) or "unknown"


def run_one(args):
    torch.set_num_threads(1)
    torch.manual_seed(args.seed)
    load_start = os.getloadavg()  # a busy machine (another build) shows here
    rss_import = vm_status("VmRSS")
    model, graph, source = build(args.only, args.channels)
    model.eval()
    params = sum(p.numel() for p in model.parameters())
    reps = args.fnn_reps if args.only == "fnn" else args.reps
    tuned = all(os.environ.get(k) == v for k, v in TUNED_MALLOC_ENV.items())
    rec = {"name": args.only, "malloc": "tuned" if tuned else "default", "graph": graph,
           "graph_source": source, "params": params, "channels": args.channels, "reps": reps,
           "rss_after_import_mib": rss_import, "batches": {}}
    gen = torch.Generator().manual_seed(args.seed + 1)
    with torch.no_grad():
        for b in args.batches:
            x = torch.rand(b, NUM_NODES, args.channels, generator=gen) * 2
            joints = torch.rand(b, NUM_JOINTS, generator=gen) * 2 - 1
            for _ in range(max(2, reps // 10)):  # warm-up: first-call allocation, page faults
                model(x, joints)
            times = []
            cpu0, wall0 = time.process_time(), time.perf_counter()
            for _ in range(reps):
                t0 = time.perf_counter()
                model(x, joints)
                times.append(time.perf_counter() - t0)
            # Our CPU time over wall time: below 1 when other processes took the core from us,
            # a direct sign of a contaminated figure (the load average lags by a minute).
            cpu_share = (time.process_time() - cpu0) / (time.perf_counter() - wall0)
            times.sort()
            med = times[len(times) // 2] if reps % 2 else 0.5 * (times[reps // 2 - 1] + times[reps // 2])
            rec["batches"][str(b)] = {"ms_per_batch": med * 1e3, "ms_per_sample": med * 1e3 / b,
                                      "min_ms_per_batch": times[0] * 1e3, "cpu_share": cpu_share}
    usage = resource.getrusage(resource.RUSAGE_SELF)
    rec["ru_maxrss_mib"] = usage.ru_maxrss / 1024.0  # kB on Linux
    rec["cpu_user_s"], rec["cpu_sys_s"] = usage.ru_utime, usage.ru_stime
    rec["load_average"] = [load_start[0], os.getloadavg()[0]]
    rec["vmhwm_mib"] = vm_status("VmHWM")
    rec["blas"] = blas_library()
    print("RESULT " + json.dumps(rec))


# ----------------------------------------------------------------------------------------------
# Golden check: with the golden weights every form must reproduce the golden outputs (those of
# the HGCN case and of the GCN baseline), which ties these timings to the networks taxel is
# tested against.

def load_safetensors_gz(path):
    # The spiking reference script's reader (it takes .safetensors.gz too).
    sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
    from pytorch_reference import load_safetensors
    return load_safetensors(path)


def load_golden_weights(model, w, conv_key):
    with torch.no_grad():
        for i, conv in enumerate(model.convs, 1):
            conv.weight.copy_(w[conv_key(i, "weight")])
            conv.bias.copy_(w[conv_key(i, "bias")])
        for i, fc in enumerate(list(model.fcs) + [model.out], 1):
            fc.weight.copy_(w[f"fc{i}.weight"])
            fc.bias.copy_(w[f"fc{i}.bias"])


def golden_case(case_dir, forms=None, dtype=torch.float32):
    """One golden case (hgcn_22patches or gcn_allegro_patchgrid) as a dict: cfg, weights (the
    file's tensors, float32), x, joints, expected (float32, as stored), conv_key (weights-file
    key of conv i's 'weight' / 'bias'), graph (a description) and models {form: GraphNet in dtype
    with the golden weights loaded, eval mode}; forms default to all of the case's forms."""
    cfg = json.load(open(os.path.join(case_dir, "config.json")))
    w = load_safetensors_gz(os.path.join(case_dir, "weights.safetensors.gz"))
    x = torch.from_numpy(np.load(os.path.join(case_dir, "input_x.npy")))
    joints = torch.from_numpy(np.load(os.path.join(case_dir, "input_joints.npy")))
    expected = torch.from_numpy(np.load(os.path.join(case_dir, "expected_output.npy")))
    if "hypergraph" in cfg:
        edges = [list(range(a, b)) for a, b in cfg["hypergraph"]["hyperedge_node_ranges"]]
        weights = w["hyperedge_weight"].double().numpy()
        left, right = hypergraph_factors(edges, weights)
        # The ranges and the stored incidence must agree, or we would check a different graph.
        h = np.zeros((NUM_NODES, len(edges)))
        for e, nodes in enumerate(edges):
            h[nodes, e] = 1
        assert np.array_equal(h, w["H"].numpy()), "config ranges disagree with stored H"
        props = {f: propagation(f, g=left @ right, left=left, right=right, dtype=dtype)
                 for f in forms or HGCN_FORMS}
        graph = (f"hypergraph, {len(edges)} hyperedges from config ranges (== stored H), weights "
                 f"{sorted(set(weights.tolist()))}, G = Dv^-1/2 H W Be^-1 H^T Dv^-1/2")
        mod, _ = import_model_script()
        if mod is not None and hasattr(mod, "hyperedge_lists"):
            same = [sorted(e) for e in mod.hyperedge_lists("A")] == edges
            print(f"  make_allegro_models config A {'==' if same else '!='} golden hypergraph")
        conv_key = lambda i, p: f"hconv{i}.{p}"
    else:
        src, dst = cfg["graph"]["edge_index"]
        props = {f: propagation(f, g=gcn_matrix(src, dst), gcn_edges=(src, dst), dtype=dtype)
                 for f in forms or GCN_FORMS}
        graph = (f"GCN graph, {len(src)} directed edges from config edge_index, "
                 f"G = D^-1/2 (A + I) D^-1/2 (PyG gcn_norm, self loops added)")
        mod, _ = import_model_script()
        if mod is not None and hasattr(mod, "gcn_edges"):
            msrc, mdst = mod.gcn_edges()
            n = len(src)
            same = list(msrc[:n]) == list(src) and list(mdst[:n]) == list(dst)
            print(f"  make_allegro_models GCN graph: {len(msrc)} edges, its first {n} "
                  f"{'==' if same else '!='} the golden grid")
        conv_key = lambda i, p: f"gconv{i}.lin.weight" if p == "weight" else f"gconv{i}.bias"
    models = {}
    for form, prop in props.items():
        model = GraphNet(prop, x.shape[2]).to(dtype).eval()
        load_golden_weights(model, w, conv_key)
        models[form] = model
    return {"cfg": cfg, "weights": w, "x": x, "joints": joints, "expected": expected,
            "conv_key": conv_key, "graph": graph, "models": models}


def check_case(case_dir, atol=1e-5):
    """[(case, form, max abs diff, within atol)] for every form of the case's network."""
    case = golden_case(case_dir)
    results = []
    for form, model in case["models"].items():
        with torch.no_grad():
            diff = (model(case["x"], case["joints"]) - case["expected"]).abs().max().item()
        results.append((case["cfg"]["case"], form, diff, diff <= atol))
    return results


def check_golden(path):
    cases = [path] if os.path.exists(os.path.join(path, "config.json")) else [
        os.path.join(path, c) for c in ("hgcn_22patches", "gcn_allegro_patchgrid")
        if os.path.isdir(os.path.join(path, c))]
    if not cases:
        raise SystemExit(f"no golden case under {path}")
    torch.set_num_threads(1)
    print("golden check (atol 1e-5 on the sigmoid output):")
    results = [r for c in cases for r in check_case(c)]
    for case, form, diff, ok in results:
        print(f"  {case:24s} {form:9s} max |diff| = {diff:.2e}  {'OK' if ok else 'FAIL'}")
    return results


# ----------------------------------------------------------------------------------------------
# Driver

def network_names(configs):
    names = [f"hgcn_{f}_{c}" for c in configs for f in HGCN_FORMS]
    return names + [f"gcn_{f}" for f in GCN_FORMS] + ["fnn"]


def run_child(name, malloc, args):
    cmd = [sys.executable, os.path.abspath(__file__), "--only", name, "--reps", str(args.reps),
           "--fnn-reps", str(args.fnn_reps), "--channels", str(args.channels),
           "--seed", str(args.seed), "--batches", *map(str, args.batches)]
    # Linux carries a process's peak RSS across fork and exec, so a child started directly by
    # this (torch-loaded, golden-checked) process would report at least our own peak as its
    # ru_maxrss. A fresh process only starts from zero when forked by a small one: let sh fork it.
    cmd = ["/bin/sh", "-c", '"$@" & wait $!', "sh"] + cmd
    env = dict(os.environ)
    for k in TUNED_MALLOC_ENV:
        env.pop(k, None)
    if malloc == "tuned":
        env.update(TUNED_MALLOC_ENV)
    proc = subprocess.run(cmd, capture_output=True, text=True, env=env)
    for line in proc.stdout.splitlines():
        if line.startswith("RESULT "):
            return json.loads(line[len("RESULT "):])
    tail = (proc.stderr.strip().splitlines() or ["no output"])[-1]
    return {"name": name, "malloc": malloc, "error": f"exit {proc.returncode}: {tail}"}


def min_cpu_share(r):
    return min(b["cpu_share"] for b in r["batches"].values())


def print_table(results, batches):
    cols = [f"B={b} ms" for b in batches] + [f"B={batches[-1]} ms/sample"]
    head = f"{'network':20s} {'malloc':7s} {'params':>11s} " + " ".join(f"{c:>14s}" for c in cols) + \
           f" {'maxrss MiB':>10s} {'VmHWM MiB':>9s} {'import MiB':>10s} {'cpu %':>5s}"
    print(head)
    print("-" * len(head))
    for r in results:
        if "error" in r:
            print(f"{r['name']:20s} {r['malloc']:7s} ERROR {r['error']}")
            continue
        cells = [r["batches"][str(b)]["ms_per_batch"] for b in batches]
        cells.append(r["batches"][str(batches[-1])]["ms_per_sample"])
        print(f"{r['name']:20s} {r['malloc']:7s} {r['params']:>11,d} " + " ".join(f"{c:>14.3f}" for c in cells) +
              f" {r['ru_maxrss_mib']:>10.1f} {r['vmhwm_mib']:>9.1f} {r['rss_after_import_mib']:>10.1f}"
              f" {100 * min_cpu_share(r):>5.0f}")
    print("(maxrss: getrusage ru_maxrss; VmHWM: /proc/self/status; import: VmRSS after importing torch;\n"
          " cpu %: the process's CPU time over wall time while timing, lowest batch size)")
    sources = sorted({(r["graph"], r["graph_source"]) for r in results if r.get("graph", "-") != "-"})
    if sources:
        print("\ngraphs:")
    for graph, source in sources:
        print(f"  {graph}: {source}")


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--config", nargs="+", default=["A"], choices=list("ABCDE"),
                    help="hypergraph configuration(s) for HGCN; all but A need scripts/make_allegro_models.py")
    ap.add_argument("--reps", type=int, default=50, help="timed repetitions per batch size (graph nets)")
    ap.add_argument("--fnn-reps", type=int, default=10, help="timed repetitions per batch size (FNN)")
    ap.add_argument("--batches", type=int, nargs="+", default=[1, 16])
    ap.add_argument("--channels", type=int, default=6, help="input features per taxel (6 = Tac+Pos)")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--networks", nargs="+", help="subset of networks to time (default: all)")
    ap.add_argument("--malloc", choices=["default", "tuned", "both"], default="both",
                    help="glibc malloc settings of the timed processes (see the module docstring)")
    ap.add_argument("--json", help="write the results here")
    ap.add_argument("--check-golden", metavar="DIR", nargs="?", const=os.path.join(REPO, "..", "shared", "golden"),
                    help="first verify against the golden cases in DIR (a golden root or one case)")
    ap.add_argument("--check-only", action="store_true", help="stop after the golden check")
    ap.add_argument("--only", help=argparse.SUPPRESS)  # child mode: time one network, print RESULT
    args = ap.parse_args()

    if args.only:
        return run_one(args)

    report = {"torch": torch.__version__, "threads": 1, "dtype": "float32"}
    if args.check_golden:
        golden = check_golden(args.check_golden)
        report["golden"] = [{"case": c, "form": f, "max_abs_diff": d, "ok": ok} for c, f, d, ok in golden]
        if not all(ok for *_, ok in golden):
            print("golden check FAILED: not timing a network that computes something else")
            sys.exit(1)
        if args.check_only:
            return
        print()

    names = args.networks or network_names(args.config)
    cpu = next((l.split(":", 1)[1].strip() for l in open("/proc/cpuinfo") if l.startswith("model name")), "?")
    report.update({"cpu": cpu, "load_average_before": os.getloadavg(),
                   "time": time.strftime("%Y-%m-%d %H:%M:%S"), "reps": args.reps, "fnn_reps": args.fnn_reps})
    print(f"PyTorch {torch.__version__}, 1 thread, float32, no_grad; {cpu}; "
          f"load average {report['load_average_before'][0]:.2f}; median of {args.reps} "
          f"(FNN {args.fnn_reps}) after warm-up; one fresh process per network\n")
    results = []
    mallocs = ["default", "tuned"] if args.malloc == "both" else [args.malloc]
    for name in names:
        for malloc in mallocs:
            print(f"  timing {name} ({malloc} malloc) ...", file=sys.stderr, flush=True)
            results.append(run_child(name, malloc, args))
    report["load_average_after"] = os.getloadavg()
    report["blas"] = next((r["blas"] for r in results if "blas" in r), "unknown")
    report["results"] = results
    print_table(results, args.batches)
    print(f"\nBLAS: {report['blas']}; load average after {report['load_average_after'][0]:.2f}")
    busy = [r["name"] + "/" + r["malloc"] for r in results if "error" not in r and min_cpu_share(r) < 0.9]
    if busy:
        print("WARNING: under 90% of a core while timing (other processes running): " + ", ".join(busy))
    if args.json:
        with open(args.json, "w") as f:
            json.dump(report, f, indent=1)
        print(f"wrote {args.json}")


if __name__ == "__main__":
    main()
