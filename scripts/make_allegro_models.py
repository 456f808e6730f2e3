#!/usr/bin/env python3
"""Writes the Allegro Hand + uSkin sensor layout and the HGCN / GCN / FNN model files in models/.

    python3 scripts/make_allegro_models.py [--kinematics FILE] [--out DIR]

Also a module: a PyTorch script can `import make_allegro_models as am` (with scripts/ on its path)
and build the same networks from am.patches(), am.positions(), am.hyperedge_lists(config),
am.gcn_edges() and am.network(arch, channels, config), so both sides share one definition.

The HGCN seed does not say where the 22 uSkin patches sit, so the placement below is ours
(approximate): every patch is on the side a digit closes towards, which is +x of every link
frame (a positive flexion about +y turns the link's +z towards +x) and +x of the palm frame.
"""
import argparse
import json
import math
import os
import textwrap

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
KINEMATICS = os.path.join(ROOT, "..", "shared", "sensors", "allegro_hand_v4_right.json")
SENSOR_FILE = "allegro_hand_uskin.sensor.pbtxt"
PITCH = 0.0047       # uSkin taxel pitch (a 4 x 4 patch is about 19 mm square)
TIP_RADIUS = 0.012   # fingertip spheres of the URDF
FEATURES = {"tac": 3, "pos": 3, "tacpos": 6}  # channels per taxel of each feature set
# The data-folder fields (taxel simulate's layout) that make x, joined per taxel.
FIELDS = {"tac": ["tactile"], "pos": ["positions"], "tacpos": ["tactile", "positions"]}
FEATURE_TEXT = {"tac": "Tac: 3 force axes per taxel", "pos": "Pos: 3 taxel coordinates in the hand "
                "(palm) frame", "tacpos": "Tac+Pos: the 3 force axes then the 3 coordinates per taxel"}
CONFIGS = "ABCDE"

# Patch table, in the fixed node order of the golden cases: 4 fingertips of 4 x 6, then 18
# patches of 4 x 4 (11 phalanges, 7 palm). Rows run proximal -> distal along a link (+z) and
# top -> bottom on the palm (-z); columns run along -y. A palm entry gives its centre (y, z).
DIGITS = ("index", "middle", "ring")
PATCH_TABLE = ([(d + "_tip", "link_%d_tip" % (4 * i + 3)) for i, d in enumerate(DIGITS)]
               + [("thumb_tip", "link_15_tip")]
               + [(d + part, "link_%d" % (4 * i + k)) for i, d in enumerate(DIGITS)
                  for k, part in ((1, "_proximal"), (2, "_middle"), (3, "_distal"))]
               + [("thumb_proximal", "link_14"), ("thumb_distal", "link_15")]
               # upper row under index / middle / ring, middle row below it, and a thenar patch
               # at the lower index side, where the thumb leaves the palm
               + [("palm_%d" % k, (y, z)) for k, (y, z) in enumerate(
                   [(0.0435, -0.014), (0.0, -0.014), (-0.0435, -0.014),
                    (0.0435, -0.040), (0.0, -0.040), (-0.0435, -0.040), (0.0435, -0.066)])])


class Patch:
    def __init__(self, name, where, start, rows, cols):
        self.name, self.where, self.start, self.rows, self.cols = name, where, start, rows, cols
        self.taxels = list(range(start, start + rows * cols))

    def at(self, r, c):
        return self.start + r * self.cols + c

    def side(self, s):
        """Border taxels: s = 'row0', 'row3', 'col0' or 'col3' (every grid has 4 rows)."""
        k = int(s[3:])
        if s.startswith("row"):
            return [self.at(k, c) for c in range(self.cols)]
        return [self.at(r, k) for r in range(self.rows)]


def patches():
    out, start = [], 0
    for name, where in PATCH_TABLE:
        rows, cols = (4, 6) if name.endswith("_tip") else (4, 4)
        out.append(Patch(name, where, start, rows, cols))
        start += rows * cols
    assert start == 384
    return out


def patch_by_name():
    return {p.name: p for p in patches()}


# ---- forward kinematics ------------------------------------------------------------------

def _apply(m, v):
    return [sum(m[i][k] * v[k] for k in range(3)) for i in range(3)]


def _mul(a, b):
    return [list(row) for row in zip(*(_apply(a, col) for col in zip(*b)))]


def _rot(axis, angle):
    n = math.sqrt(sum(a * a for a in axis))
    x, y, z = (a / n for a in axis)
    c, s, t = math.cos(angle), math.sin(angle), 1 - math.cos(angle)
    return [[t * x * x + c, t * x * y - s * z, t * x * z + s * y],
            [t * x * y + s * z, t * y * y + c, t * y * z - s * x],
            [t * x * z - s * y, t * y * z + s * x, t * z * z + c]]


def link_frames(q=None, kinematics=KINEMATICS):
    """Pose (R, t) of every link in the palm frame at joint angles q (16, driver order; default
    0). Zero is outside joint 12's limits [0.263, 1.396]; the sensor file still uses it."""
    with open(kinematics) as f:
        kin = json.load(f)
    q = q or [0.0] * 16
    frames = {"palm_link": ([[1, 0, 0], [0, 1, 0], [0, 0, 1]], [0.0, 0.0, 0.0])}
    joints = [(j, q[i]) for i, j in enumerate(kin["joints"])] + [(j, 0.0) for j in kin["fixed"]]
    for j, angle in joints:  # the file lists parents before children
        R0, t0 = frames[j["parent"]]
        roll, pitch, yaw = j.get("rpy", (0, 0, 0))
        fixed = _mul(_rot((0, 0, 1), yaw), _mul(_rot((0, 1, 0), pitch), _rot((1, 0, 0), roll)))
        R = _mul(R0, _mul(fixed, _rot(j.get("axis", (0, 0, 1)), angle)))
        frames[j["child"]] = (R, [a + b for a, b in zip(t0, _apply(R0, j["xyz"]))])
    boxes = {k: v for k, v in kin["collision_boxes"].items() if isinstance(v, dict)}
    for k in range(4):  # "links 4-7 and 8-11 have the boxes of links 0-3"
        boxes["link_%d" % (k + 4)] = boxes["link_%d" % (k + 8)] = boxes["link_%d" % k]
    return frames, boxes


def _local(p, r, c, boxes):
    """Taxel (r, c) of patch p in its link's frame."""
    if p.name.endswith("_tip"):
        # 4 x 6 on the tip sphere, 4.7 mm of arc apart, centred on the pad: rows climb from the
        # palm side (beta = 0 faces +x; row 0 at -3.7 deg, next to the distal patch) towards the
        # very tip (+z, row 3 at 63.7 deg); columns wrap around the finger, c = 0 on +y.
        d = PITCH / TIP_RADIUS
        beta, alpha = math.radians(30) + (r - 1.5) * d, (c - 2.5) * d
        return [TIP_RADIUS * math.cos(beta) * math.cos(alpha), -TIP_RADIUS * math.sin(alpha),
                TIP_RADIUS * math.sin(beta) * math.cos(alpha)]
    if p.name.startswith("palm"):
        (y, z), box = p.where, boxes["palm_link"]
        return [box["centre"][0] + box["size"][0] / 2, y - (c - 1.5) * PITCH, z - (r - 1.5) * PITCH]
    box = boxes[p.where]  # centred on the +x face of the link's collision box
    return [box["centre"][0] + box["size"][0] / 2, box["centre"][1] - (c - 1.5) * PITCH,
            box["centre"][2] + (r - 1.5) * PITCH]


def positions(q=None, kinematics=KINEMATICS):
    """[(x, y, z)] per taxel in metres, palm frame, rounded to 1 um (what the sensor file holds)."""
    frames, boxes = link_frames(q, kinematics)
    out = []
    for p in patches():
        R, t = frames["palm_link" if p.name.startswith("palm") else p.where]
        for r in range(p.rows):
            for c in range(p.cols):
                w = _apply(R, _local(p, r, c, boxes))
                out.append(tuple(round(a + b, 6) + 0.0 for a, b in zip(w, t)))
    return out


# ---- neighbouring patches, GCN graph --------------------------------------------------------

def neighbour_pairs():
    """Pairs of neighbouring patches with their facing borders: consecutive sensed segments of a
    digit (tip, distal, middle, proximal), each finger's proximal patch and the palm patch at its
    base (across the knuckle; link_0 has no skin), and palm patches side by side or one above the
    other. The thumb is not joined to the palm: three joints away, and at the zero pose it points
    sideways away from the palm face. 4 x 3 + 2 + 8 = 22 pairs."""
    pairs = []
    for k, d in enumerate(DIGITS):
        pairs += [(d + "_tip", "row0", d + "_distal", "row3"),
                  (d + "_distal", "row0", d + "_middle", "row3"),
                  (d + "_middle", "row0", d + "_proximal", "row3"),
                  (d + "_proximal", "row0", "palm_%d" % k, "row0")]
    pairs += [("thumb_tip", "row0", "thumb_distal", "row3"),
              ("thumb_distal", "row0", "thumb_proximal", "row3")]
    pairs += [("palm_%d" % a, "col3", "palm_%d" % b, "col0") for a, b in ((0, 1), (1, 2), (3, 4), (4, 5))]
    pairs += [("palm_%d" % a, "row3", "palm_%d" % b, "row0") for a, b in ((0, 3), (1, 4), (2, 5), (3, 6))]
    return pairs


def gcn_edges(pos=None):
    """(source, target) of the GCN baseline graph: first the golden case's in-patch 4-neighbour
    grid (1168 directed edges), then for every neighbouring pair each taxel of either facing
    border joined to its nearest taxel of the other border (zero pose; ties to the lower index),
    made undirected with duplicates removed, emitted u->v then v->u."""
    pos = pos or positions()
    src, dst = [], []

    def emit(u, v):
        src.extend((u, v))
        dst.extend((v, u))
    for p in patches():
        for r in range(p.rows):
            for c in range(p.cols):
                if c + 1 < p.cols:
                    emit(p.at(r, c), p.at(r, c + 1))
                if r + 1 < p.rows:
                    emit(p.at(r, c), p.at(r + 1, c))
    by_name, seen = patch_by_name(), set()
    for a, sa, b, sb in neighbour_pairs():
        A, B = by_name[a].side(sa), by_name[b].side(sb)
        near = lambda u, others: min(others, key=lambda v: (round(math.dist(pos[u], pos[v]), 9), v))
        for u, v in [(u, near(u, B)) for u in A] + [(near(v, A), v) for v in B]:
            if (u, v) not in seen:
                seen.add((u, v))
                emit(u, v)
    return src, dst


# ---- hypergraphs --------------------------------------------------------------------------

def _he(name, description, taxels=(), patches=()):
    return {"name": name, "description": description, "taxels": list(taxels), "patches": list(patches)}


def _junction(a, sa, b, sb, by_name, what="junction"):
    side = {"row0": "row 0", "row3": "row 3", "col0": "column 0", "col3": "column 3"}
    return _he("%s_%s_%s" % (what, a, b), "%s: %s %s and %s %s, the facing borders" % (
        what, a, side[sa], b, side[sb]),
        taxels=sorted(by_name[a].side(sa) + by_name[b].side(sb)))


def _tip_window(p, r, c):
    return _he("%s_2x2_r%dc%d" % (p.name, r, c), "2x2 window of %s: rows %d-%d, columns %d-%d" % (
        p.name, r, r + 1, c, c + 1),
        taxels=[p.at(r, c), p.at(r, c + 1), p.at(r + 1, c), p.at(r + 1, c + 1)])


def _regions():
    names = [p.name for p in patches()]
    digits = [(d, [n for n in names if n.startswith(d + "_")]) for d in DIGITS + ("thumb",)]
    return ([_he(d, "the %s digit: all its patches" % d, patches=ps) for d, ps in digits]
            + [_he("palm", "the palm: its 7 patches", patches=[n for n in names if n.startswith("palm")])])


HYPERGRAPH_RULES = {
    "A": "One hyperedge per patch, hyperedge e = patch e in patch order: 4 fingertips + 11 "
         "phalanges + 7 palm patches = 22.",
    "B": "A (22) plus one junction hyperedge per pair of neighbouring patches, the union of their "
         "two facing border rows or columns (22 pairs: along each finger tip-distal, "
         "distal-middle, middle-proximal and proximal-palm patch at its base, 4 x 3 = 12; along "
         "the thumb tip-distal and distal-proximal, 2; palm patches side by side or one above "
         "the other, 8). 22 + 22 = 44.",
    "C": "B (44) plus the central 2x2 block (rows 1-2, columns 2-3) of each of the 4 fingertip "
         "grids, where a grasp usually touches. 44 + 4 = 48.",
    "D": "C (48) plus the other 14 overlapping 2x2 windows (stride 1) of each fingertip's 4x6 grid, "
         "so that every tip has all 15 (4 x 14 = 56), plus one hyperedge per hand region: each "
         "digit's patches (index, middle, ring, thumb) and the 7 palm patches (5). "
         "48 + 56 + 5 = 109.",
    "E": "Hand topology: one hyperedge per digit (all its patches; index, middle, ring, thumb: 4), "
         "one for the palm (its 7 patches: 1), and one per knuckle (4): the base row of the "
         "digit's proximal patch with the palm border facing it (index, middle, ring: row 0 of "
         "palm_0, palm_1, palm_2 below them; thumb: column 0, the index-side column, of the "
         "thenar patch palm_6, where the thumb leaves the palm). 4 + 1 + 4 = 9.",
}


def hypergraphs():
    """{config: [hyperedge dict(name, description, taxels, patches)]}, in file order."""
    ps, by_name = patches(), patch_by_name()
    tips = ps[:4]
    a = [_he(p.name, "patch %s (%dx%d)" % (p.name, p.rows, p.cols), patches=[p.name]) for p in ps]
    b = a + [_junction(*pair, by_name) for pair in neighbour_pairs()]
    c = b + [dict(_tip_window(p, 1, 2), description="contact centre of %s: rows 1-2, columns 2-3"
                  % p.name) for p in tips]
    d = c + [_tip_window(p, r, k) for p in tips for r in range(3) for k in range(5)
             if (r, k) != (1, 2)] + _regions()
    e = _regions() + [_junction(f + "_proximal", "row0", "palm_%d" % k, "row0", by_name, "knuckle")
                      for k, f in enumerate(DIGITS)]
    e.append(_junction("thumb_proximal", "row0", "palm_6", "col0", by_name, "knuckle"))
    out = dict(zip(CONFIGS, (a, b, c, d, e)))
    for k, n in zip(CONFIGS, (22, 44, 48, 109, 9)):  # HGCN paper, Table III
        assert len(out[k]) == n, (k, len(out[k]))
    return out


def hyperedge_taxels(he):
    by_name = patch_by_name()
    return sorted(set(he["taxels"]).union(*(by_name[n].taxels for n in he["patches"])))


def hyperedge_lists(config):
    """The hyperedges of config as sorted taxel lists (the incidence matrix's columns)."""
    return [hyperedge_taxels(he) for he in hypergraphs()[config]]


# ---- networks -----------------------------------------------------------------------------

def _tensor(key):
    return {"external": {"key": key}}


class Enum(str):
    """A protobuf enum value: written without quotes."""


def network(arch, channels, config=None):
    """[(name, kind, input or [inputs], params)] for arch 'hgcn' (config A-E), 'gcn' or 'fnn'."""
    layers, prev = [], "x"

    def add(name, kind, params=None, inp=None):
        nonlocal prev
        layers.append((name, kind, inp or prev, params or {}))
        prev = name
    if arch == "fnn":
        add("flat", "flatten")
        width, relu, head = 384 * channels + 16, 1, [(32768, 2), (4096, 2), (1024, 2), (5, 0)]
    else:
        width = channels
        for k, (out, pool) in enumerate([(14, 0), (28, 0), (56, 2), (112, 4), (112, 16)], 1):
            if arch == "hgcn":
                add("hconv%d" % k, "hypergraph_conv", {
                    "hypergraph": config, "in_channels": width, "out_channels": out,
                    "normalization": Enum("SYMMETRIC"), "weight": _tensor("hconv%d.weight" % k),
                    "bias": _tensor("hconv%d.bias" % k)})
            else:
                add("gconv%d" % k, "gcn_conv", {
                    "in_channels": width, "out_channels": out,
                    "weight": _tensor("gconv%d.lin.weight" % k), "bias": _tensor("gconv%d.bias" % k)})
            add("relu%d" % k, "relu")
            width = out
            if pool:
                add("pool%d" % k, "feature_max_pool", {"ratio": pool})
                width //= pool
        add("flat", "flatten")
        width, relu, head = 384 * width + 16, 6, [(1536, 2), (384, 2), (96, 2), (5, 0)]
    add("cat", "concat", inp=["flat", "joints"])
    for k, (out, pool) in enumerate(head, 1):
        add("fc%d" % k, "linear", {"in_features": width, "out_features": out,
                                   "weight": _tensor("fc%d.weight" % k), "bias": _tensor("fc%d.bias" % k)})
        width = out
        if pool:
            add("relu%d" % relu, "relu")
            add("pool%d" % relu, "feature_max_pool", {"ratio": pool})
            width, relu = width // pool, relu + 1
    add("out", "sigmoid")
    return layers


# ---- protobuf text format -----------------------------------------------------------------

def _q(s):
    return '"' + s.replace("\\", "\\\\").replace('"', '\\"') + '"'


def _fmt(v):
    return v if isinstance(v, Enum) else _q(v) if isinstance(v, str) else repr(v)


def _inline(fields):
    """A message on one line: `a: 1 b { c: "d" }`."""
    return " ".join("%s { %s }" % (k, _inline(v)) if isinstance(v, dict) else "%s: %s" % (k, _fmt(v))
                    for k, v in fields.items())


def _numbers(field, values, indent):
    """`field: [a, b, ...]`, wrapped to 100 columns."""
    pad = "  " * indent
    return textwrap.wrap("%s: [%s]" % (field, ", ".join(map(str, values))), 100,
                         initial_indent=pad, subsequent_indent=pad + "  ")


def sensor_text(kinematics=KINEMATICS):
    pos, ps = positions(kinematics=kinematics), patches()
    src, dst = gcn_edges(pos)
    out = [
        "# Allegro Hand v4 (right) with uSkin: the 384-taxel layout of the HGCN seed (4 fingertip",
        "# sensors of 4 x 6, 11 phalanx and 7 palm patches of 4 x 4). Written by",
        "# scripts/make_allegro_models.py; do not edit by hand.",
        "#",
        "# PLACEMENT IS APPROXIMATE: the seed does not give it. Positions are metres in the palm",
        "# frame at the zero joint pose, by forward kinematics of ../shared/sensors/",
        "# allegro_hand_v4_right.json (origin xyz, then Rz(yaw) Ry(pitch) Rx(roll), then the joint",
        "# angle about its axis; joint 12's zero is outside its limits). Taxel pitch 4.7 mm. Every",
        "# patch faces the side the digit closes towards: a positive flexion about +y turns a link's",
        "# +z towards +x, so that is the +x face of each link's collision box and of the palm box.",
        "# - *_tip: on the 12 mm tip sphere (link_3/7/11/15_tip), 4.7 mm of arc apart, centred on",
        "#   the pad 30 deg from the palm normal towards the finger axis: rows climb from the palm",
        "#   side (row 0, next to the distal patch) towards the tip; columns wrap around the finger.",
        "# - *_proximal/_middle/_distal: centred on the +x face of link_1/2/3 (index), 5/6/7",
        "#   (middle), 9/10/11 (ring) and 14/15 (thumb proximal/distal); link_0/4/8/12/13 have none.",
        "# - palm_0..2 under the index, middle and ring fingers (y = +43.5, 0, -43.5 mm,",
        "#   z = -14 mm), palm_3..5 below them (z = -40 mm), palm_6 (thenar) below palm_3",
        "#   (z = -66 mm), all on the palm's +x face (x = 11.1 mm).",
        "# Grids: rows run proximal -> distal along a link (+z), top -> bottom on the palm (-z);",
        "# columns run along -y of the link / palm frame; taxel = start + row * cols + col.",
        "#",
        "# Graph (GCN baseline): the 4-neighbour grid inside every patch, patch by patch, taxel",
        "# (r,c) row-major, right neighbour then lower neighbour, each pair u->v then v->u (1168",
        "# edges, the golden case gcn_allegro_patchgrid); then, for each of the 22 pairs of",
        "# neighbouring patches (the junctions of hypergraph B), every taxel of either facing border",
        "# joined to its nearest taxel of the other border (zero pose, ties to the lower index),",
        "# undirected, duplicates removed, emitted u->v then v->u.",
        'name: "allegro_hand_v4_right_uskin"',
        "num_taxels: %d" % len(pos),
    ]
    out += ["positions { x: %.6f y: %.6f z: %.6f }" % p for p in pos]
    out += ["edges {"] + _numbers("source", src, 1) + _numbers("target", dst, 1) + ["}"]
    for p in ps:
        out += ["patches {", "  name: %s rows: %d cols: %d" % (_q(p.name), p.rows, p.cols)]
        out += _numbers("taxels", p.taxels, 1) + ["}"]
    for config, hes in hypergraphs().items():
        out += ["hypergraphs {", "  name: %s" % _q(config), "  description: %s" % _q(HYPERGRAPH_RULES[config])]
        for he in hes:
            out += ["  hyperedges {", "    name: %s" % _q(he["name"]),
                    "    description: %s" % _q(he["description"])]
            if he["taxels"]:
                out += _numbers("taxels", he["taxels"], 2)
            if he["patches"]:
                out.append("    patches: [%s]" % ", ".join(_q(n) for n in he["patches"]))
            out.append("  }")
        out.append("}")
    return "\n".join(out) + "\n"


def model_text(arch, feature, config=None):
    name = "%s_%s%s" % (arch, config + "_" if config else "", feature)
    channels = FEATURES[feature]
    what = {"hgcn": "HGCN with hypergraph configuration %s of the sensor file" % config,
            "gcn": "GCN baseline: the HGCN network with GCNConv layers over the sensor's graph",
            "fnn": "FNN baseline: fully connected layers on the flattened taxels and joints"}[arch]
    description = ("%s; features %s; plus the 16 joint angles. Outputs 5 independent sigmoid "
                   "(multi-label) shape properties: cuboidal, curved, flat, non-flat, irregular. "
                   "Random weights from `taxel init --seed`, untrained." % (what, FEATURE_TEXT[feature]))
    out = ["# %s. Written by scripts/make_allegro_models.py; do not edit by hand." % name,
           "# Weights: %s.safetensors beside this file, made by `taxel init` (not committed)." % name,
           "ir_version: 2", 'producer: "scripts/make_allegro_models.py"', "name: %s" % _q(name),
           "description: %s" % _q(description), "execution: STATIC",
           "sensor_file: %s" % _q(SENSOR_FILE), "weights_file: %s" % _q(name + ".safetensors"),
           'inputs { name: "x" taxels: 384 channels: %d kind: REAL_VALUES %s }'
           % (channels, " ".join("fields: %s" % _q(f) for f in FIELDS[feature])),
           'inputs { name: "joints" features: 16 kind: REAL_VALUES }']
    for lname, kind, inp, params in network(arch, channels, config):
        head = "name: %s " % _q(lname) + " ".join(
            ("inputs: %s" % _q(i) for i in inp) if isinstance(inp, list) else ["input: %s" % _q(inp)])
        scalars = {k: v for k, v in params.items() if not isinstance(v, dict)}
        tensors = [_inline({k: v}) for k, v in params.items() if isinstance(v, dict)]
        if not tensors:  # a parameterless or one-scalar layer fits on one line
            out.append("layers { %s %s { %s } }" % (head, kind, _inline(scalars)) if scalars
                       else "layers { %s %s {} }" % (head, kind))
            continue
        out += ["layers {", "  " + head, "  %s {" % kind, "    " + _inline(scalars)]
        out += ["    " + t for t in tensors] + ["  }", "}"]
    out.append('output: "out"')
    return name, "\n".join(out) + "\n"


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--kinematics", default=KINEMATICS)
    ap.add_argument("--out", default=os.path.join(ROOT, "models"))
    args = ap.parse_args()
    files = {SENSOR_FILE: sensor_text(args.kinematics)}
    for arch, config in [("hgcn", c) for c in CONFIGS] + [("gcn", None), ("fnn", None)]:
        for feature in FEATURES:
            name, text = model_text(arch, feature, config)
            files[name + ".pbtxt"] = text
    for fname, text in files.items():
        with open(os.path.join(args.out, fname), "w") as f:
            f.write(text)
    src, _ = gcn_edges(positions(kinematics=args.kinematics))
    print("wrote %d files to %s" % (len(files), args.out))
    print("gcn graph: %d directed edges (1168 in-patch + %d across patches)" % (len(src), len(src) - 1168))
    for config in CONFIGS:
        lists = hyperedge_lists(config)
        covered = set().union(*lists)
        print("hypergraph %s: %3d hyperedges, %4d incidence nonzeros, %3d taxels in no hyperedge"
              % (config, len(lists), sum(map(len, lists)), 384 - len(covered)))


if __name__ == "__main__":
    main()
