#!/usr/bin/env python3
"""Writes the HGCN comparison's Table V (training cost, markdown) from a folder of `taxel train` runs.

  scripts/summarize_hgcn_tables.py RUNS [--taxel-seconds S]

RUNS/cost/<model>/summary.json are taxel's cost runs (2 epochs, one at a time) and
RUNS/pytorch/<model>.json the PyTorch reference's (bench/pytorch_hgcn_training.py), if present.
Tables III and IV (accuracy) are the sweeps' own: `scripts/hand_tables.sh collect`.
"""
import argparse
import glob
import json
import math
import os
import sys


def mean_std(values):
    n = len(values)
    if n == 0:
        return float("nan"), float("nan")
    m = sum(values) / n
    sd = math.sqrt(sum((v - m) ** 2 for v in values) / (n - 1)) if n > 1 else 0.0
    return m, sd


def main():
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("runs")
    parser.add_argument("--taxel-seconds", type=int, default=None)
    args = parser.parse_args()
    root = args.runs
    out = []
    out.append("Table V (training cost per epoch over the training frames, one run at a time: batch 32 on 1 "
               "thread; the FNN at batch 128 on 2 threads. taxel: the mean of 2 epochs; PyTorch: 1 epoch after a "
               "warm-up one, with its tuned allocator, its FNN epoch scaled from 640 frames):")
    out.append("")
    out.append("| model | taxel s/epoch | taxel peak RSS (MB) | PyTorch s/epoch | PyTorch peak RSS (MB) | "
               "PyTorch / taxel time |")
    out.append("|---|---|---|---|---|---|")
    for model in ["hgcn_%s_tacpos" % h for h in "ABCDE"] + ["hgcn_A_tac", "hgcn_A_pos", "gcn_tac", "gcn_pos",
                                                              "gcn_tacpos", "fnn_tac", "fnn_pos", "fnn_tacpos"]:
        cost_path = os.path.join(root, "cost", model, "summary.json")
        runs = []
        if os.path.exists(cost_path):
            with open(cost_path) as f:
                runs = [json.load(f)]
        seconds = [r["mean_train_seconds_per_epoch"] for r in runs]
        rss = [r["peak_rss_mb"] for r in runs]
        torch_path = os.path.join(root, "pytorch", model + ".json")
        t_sec = t_rss = None
        if os.path.exists(torch_path) and os.path.getsize(torch_path) > 0:
            with open(torch_path) as f:
                lines = [l for l in f.read().splitlines() if l.strip().startswith("{")]
            if lines:
                record = json.loads(lines[-1])
                t_sec = record.get("seconds_per_epoch")
                t_rss = record.get("peak_rss_mb")
        ts = mean_std(seconds)[0] if seconds else float("nan")
        out.append("| %s | %s | %s | %s | %s | %s |" % (
            model, "%.2f" % ts if seconds else "n/a", "%.0f" % max(rss) if rss else "n/a",
            "%.2f" % t_sec if t_sec else "n/a", "%.0f" % t_rss if t_rss else "n/a",
            "%.1fx" % (t_sec / ts) if t_sec and seconds else "n/a"))
    if args.taxel_seconds is not None:
        out.append("")
        out.append("taxel's training runs took %d s (%.1f min) of wall time in this invocation (runs found done "
                   "are only resumed, so a second invocation counts little)." %
                   (args.taxel_seconds, args.taxel_seconds / 60.0))
    print("\n".join(out))


if __name__ == "__main__":
    main()
