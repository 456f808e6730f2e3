#!/usr/bin/env python3
"""The hand tables beside the HGCN paper's (Markdown), from the sweeps scripts/hand_tables.sh ran.

  scripts/hand_tables_report.py [RUNS=runs/hand]

RUNS/<model>/model-seed<S>/summary.json are the runs. For each model: the final epoch's figures
(a fixed epoch count: nothing chosen on the test split), the validation-chosen epoch's (chosen on
whole training grasps held out) and the test-chosen best exact match, mean +- sample standard
deviation over the finished seeds, beside the paper's detection rate. Models whose runs are not
finished are listed with their progress.
"""
import json
import math
import os
import sys

# The HGCN paper's Tables III and IV (detection rate, %) and V (GPU memory MB, s per epoch).
PAPER_DETECTION = {
    "hgcn_A_tacpos": 96.61, "hgcn_B_tacpos": 96.28, "hgcn_C_tacpos": 95.99, "hgcn_D_tacpos": 94.88,
    "hgcn_E_tacpos": 92.11, "hgcn_A_tac": 94.60, "hgcn_A_pos": 92.5, "gcn_tac": 94.42, "gcn_pos": 91.86,
    "gcn_tacpos": 95.37, "fnn_tac": 89.53, "fnn_pos": 92.84, "fnn_tacpos": 86.98,
}
PAPER_COST = {
    "hgcn_A_tac": (732, 1.93), "hgcn_A_pos": (727, 1.96), "hgcn_A_tacpos": (719, 2.01),
    "gcn_tac": (1162, 2.59), "gcn_pos": (1148, 2.59), "gcn_tacpos": (1204, 2.69),
    "fnn_tac": (2670, 3.14), "fnn_pos": (2673, 3.13), "fnn_tacpos": (3388, 3.62),
}
TABLE_III = ["hgcn_%s_tacpos" % h for h in "ABCDE"]
TABLE_IV = ["hgcn_A_tac", "hgcn_A_pos", "hgcn_A_tacpos", "gcn_tac", "gcn_pos", "gcn_tacpos",
            "fnn_tac", "fnn_pos", "fnn_tacpos"]


def mean_std(values):
    n = len(values)
    m = sum(values) / n
    sd = math.sqrt(sum((v - m) ** 2 for v in values) / (n - 1)) if n > 1 else 0.0
    return "%.2f +- %.2f" % (m, sd)


def load(runs, model):
    """The finished runs (summary.json) and each unfinished run's epochs done of the sweep's."""
    sweep_path = os.path.join(runs, model, "sweep.json")
    if not os.path.exists(sweep_path):
        return [], []
    with open(sweep_path) as f:
        sweep = json.load(f)
    epochs = sweep["common"]["epochs"]
    first = sweep["common"].get("seed", 0)
    done, progress = [], []
    for seed in range(first, first + sweep["seeds"]):
        run = os.path.join(runs, model, "model-seed%d" % seed)
        summary = os.path.join(run, "summary.json")
        record = None
        if os.path.exists(summary):
            with open(summary) as f:
                record = json.load(f)
        if record is not None and record["epochs"] == epochs:
            done.append(record)
        else:
            lines = 0
            if os.path.exists(os.path.join(run, "metrics.csv")):
                with open(os.path.join(run, "metrics.csv")) as f:
                    lines = max(0, sum(1 for _ in f) - 1)
            progress.append("%s %d/%d" % (os.path.basename(run), lines, epochs))
    return done, progress


def row(model, done):
    pct = lambda path: [100 * r[path[0]][path[1]][path[2]] for r in done]
    final = mean_std(pct(("final_epoch", "test", "exact_match")))
    final_detection = mean_std(pct(("final_epoch", "test", "detection_rate")))
    chosen = mean_std(pct(("validation_chosen_epoch", "test", "exact_match")))
    chosen_detection = mean_std(pct(("validation_chosen_epoch", "test", "detection_rate")))
    chosen_epoch = sum(r["validation_chosen_epoch"]["epoch"] for r in done) / len(done)
    best = mean_std(pct(("best_test_epoch", "test", "exact_match")))
    return "| %s | %d | %d | %s | %s | %s | %s | %.0f | %s | %.2f |" % (
        model, done[0]["epochs"], len(done), final, final_detection, chosen, chosen_detection, chosen_epoch, best,
        PAPER_DETECTION[model])


HEADER = ("| model | epochs | seeds | exact match, final (%) | detection rate, final (%) | exact match, "
          "validation-chosen (%) | detection rate, validation-chosen (%) | mean chosen epoch | exact match, "
          "test-chosen best (%) | paper: detection rate (%) |\n|---|---|---|---|---|---|---|---|---|---|")


def table(runs, models):
    lines, pending = [HEADER], []
    for model in models:
        done, progress = load(runs, model)
        if done:
            lines.append(row(model, done))
        if progress:
            pending.append("%s (%s)" % (model, ", ".join(progress)))
    if pending:
        lines.append("")
        lines.append("Not finished: " + "; ".join(pending) + ".")
    return "\n".join(lines)


def cost_table(runs):
    # Each run's own process on Slurm (one task per run); a local sweep's runs share one process,
    # whose peak covers them all: scripts/reproduce_hgcn_tables.sh measures cost one run at a time.
    lines = ["| model | taxel s/epoch | taxel peak RSS of the run's process (MB) | paper: GPU memory (MB) | "
             "paper: s/epoch |", "|---|---|---|---|---|"]
    for model in TABLE_IV:
        done, _ = load(runs, model)
        if not done:
            continue
        seconds = sum(r["mean_train_seconds_per_epoch"] for r in done) / len(done)
        rss = max(r["peak_rss_mb"] for r in done)
        memory, paper_seconds = PAPER_COST[model]
        lines.append("| %s | %.2f | %.0f | %d | %.2f |" % (model, seconds, rss, memory, paper_seconds))
    return "\n".join(lines)


def main():
    runs = sys.argv[1] if len(sys.argv) > 1 else "runs/hand"
    print("Table III (HGCN, Tac+Pos, by hypergraph configuration):\n")
    print(table(runs, TABLE_III))
    print("\nTable IV (by network and input; HGCN with configuration A):\n")
    print(table(runs, TABLE_IV))
    print("\nTable V (training cost per epoch):\n")
    print(cost_table(runs))


if __name__ == "__main__":
    main()
