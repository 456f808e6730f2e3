"""taxel.train against `taxel train`: the same run folder files, epoch callbacks, resuming."""

import csv
import os

import numpy as np
import pytest

import taxel
from conftest import run_cli


def train_args(**extra):
    args = dict(epochs=2, seed=3, lr=1e-3)
    args.update(extra)
    return args


def test_train_equals_the_cli_and_reports_each_epoch(tiny_evtouch, source_dir, cli, tmp_path):
    model = os.path.join(source_dir, "models", "sgcn_objects.pbtxt")
    seen = []
    summary = taxel.train(model, data=tiny_evtouch, out=str(tmp_path / "py"), on_epoch=seen.append, **train_args())
    assert [m["epoch"] for m in seen] == [1, 2]
    assert summary["epochs"] == 2
    assert summary["final_epoch"]["test_accuracy"] == seen[-1]["test_accuracy"]

    code, _, err = run_cli(cli, "train", model, "--data", tiny_evtouch, "-o", str(tmp_path / "cli"),
                           "--epochs", "2", "--seed", "3", "--lr", "1e-3")
    assert code == 0, err
    # The same run: the same weights, bit for bit, and the same metrics.
    for name in ["final.safetensors", "best.safetensors"]:
        assert (tmp_path / "py" / name).read_bytes() == (tmp_path / "cli" / name).read_bytes()
    with open(tmp_path / "cli" / "metrics.csv") as f:
        rows = list(csv.DictReader(f))
    assert [float(r["test_accuracy"]) for r in rows] == pytest.approx([m["test_accuracy"] for m in seen], abs=1e-6)
    assert [float(r["train_loss"]) for r in rows] == pytest.approx([m["train_loss"] for m in seen], abs=1e-6)

    # The trained checkpoint compiles and runs.
    plan = taxel.compile(str(tmp_path / "py" / "final.pbtxt"))
    assert plan.num_outputs == 36


def test_an_exception_in_the_callback_stops_and_the_run_resumes(tiny_evtouch, source_dir, tmp_path):
    model = os.path.join(source_dir, "models", "sgcn_objects.pbtxt")

    class Stop(Exception):
        pass

    def stop_after_first(metrics):
        if metrics["epoch"] == 1:
            raise Stop("enough")

    out = str(tmp_path / "interrupted")
    with pytest.raises(Stop, match="enough"):
        taxel.train(model, data=tiny_evtouch, out=out, on_epoch=stop_after_first, **train_args())
    assert os.path.exists(os.path.join(out, "state.safetensors"))
    resumed = []
    taxel.train(model, data=tiny_evtouch, out=out, on_epoch=resumed.append, **train_args())
    assert [m["epoch"] for m in resumed] == [2]  # epoch 1 came from the saved state

    straight = str(tmp_path / "straight")
    taxel.train(model, data=tiny_evtouch, out=straight, **train_args())
    with open(os.path.join(out, "final.safetensors"), "rb") as a, open(os.path.join(straight, "final.safetensors"), "rb") as b:
        assert a.read() == b.read()


def test_bad_training_arguments_raise(tiny_evtouch, source_dir, tmp_path):
    model = os.path.join(source_dir, "models", "sgcn_objects.pbtxt")
    with pytest.raises(taxel.Error, match="epochs: expected 1..100000, found 0"):
        taxel.train(model, data=tiny_evtouch, out=str(tmp_path / "a"), epochs=0)
    with pytest.raises(taxel.Error, match="loss: expected bce or mse"):
        taxel.train(model, data=tiny_evtouch, out=str(tmp_path / "b"), loss="hinge")
    with pytest.raises(taxel.Error, match="--loss is for static models"):
        taxel.train(model, data=tiny_evtouch, out=str(tmp_path / "c"), loss="mse")
    with pytest.raises(taxel.Error, match="train/"):
        taxel.train(model, data=str(tmp_path), out=str(tmp_path / "d"), epochs=1)


def test_a_validation_part_chooses_the_epoch_and_bad_options_raise(tiny_evtouch, source_dir, tmp_path):
    model = os.path.join(source_dir, "models", "sgcn_objects.pbtxt")
    seen = []
    # Class 0 has 2 of the 4 training samples: half of it is 1 sample; classes of one keep theirs.
    summary = taxel.train(model, data=tiny_evtouch, out=str(tmp_path / "held"), on_epoch=seen.append,
                          validation="0.5", augment_shift=3, lr_schedule="cosine", **train_args())
    assert summary["train_samples"] == 3 and summary["validation_samples"] == 1
    chosen = summary["validation_chosen_epoch"]
    assert chosen["epoch"] in (1, 2)
    assert chosen["test_accuracy"] == seen[chosen["epoch"] - 1]["test_accuracy"]
    assert all("validation_accuracy" in m for m in seen)
    assert (tmp_path / "held" / "validation.txt").read_text().splitlines()[1].endswith(".npy")
    with pytest.raises(taxel.Error, match="learning-rate schedule: expected step or cosine, found 'linear'"):
        taxel.train(model, data=tiny_evtouch, out=str(tmp_path / "bad"), lr_schedule="linear", **train_args())
    with pytest.raises(taxel.Error, match="expected a fraction in \\(0, 1\\) or a file of sample names, found 2"):
        taxel.train(model, data=tiny_evtouch, out=str(tmp_path / "bad"), validation="2", **train_args())
    assert not os.path.exists(tmp_path / "bad" / "final.safetensors")


def test_sweep_equals_the_cli_and_reads_back(tiny_evtouch, source_dir, cli, tmp_path):
    model = os.path.join(source_dir, "models", "sgcn_objects.pbtxt")
    options = dict(epochs=1, lr=1e-3)
    result = taxel.sweep(model, data=tiny_evtouch, out=str(tmp_path / "py"), configs=["2-2"], tdbn=["off"],
                         seeds=2, jobs=1, train_options=options)
    assert result["backend"] == "local"
    assert "| 2-2 | no |" in result["summary"]
    code, _, err = run_cli(cli, "sweep", model, "--data", tiny_evtouch, "-o", str(tmp_path / "cli"),
                           "--configs", "2-2", "--tdbn", "off", "--seeds", "2", "-j", "1", "--epochs", "1",
                           "--lr", "1e-3")
    assert code == 0, err
    for run in ["w2s2-nobn-seed0", "w2s2-nobn-seed1"]:
        py_weights = (tmp_path / "py" / run / "final.safetensors").read_bytes()
        assert py_weights == (tmp_path / "cli" / run / "final.safetensors").read_bytes()
    rows = taxel.sweep_status(str(tmp_path / "py"))
    assert [(r["run"], r["state"], r["epochs_done"]) for r in rows] == [
        ("w2s2-nobn-seed0", "done", 1), ("w2s2-nobn-seed1", "done", 1)]
    assert "| 2-2 | no |" in taxel.sweep_collect(str(tmp_path / "py"))

    # The Slurm backend's script, without submitting (no sbatch needed for a dry run).
    script = taxel.sweep(model, data=tiny_evtouch, out=str(tmp_path / "slurm"), configs=["2-2", "3-3"],
                         tdbn=["off"], seeds=1, train_options=options, backend="slurm", executable=cli,
                         throttle=1, dry_run=True)
    assert "#SBATCH --array=0-1%1\n" in script["script"]
    assert not (tmp_path / "slurm").exists()
    with pytest.raises(ValueError, match="train_options: expected taxel.train's option names, found 'epoch'"):
        taxel.sweep(model, data=tiny_evtouch, out=str(tmp_path / "x"), train_options=dict(epoch=1))
    with pytest.raises(taxel.Error, match="no sweep.json"):
        taxel.sweep_status(str(tmp_path / "nothing"))
