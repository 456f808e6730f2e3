"""The Python module against the C++ executor (bit for bit) and the PyTorch golden cases."""

import csv
import os

import numpy as np
import pytest

import taxel
from conftest import run_cli, spiking_scores_from_cli

SPIKING_CASES = [
    ("sgnet_objects_mst_k3", "tactile_sgnet_objects.pbtxt"),
    ("sgcn_objects_mst_k3_w5s2_tdbn", "sgcn_objects.pbtxt"),
]


@pytest.mark.parametrize("case,model", SPIKING_CASES)
def test_spiking_golden_equals_cli_and_reference(case, model, golden, cli, source_dir, tmp_path):
    folder = golden(case)
    plan_path = str(tmp_path / "golden.plan")
    plan = taxel.compile(os.path.join(source_dir, "models", model),
                         weights=os.path.join(folder, "weights.safetensors"), output=plan_path)
    x = np.load(os.path.join(folder, "input.npy"))
    result = plan.run(x)

    cli_scores, cli_classes = spiking_scores_from_cli(cli, plan_path, os.path.join(folder, "input.npy"), tmp_path)
    assert result.scores.dtype == np.float32
    assert np.array_equal(result.scores, cli_scores)  # the same executor: the same bits
    assert np.array_equal(result.predictions, cli_classes)

    # Against PyTorch: spike rates are counts / T, so they agree to float rounding.
    expected = np.load(os.path.join(folder, "expected_output.npy"))
    assert result.scores.shape == expected.shape
    np.testing.assert_allclose(result.scores, expected, atol=1e-6)


def test_hgcn_golden_equals_cli_and_reference(golden, cli, source_dir, tmp_path):
    folder = golden("hgcn_22patches")
    plan_path = str(tmp_path / "hgcn.plan")
    plan = taxel.compile(os.path.join(source_dir, "models", "hgcn_A_tacpos.pbtxt"),
                         weights=os.path.join(folder, "weights.safetensors.gz"), output=plan_path)
    assert plan.is_static
    x = np.load(os.path.join(folder, "input_x.npy"))
    joints = np.load(os.path.join(folder, "input_joints.npy"))
    result = plan.run(x, joints, threads=2)

    out = str(tmp_path / "hgcn.csv")
    code, _, err = run_cli(cli, "run", plan_path, os.path.join(folder, "input_x.npy"),
                           os.path.join(folder, "input_joints.npy"), "-p", out)
    assert code == 0, err
    with open(out) as f:
        rows = list(csv.DictReader(f))
    outputs = plan.num_outputs
    cli_scores = np.array([[float(r["score_%d" % o]) for o in range(outputs)] for r in rows], dtype=np.float32)
    cli_labels = np.array([[int(r["predicted_%d" % o]) for o in range(outputs)] for r in rows], dtype=np.uint8)
    assert np.array_equal(result.scores, cli_scores)  # %.9g round-trips float32
    assert np.array_equal(result.predictions, cli_labels)

    expected = np.load(os.path.join(folder, "expected_output.npy"))
    np.testing.assert_allclose(result.scores, expected, atol=1e-5)
    assert np.array_equal(result.predictions, (expected > 0.5).astype(np.uint8))


def test_static_plan_has_no_stream(source_dir, golden):
    folder = golden("hgcn_22patches")
    plan = taxel.compile(os.path.join(source_dir, "models", "hgcn_A_tacpos.pbtxt"),
                         weights=os.path.join(folder, "weights.safetensors.gz"))
    with pytest.raises(ValueError, match="static plan"):
        plan.stream()
    x = np.load(os.path.join(folder, "input_x.npy"))
    with pytest.raises(ValueError, match="inputs: expected 2 arrays"):
        plan.run(x)


def test_static_bad_arrays_carry_the_cli_message(source_dir, golden, cli, tmp_path):
    folder = golden("hgcn_22patches")
    plan_path = str(tmp_path / "hgcn.plan")
    plan = taxel.compile(os.path.join(source_dir, "models", "hgcn_A_tacpos.pbtxt"),
                         weights=os.path.join(folder, "weights.safetensors.gz"), output=plan_path)
    x = np.load(os.path.join(folder, "input_x.npy"))
    joints = np.load(os.path.join(folder, "input_joints.npy"))
    cases = {
        "joints of another batch": (x, np.ascontiguousarray(joints[:3])),
        "taxels missing": (np.ascontiguousarray(x[:, :380]), joints),
        "joints with a feature too many": (x, np.zeros((4, 17), np.float32)),
    }
    for kind, (a, b) in cases.items():
        with pytest.raises(ValueError) as raised:
            plan.run(a, b)
        np.save(tmp_path / "a.npy", a)
        np.save(tmp_path / "b.npy", b)
        code, _, err = run_cli(cli, "run", plan_path, str(tmp_path / "a.npy"), str(tmp_path / "b.npy"))
        assert code == 1, kind
        assert str(raised.value) in err, (kind, err)
