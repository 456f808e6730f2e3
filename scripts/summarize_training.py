#!/usr/bin/env python3
"""Tables of the EvTouch training runs, from the summary.json of each run folder (`taxel train`
and `taxel sweep` write one per run). Two protocols side by side: the test accuracy at the epoch the
validation part chose (held out of the training split), and the best test epoch (chosen on the
test split, as the papers report).

  summarize_training.py explore runs/explore      # the training changes of explore_training.sh
  summarize_training.py table1 runs/table1        # reproduce_training.sh's sweep
  summarize_training.py seeds runs/two_branch     # <set>/seed<N> runs of one model per data set
"""
import json
import math
import os
import re
import sys

# Published figures, as the README quotes them (SGCN: best run, and the mean of its Table 4;
# compression alone: its Table 5; TactileSGNet: its paper). None where no figure is known here.
PAPER = {
    ("sgnet", "none", False, "objects"): "89.44",
    ("sgnet", "none", False, "containers"): "60.17",
    ("sgcn", "5-2", True, "objects"): "93.75 (mean 93.10)",
    ("sgcn", "5-2", True, "containers"): "78.33 (mean 74.46)",
    ("sgcn", "5-2", False, "objects"): "91.67",
    ("sgcn", "5-2", False, "containers"): "70.00",
}


def runs_of(folder):
    """The summary.json of every run folder under `folder` (a sweep's variants, or train's seedN)."""
    found = []
    if not os.path.isdir(folder):
        return found
    for sub in sorted(os.listdir(folder)):
        path = os.path.join(folder, sub, "summary.json")
        if os.path.exists(path):
            summary = json.load(open(path))
            summary["folder"] = sub
            found.append(summary)
    return found


def mean_std(values):
    if not values:
        return "-"
    m = sum(values) / len(values)
    s = math.sqrt(sum((v - m) ** 2 for v in values) / (len(values) - 1)) if len(values) > 1 else 0.0
    return f"{m:.2f} +- {s:.2f}"


def column(runs, epoch, key):
    return [100 * r[epoch][key] for r in runs if epoch in r]


def protocols(runs):
    """(test at the validation-chosen epoch, validation accuracy there, best test) as mean +- std."""
    return (mean_std(column(runs, "validation_chosen_epoch", "test_accuracy")),
            mean_std(column(runs, "validation_chosen_epoch", "validation_accuracy")),
            mean_std(column(runs, "best_test_epoch", "test_accuracy")))


def explore(root):
    changes = sorted({d.rsplit("_", 1)[0] for d in os.listdir(root) if d.endswith(("_objects", "_containers"))})
    order = {c: i for i, c in enumerate(explore_order())}
    changes.sort(key=lambda c: order.get(c, len(order)))
    print("| change | seeds (Objects / Containers) | Ev-Objects: test at validation-chosen epoch | validation there | best test epoch "
          "(test-chosen) | Ev-Containers: test at validation-chosen epoch | validation there | best test epoch "
          "(test-chosen) |")
    print("|---|---|---|---|---|---|---|---|")
    for change in changes:
        cells = []
        seeds = []
        for data in ("objects", "containers"):
            rows = runs_of(os.path.join(root, f"{change}_{data}"))
            seeds.append(str(len(rows)))
            cells.extend(protocols(rows))
        if seeds == ["0", "0"]:
            continue  # started, no run finished yet
        print(f"| {change} | {' / '.join(seeds)} | " + " | ".join(cells) + " |")
    print("\nMean +- sample standard deviation over seeds, in %. Each run holds out 2 samples per class of the "
          "training split (--validation 0.125; the same samples for every seed) and trains on the rest; "
          "'validation-chosen' is the epoch with the highest validation accuracy (ties: lowest validation loss, "
          "then earliest).")


def explore_order():
    """The order of the changes in explore_training.sh, so that the table reads as the script."""
    script = os.path.join(os.path.dirname(os.path.abspath(__file__)), "explore_training.sh")
    names = []
    for line in open(script):
        line = line.strip()
        if line.startswith('"') and line.count("|") >= 3:
            names.append(line.strip('"').split("|")[0])
    return names


def table1(root):
    print("| model | data set | window-stride | tdBN | batch | seeds | test at validation-chosen epoch | "
          "best test epoch (test-chosen) | paper |")
    print("|---|---|---|---|---|---|---|---|---|")
    for sub in sorted(os.listdir(root)):
        if not os.path.isdir(os.path.join(root, sub)) or sub.count("_") != 2:
            continue
        model, data, batch = sub.split("_")  # sgcn_objects_b16, sgnet_containers_b1
        groups = {}
        for run in runs_of(os.path.join(root, sub)):
            match = re.match(r"w(\d+)s(\d+)-(tdbn|nobn)-seed\d+$", run["folder"])
            key = (int(match[1]), int(match[2]), match[3] == "tdbn") if match else (0, 0, False)
            groups.setdefault(key, []).append(run)
        for (w, s, tdbn), runs in sorted(groups.items()):
            config = f"{w}-{s}" if w else "none"
            name = "SGCN" if model == "sgcn" else "TactileSGNet"
            paper = PAPER.get((model, config, tdbn, data), "-")
            chosen, _, best = protocols(runs)
            print(f"| {name} | Ev-{data.capitalize()} | {config} | {'yes' if tdbn else 'no'} | {batch[1:]} | "
                  f"{len(runs)} | {chosen} | {best} | {paper} |")
    print("\nMean +- sample standard deviation over seeds, in %. Each run holds out 2 samples per class of the "
          "training split (--validation 0.125) and trains on the rest; 'validation-chosen' is the epoch with the "
          "highest validation accuracy (ties: lowest validation loss, then earliest), 'best test' the epoch with the "
          "highest test accuracy of the same run.")


def seeds(root):
    print("| data set | seeds | test at validation-chosen epoch | validation there | best test epoch (test-chosen) |")
    print("|---|---|---|---|---|")
    for data in ("objects", "containers"):
        runs = runs_of(os.path.join(root, data))
        if runs:
            print(f"| Ev-{data.capitalize()} | {len(runs)} | " + " | ".join(protocols(runs)) + " |")
    print("\nMean +- sample standard deviation over seeds, in %; the epoch chosen as in table1.")


def main():
    modes = {"explore": explore, "table1": table1, "seeds": seeds}
    if len(sys.argv) != 3 or sys.argv[1] not in modes:
        sys.exit(__doc__)
    modes[sys.argv[1]](sys.argv[2])


if __name__ == "__main__":
    main()
