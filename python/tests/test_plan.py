"""Plan.run, Plan.stream, errors and object lifetimes on the shipped models (no reference folder needed)."""

import gc
import os

import numpy as np
import pytest

import taxel
from conftest import run_cli, spiking_scores_from_cli


@pytest.fixture(scope="module")
def sgcn(source_dir, tmp_path_factory):
    path = str(tmp_path_factory.mktemp("plans") / "sgcn.plan")
    taxel.compile(os.path.join(source_dir, "models", "sgcn_objects.pbtxt"), output=path)
    return path


def random_spikes(plan, batch, seed, density=0.05):
    spec = plan.inputs[0]
    rng = np.random.default_rng(seed)
    shape = (batch, spec["taxels"], spec["channels"], spec["time_bins"])
    return (rng.random(shape) < density).astype(np.float32)


def test_run_equals_cli_and_threads_do_not_matter(sgcn, cli, tmp_path):
    plan = taxel.load(sgcn)
    x = random_spikes(plan, 5, seed=1)
    sample = str(tmp_path / "x.npy")
    np.save(sample, x)
    scores, classes = spiking_scores_from_cli(cli, sgcn, sample, tmp_path)
    one = plan.run(x, threads=1)
    assert np.array_equal(one.scores, scores)
    assert np.array_equal(one.predictions, classes)
    two = plan.run(x, threads=2)
    assert np.array_equal(two.scores, one.scores)


def test_one_sample_without_batch_axis(sgcn):
    plan = taxel.load(sgcn)
    x = random_spikes(plan, 2, seed=2)
    batch = plan.run(x)
    single = plan.run(np.ascontiguousarray(x[1]))
    assert single.scores.shape == (1, plan.num_outputs)
    assert np.array_equal(single.scores[0], batch.scores[1])


def test_stream_equals_batch(sgcn):
    plan = taxel.load(sgcn)
    x = random_spikes(plan, 3, seed=3)
    batch = plan.run(x)
    stream = plan.stream()
    for b in range(x.shape[0]):
        stream.reset()
        assert stream.bins_seen == 0
        for t in range(x.shape[3]):
            stream.push(np.ascontiguousarray(x[b, :, :, t]))
        assert stream.bins_seen == x.shape[3]
        assert np.array_equal(stream.scores, batch.scores[b])
        assert stream.predicted_class == batch.predictions[b]


def test_trace_counts_spikes(sgcn):
    plan = taxel.load(sgcn)
    x = random_spikes(plan, 2, seed=4)
    result = plan.run(x, trace=True)
    assert [s["name"] for s in result.trace][-1] == "rate"
    lif = [s for s in result.trace if s["is_lif"]]
    assert lif
    for step in lif:
        counts = step["spike_counts"]
        assert counts.shape == (2, step["width"])
        assert counts.max() <= plan.inputs[0]["time_bins"]
    # The readout is the last LIF layer's spike rate: its counts over the steps it saw.
    last = lif[-1]["spike_counts"]
    steps = round(last.max() / result.scores.max()) if result.scores.max() > 0 else None
    if steps:
        np.testing.assert_allclose(result.scores, last / steps, rtol=1e-6)
    assert plan.run(x).trace == []


def bad_inputs(plan):
    good = random_spikes(plan, 2, seed=5)
    spec = plan.inputs[0]
    return {
        "float64": good.astype(np.float64),
        "wrong taxels": np.zeros((2, spec["taxels"] - 1, spec["channels"], spec["time_bins"]), np.float32),
        "wrong rank": np.zeros((spec["taxels"], spec["channels"]), np.float32),
        "non-contiguous": good[:, :, :, ::2],
        "non-binary": good * 2,
    }


@pytest.mark.parametrize("kind", ["float64", "wrong taxels", "wrong rank", "non-contiguous", "non-binary"])
def test_bad_arrays_raise_value_error(sgcn, kind):
    plan = taxel.load(sgcn)
    with pytest.raises(ValueError) as raised:
        plan.run(bad_inputs(plan)[kind])
    assert "input" in str(raised.value)


@pytest.mark.parametrize("kind", ["wrong taxels", "wrong rank", "non-binary"])
def test_bad_arrays_carry_the_cli_message(sgcn, cli, tmp_path, kind):
    # The same array saved as .npy: the CLI refuses it with the same message, after the file name.
    plan = taxel.load(sgcn)
    bad = bad_inputs(plan)[kind]
    with pytest.raises(ValueError) as raised:
        plan.run(bad)
    path = str(tmp_path / "bad.npy")
    np.save(path, bad)
    code, _, err = run_cli(cli, "run", sgcn, path)
    assert code == 1
    assert str(raised.value) in err, err


def test_not_an_array_and_wrong_count(sgcn):
    plan = taxel.load(sgcn)
    with pytest.raises(ValueError, match="expected a numpy array, found list"):
        plan.run([[0.0]])
    x = random_spikes(plan, 1, seed=6)
    with pytest.raises(ValueError, match="takes one array"):
        plan.run(x, x)
    with pytest.raises(ValueError, match="threads: expected 1..256"):
        plan.run(x, threads=0)


def test_bad_stream_bins(sgcn):
    plan = taxel.load(sgcn)
    spec = plan.inputs[0]
    stream = plan.stream()
    with pytest.raises(ValueError, match=r"expected one time bin \[39, 2\]"):
        stream.push(np.zeros((spec["channels"], spec["taxels"]), np.float32))
    with pytest.raises(ValueError, match="binary spikes"):
        stream.push(np.full((spec["taxels"], spec["channels"]), 0.5, np.float32))
    with pytest.raises(ValueError, match="float32"):
        stream.push(np.zeros((spec["taxels"], spec["channels"]), np.float64))
    assert stream.bins_seen == 0


def test_files_taxel_refuses_raise_taxel_error(tmp_path, source_dir):
    with pytest.raises(taxel.Error, match="cannot open"):
        taxel.load(str(tmp_path / "missing.plan"))
    truncated = tmp_path / "truncated.plan"
    truncated.write_bytes(b"TAXELPLN\x03\x00")
    with pytest.raises(taxel.Error):
        taxel.load(str(truncated))
    broken = tmp_path / "broken.pbtxt"
    broken.write_text("name: 'x'\nir_version: 2\nlayers { name: 'a' }\n")
    with pytest.raises(taxel.Error):
        taxel.compile(str(broken))
    assert issubclass(taxel.Error, RuntimeError)
    with pytest.raises(ValueError, match="conv_order"):
        taxel.compile(os.path.join(source_dir, "models", "sgcn_objects.pbtxt"), conv_order="sideways")


def test_plan_outlives_the_objects_that_made_it(source_dir):
    plan = taxel.compile(os.path.join(source_dir, "models", "sgcn_objects.pbtxt"))
    x = random_spikes(plan, 2, seed=7)
    expected = plan.run(x).scores.copy()
    stream = plan.stream()
    result = plan.run(x)
    del plan
    gc.collect()
    for t in range(x.shape[3]):
        stream.push(np.ascontiguousarray(x[0, :, :, t]))
    assert np.array_equal(stream.scores, expected[0])
    assert np.array_equal(result.scores, expected)  # results own their memory


def test_inspect_matches_the_cli(sgcn, cli, source_dir):
    import json
    for path in [sgcn, os.path.join(source_dir, "models", "sgcn_objects.pbtxt")]:
        code, out, err = run_cli(cli, "inspect", path, "--json")
        assert code == 0, err
        assert taxel.inspect(path) == json.loads(out)


def test_version_is_the_cli_version(cli):
    code, out, _ = run_cli(cli, "--version")
    assert code == 0
    assert out.split()[1] == taxel.__version__
    plan_producer = taxel.compile.__doc__  # documented
    assert plan_producer


def test_the_python_example_reports_what_the_plan_computes(tiny_evtouch, source_dir):
    import subprocess
    import sys
    model = os.path.join(source_dir, "models", "sgcn_objects.pbtxt")
    script = os.path.join(source_dir, "examples", "python", "evtouch_accuracy.py")
    done = subprocess.run([sys.executable, script, model, os.path.join(tiny_evtouch, "train")],
                          capture_output=True, text=True, timeout=120)
    assert done.returncode == 0, done.stderr
    x = np.stack([np.load(os.path.join(tiny_evtouch, "train", "sample_%d_label_%d.npy" % (i, i % 3)))
                  for i in range(4)])
    predicted = taxel.compile(model).run(x).predictions
    correct = int(np.sum(predicted == np.arange(4) % 3))
    assert "accuracy: %.2f%% (%d/4)" % (100.0 * correct / 4, correct) in done.stdout
    assert "batch    4:" in done.stdout


def test_precision_plans_equal_the_cli_ones(source_dir, cli, tmp_path):
    model = os.path.join(source_dir, "models", "sgcn_objects.pbtxt")
    for precision in ("bf16", "int8,fc3=bf16"):
        from_python = tmp_path / "python.plan"
        from_cli = tmp_path / "cli.plan"
        taxel.compile(model, output=str(from_python), precision=precision)
        code, out, err = run_cli(cli, "compile", model, "--precision", precision, "-o", str(from_cli))
        assert code == 0, err
        assert from_python.read_bytes() == from_cli.read_bytes()
    with pytest.raises(taxel.Error, match="--precision: expected a precision f32, bf16 or int8, found 'int4'"):
        taxel.compile(model, precision="int4")
