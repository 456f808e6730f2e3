"""Where the tests find taxel's CLI, the source tree (models/) and the reference folder.

ctest sets TAXEL_CLI, TAXEL_SOURCE_DIR and TAXEL_DEFAULT_SHARED_DIR; TAXEL_SHARED_DIR in the
environment overrides the reference folder, as for the C++ tests.
"""

import json
import os
import subprocess

import numpy as np
import pytest


def _env(name):
    value = os.environ.get(name)
    if not value:
        pytest.fail("%s is not set: run these tests through ctest (build/python_tests)" % name)
    return value


@pytest.fixture(scope="session")
def cli():
    return _env("TAXEL_CLI")


@pytest.fixture(scope="session")
def source_dir():
    return _env("TAXEL_SOURCE_DIR")


@pytest.fixture(scope="session")
def shared_dir():
    return os.environ.get("TAXEL_SHARED_DIR") or _env("TAXEL_DEFAULT_SHARED_DIR")


@pytest.fixture(scope="session")
def golden(shared_dir):
    """golden(case) -> its folder, or a skip saying where it was looked for."""

    def find(case):
        path = os.path.join(shared_dir, "golden", case)
        if not os.path.isdir(path):
            pytest.skip("reference case %s not found at %s (set TAXEL_SHARED_DIR)" % (case, path))
        return path

    return find


@pytest.fixture(scope="session")
def tiny_evtouch(tmp_path_factory):
    """A 6-sample EvTouch-layout folder (random spikes, 3 of the model's 36 classes)."""
    root = tmp_path_factory.mktemp("evtouch")
    rng = np.random.default_rng(11)
    for split, count in [("train", 4), ("test", 2)]:
        os.makedirs(root / split)
        for i in range(count):
            x = (rng.random((39, 2, 250)) < 0.05).astype(np.float32)
            np.save(root / split / ("sample_%d_label_%d.npy" % (i, i % 3)), x)
    return str(root)


def run_cli(cli, *args):
    """Runs the taxel CLI; returns (exit code, stdout, stderr)."""
    done = subprocess.run([cli, *args], capture_output=True, text=True, timeout=300)
    return done.returncode, done.stdout, done.stderr


def spiking_scores_from_cli(cli, plan, sample, tmp_path):
    """Scores [B, classes] as the C++ executor writes them (taxel run -p x.json), exact."""
    out = str(tmp_path / "cli_predictions.json")
    code, _, err = run_cli(cli, "run", plan, sample, "-p", out)
    assert code == 0, err
    with open(out) as f:
        rows = json.load(f)["predictions"]
    return (np.array([r["scores"] for r in rows], dtype=np.float64).astype(np.float32),
            np.array([r["predicted"] for r in rows]))
