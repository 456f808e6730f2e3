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
