#!/usr/bin/env python3
"""PyTorch autograd gradients of the golden HGCN and GCN cases, for an opt-in C++ gradient test.

    /usr/bin/python3 bench/pytorch_hgcn_gradients.py --out /tmp/golden_grads
        [--golden ../shared/golden] [--case hgcn_22patches gcn_allegro_patchgrid]
    /usr/bin/python3 bench/pytorch_hgcn_gradients.py --case hgcn_22patches --out FILE.safetensors

writes /tmp/golden_grads/hgcn_22patches.safetensors and .../gcn_allegro_patchgrid.safetensors
(or, for one case and an --out ending in .safetensors, that file). Needs Debian's python3-torch
and python3-numpy (/usr/bin/python3); a few seconds. Nothing in the build runs it.

For each case (GOLDEN/<case>: config.json, weights.safetensors.gz, input_x.npy [4,384,6],
input_joints.npy [4,16], expected_output.npy [4,5]) the network is bench/pytorch_hgcn_reference.py's
GraphNet (imported, not copied) with the golden weights, dense operator G:
  hgcn_22patches         5 x hypergraph conv, G = Dv^-1/2 H W Be^-1 H^T Dv^-1/2 (SYMMETRIC; the
                         22 patch hyperedges of the config, W = I)
  gcn_allegro_patchgrid  5 x GCNConv, G = D^-1/2 (A + I) D^-1/2 over the config's 1168 edges
each conv  X' = relu(G (X Theta^T) + b), Theta = <conv>.weight [out, in] (nn.Linear layout, applied
before G, bias after G); channels 6->14, 14->28, 28->56 pool 2, 28->112 pool 4, 28->112 pool 16
(feature max pools: kernel = stride = ratio over consecutive features, after the relu); node-major
flatten (index = node*7 + f) -> 2688, concat joints -> 2704; fc1 2704->1536 relu pool 2, fc2
768->384 relu pool 2, fc3 192->96 relu pool 2, fc4 48->5, sigmoid.

Steps: (1) the forward in float32 and in float64 against expected_output.npy (max abs diff
printed); (2) in float64 (weights and inputs converted to double, so the gradients are an exact
reference for a float32 implementation to within about 1e-5 relative), loss = BCELoss, mean over
the 4 x 5 outputs, against the fixed targets t[b][j] = float((b + j) % 2); loss.backward();
(3) checks: a directional finite difference of the loss along a random direction of all
parameters and both inputs against the autograd gradient; the same gradients through a second
operator form (factored G = L R for HGCN, PyG's scatter message passing for GCN); margins of the
kinks (smallest |pre-activation| of any relu, smallest gap between the largest and the second
largest value of any max-pool group whose maximum is > 0): a float32 implementation whose rounding
moved a value across one of these would take a different branch and a different gradient.

Output: a safetensors file, F32 little endian (computed in float64, rounded once), tensors:
  <weights-file key>   the loss gradient of that parameter, same name and layout as the weights
                       file: hconvN.weight [out,in] / gconvN.lin.weight [out,in], hconvN.bias /
                       gconvN.bias [out], fcN.weight [out,in], fcN.bias [out] (not H or
                       hyperedge_weight, which are not parameters)
  grad_input.x         [4,384,6]  d loss / d input_x
  grad_input.joints    [4,16]     d loss / d input_joints
  loss                 [1]
  output               [4,5]      the float64 forward's sigmoid output
  targets              [4,5]      t[b][j] = (b + j) % 2
and __metadata__ (strings) describing the case, the loss and the checks.
"""
import argparse
import json
import os
import sys

sys.dont_write_bytecode = True  # leave no __pycache__ in bench/
sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import pytorch_hgcn_reference as ref  # noqa: E402  (imports torch; exits with a hint without it)

np, torch = ref.np, ref.torch

CASES = ("hgcn_22patches", "gcn_allegro_patchgrid")
CROSS_FORM = {"hgcn_22patches": "factored", "gcn_allegro_patchgrid": "scatter"}


def write_safetensors(path, tensors, metadata=None):
    """tensors: {name: float array}, written F32 little endian in the given order."""
    header, blobs, offset = {}, [], 0
    if metadata:
        header["__metadata__"] = {str(k): str(v) for k, v in metadata.items()}
    for name, a in tensors.items():
        a = np.ascontiguousarray(np.asarray(a, dtype="<f4"))
        blob = a.tobytes()
        header[name] = {"dtype": "F32", "shape": list(a.shape), "data_offsets": [offset, offset + len(blob)]}
        blobs.append(blob)
        offset += len(blob)
    text = json.dumps(header, separators=(",", ":")).encode()
    text += b" " * (-len(text) % 8)  # pad with spaces so that the data starts 8-byte aligned
    os.makedirs(os.path.dirname(os.path.abspath(path)), exist_ok=True)
    with open(path, "wb") as f:
        f.write(len(text).to_bytes(8, "little"))
        f.write(text)
        for blob in blobs:
            f.write(blob)


def named_parameters(model, conv_key):
    """[(weights-file key, parameter)] of a GraphNet loaded from a golden case."""
    out = []
    for i, conv in enumerate(model.convs, 1):
        out += [(conv_key(i, "weight"), conv.weight), (conv_key(i, "bias"), conv.bias)]
    for i, fc in enumerate(list(model.fcs) + [model.out], 1):
        out += [(f"fc{i}.weight", fc.weight), (f"fc{i}.bias", fc.bias)]
    assert len(out) == len(list(model.parameters()))
    return out


def targets(batch, dtype=torch.float64):
    return torch.tensor([[float((b + j) % 2) for j in range(ref.NUM_OUT)] for b in range(batch)],
                        dtype=dtype)


def loss_and_grads(model, conv_key, x, joints, trace=None):
    """(loss, output, {key: grad}, grad x, grad joints), in the model's dtype."""
    model.zero_grad(set_to_none=True)
    x = x.detach().clone().requires_grad_(True)
    joints = joints.detach().clone().requires_grad_(True)
    out = model(x, joints, trace=trace)
    loss = torch.nn.BCELoss()(out, targets(x.shape[0], out.dtype))
    loss.backward()
    grads = {k: p.grad.detach().clone() for k, p in named_parameters(model, conv_key)}
    return loss.detach(), out.detach(), grads, x.grad.detach(), joints.grad.detach()


def directional_check(model, conv_key, x, joints, grads, gx, gj, eps=1e-6, seed=0):
    """(finite difference, autograd) of d loss / d eps along a random unit-scale direction."""
    gen = torch.Generator().manual_seed(seed)
    params = named_parameters(model, conv_key)
    dirs = {k: torch.randn(p.shape, generator=gen, dtype=torch.float64) for k, p in params}
    dx = torch.randn(x.shape, generator=gen, dtype=torch.float64)
    dj = torch.randn(joints.shape, generator=gen, dtype=torch.float64)
    analytic = sum((grads[k] * dirs[k]).sum() for k, _ in params) + (gx * dx).sum() + (gj * dj).sum()
    t = targets(x.shape[0])

    def loss_at(s):
        with torch.no_grad():
            for k, p in params:
                p.add_(dirs[k], alpha=s)
            v = torch.nn.BCELoss()(model(x + s * dx, joints + s * dj), t).item()
            for k, p in params:
                p.sub_(dirs[k], alpha=s)
        return v

    return (loss_at(eps) - loss_at(-eps)) / (2 * eps), analytic.item()


def kink_margins(trace):
    """{layer: (min |pre-activation|, min top-1 minus top-2 gap of pool groups with max > 0)}."""
    out = {}
    for name, z, k in trace:
        z = z.detach()
        relu_margin = z.abs().min().item()
        if k > 1:
            g = torch.relu(z).reshape(*z.shape[:-1], -1, k)
            top = g.topk(2, dim=-1).values
            live = top[..., 0] > 0
            gap = (top[..., 0] - top[..., 1])[live]
            pool_margin = gap.min().item() if gap.numel() else float("inf")
        else:
            pool_margin = None
        out[name] = (relu_margin, pool_margin)
    return out


def rel_diff(a, b):
    """max |a - b| / max |b| (b the reference)."""
    scale = b.abs().max().item()
    return (a - b).abs().max().item() / (scale if scale > 0 else 1.0)


def layer_list(case):
    cfg = case["cfg"]
    kind = "hypergraph conv (SYMMETRIC)" if "hypergraph" in cfg else "GCNConv (self loops, symmetric)"
    rows, w = [], case["weights"]
    for i, k in enumerate(ref.CONV_POOLS, 1):
        shape = list(w[case["conv_key"](i, "weight")].shape)
        rows.append(f"{case['conv_key'](i, 'weight').rsplit('.weight', 1)[0]}: {kind} "
                    f"{shape[1]}->{shape[0]} relu" + (f", featmaxpool {k} -> {shape[0] // k}" if k > 1 else ""))
    rows.append("flatten node-major (node*7 + f) -> 2688, concat joints -> 2704")
    for i in range(1, 5):
        o, n = w[f"fc{i}.weight"].shape
        rows.append(f"fc{i}: linear {n}->{o}" + (" relu, maxpool 2" if i < 4 else ", sigmoid"))
    return rows


def run_case(case_dir, out_path):
    name = os.path.basename(os.path.normpath(case_dir))
    print(f"{name}:")
    c32 = ref.golden_case(case_dir, forms=["dense"], dtype=torch.float32)
    c64 = ref.golden_case(case_dir, forms=["dense", CROSS_FORM[name]], dtype=torch.float64)
    expected = c32["expected"].double()
    with torch.no_grad():
        d32 = (c32["models"]["dense"](c32["x"], c32["joints"]).double() - expected).abs().max().item()
    x64, j64 = c64["x"].double(), c64["joints"].double()
    with torch.no_grad():
        d64 = (c64["models"]["dense"](x64, j64) - expected).abs().max().item()
    print(f"  graph: {c64['graph']}")
    for row in layer_list(c64):
        print(f"    {row}")
    print(f"  forward vs expected_output.npy: max |diff| float32 {d32:.3e}, float64 {d64:.3e}")

    model, conv_key = c64["models"]["dense"], c64["conv_key"]
    trace = []
    loss, output, grads, gx, gj = loss_and_grads(model, conv_key, x64, j64, trace)
    fd, an = directional_check(model, conv_key, x64, j64, grads, gx, gj)
    alt = CROSS_FORM[name]
    _, _, grads_alt, gx_alt, gj_alt = loss_and_grads(c64["models"][alt], conv_key, x64, j64)
    cross = max([rel_diff(grads_alt[k], grads[k]) for k in grads] + [rel_diff(gx_alt, gx), rel_diff(gj_alt, gj)])
    # What a float32 implementation can reach: PyTorch's own float32 gradients against these.
    l32, _, g32, gx32, gj32 = loss_and_grads(c32["models"]["dense"], conv_key, c32["x"], c32["joints"])
    f32_rel = {k: rel_diff(g32[k].double(), grads[k]) for k in grads}
    f32_rel["grad_input.x"] = rel_diff(gx32.double(), gx)
    f32_rel["grad_input.joints"] = rel_diff(gj32.double(), gj)
    f32_loss = abs(l32.item() - loss.item())
    margins = kink_margins(trace)
    relu_min = min(m[0] for m in margins.values())
    pool_min = min(m[1] for m in margins.values() if m[1] is not None)
    print(f"  loss (BCE, mean over 4 x 5, t[b][j] = (b + j) % 2) = {loss.item():.12f}")
    print(f"  directional derivative: finite difference {fd:.10e}, autograd {an:.10e}, "
          f"rel diff {abs(fd - an) / abs(an):.2e}")
    print(f"  gradients via the {alt} form vs dense: max rel diff (per tensor, to its max |g|) {cross:.2e}")
    worst = max(f32_rel, key=f32_rel.get)
    print(f"  PyTorch float32 vs these float64 gradients: |loss diff| {f32_loss:.2e}; max |g32 - g64| / "
          f"max |g64| per tensor: worst {worst} {f32_rel[worst]:.2e}, median "
          f"{float(np.median(list(f32_rel.values()))):.2e}")
    print("  kink margins (float64 forward): layer  min|pre-relu|  min pool top1-top2 gap (max > 0)")
    for layer, (rm, pm) in margins.items():
        print(f"    {layer:6s} {rm:.3e}  {'-' if pm is None else f'{pm:.3e}'}")
    print("  largest |grad| per tensor: " + ", ".join(
        f"{k} {g.abs().max().item():.2e}" for k, g in list(grads.items()) + [("x", gx), ("joints", gj)]))

    tensors = {k: g.numpy() for k, g in grads.items()}
    tensors["grad_input.x"] = gx.numpy()
    tensors["grad_input.joints"] = gj.numpy()
    tensors["loss"] = np.array([loss.item()])
    tensors["output"] = output.numpy()
    tensors["targets"] = targets(x64.shape[0]).numpy()
    metadata = {
        "case": name,
        "made_by": "bench/pytorch_hgcn_gradients.py (GraphNet of bench/pytorch_hgcn_reference.py, dense G)",
        "torch": torch.__version__,
        "computed_in": "float64 (weights and inputs converted), stored F32",
        "loss": "torch.nn.BCELoss() mean over the [4,5] sigmoid outputs; targets t[b][j] = float((b + j) % 2)",
        "loss_float64": repr(loss.item()),
        "param_grads": "named by the weights-file keys, same layout ([out,in] weights)",
        "conv": "X' = relu(G (X W^T) + b), W = <conv>.weight [out,in]",
        "graph": c64["graph"],
        "forward_max_abs_diff_vs_expected": json.dumps({"float32": d32, "float64": d64}),
        "directional_check": json.dumps({"finite_difference": fd, "autograd": an}),
        f"cross_check_{alt}_max_rel_diff": repr(cross),
        "pytorch_float32_grad_rel_diff": json.dumps(f32_rel),
        "kink_margins": json.dumps(margins),
    }
    write_safetensors(out_path, tensors, metadata)
    print(f"  wrote {out_path} ({os.path.getsize(out_path):,} bytes, {len(tensors)} tensors)\n")
    return {"case": name, "loss": loss.item(), "forward_diff_f32": d32, "forward_diff_f64": d64,
            "fd": fd, "autograd": an, "cross": cross, "f32_rel": max(f32_rel.values()), "relu_margin": relu_min, "pool_margin": pool_min,
            "out": out_path}


def main():
    here = os.path.dirname(os.path.abspath(__file__))
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--golden", default=os.path.normpath(os.path.join(here, "..", "..", "shared", "golden")),
                    help="golden root (default ../shared/golden beside the repository)")
    ap.add_argument("--case", nargs="+", default=list(CASES), choices=list(CASES))
    ap.add_argument("--out", required=True,
                    help="output directory (one <case>.safetensors each), or a .safetensors file for one case")
    args = ap.parse_args()
    torch.set_num_threads(1)
    if args.out.endswith(".safetensors"):
        if len(args.case) != 1:
            raise SystemExit("--out FILE.safetensors needs exactly one --case")
        paths = [args.out]
    else:
        paths = [os.path.join(args.out, f"{c}.safetensors") for c in args.case]
    results = [run_case(os.path.join(args.golden, c), p) for c, p in zip(args.case, paths)]
    for r in results:
        print(f"{r['case']}: loss {r['loss']:.9f}, forward |diff| f32 {r['forward_diff_f32']:.2e} "
              f"f64 {r['forward_diff_f64']:.2e}, float32 grads within {r['f32_rel']:.1e} rel, min relu margin {r['relu_margin']:.2e}, "
              f"min pool gap {r['pool_margin']:.2e} -> {r['out']}")


if __name__ == "__main__":
    main()
