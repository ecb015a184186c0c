import os
import sys

import pytest

sys.path.insert(0, os.path.abspath(os.path.join(os.path.dirname(__file__), "..")))

from drivecoach_train import fakedata  # noqa: E402


@pytest.fixture(scope="session")
def fake_dataset(tmp_path_factory):
    """10 maneuvers x ~60 ticks, 2 test maneuvers, target = fakedata.known_target(features)."""
    d = tmp_path_factory.mktemp("fake_ds")
    fakedata.write_dataset(str(d), n_maneuvers=10, ticks=60, seed=3, n_test=2)
    return str(d)


@pytest.fixture(scope="session")
def trained(fake_dataset, tmp_path_factory):
    """One small 1-epoch training run through the CLI entry point (exports ONNX)."""
    from drivecoach_train import train

    out = str(tmp_path_factory.mktemp("model") / "expert.onnx")
    res = train.main(["--data", fake_dataset, "--out", out, "--epochs", "1", "--batch", "4", "--seed", "0",
                      "--dense", "16,8", "--no-pin", "--quiet"])
    return {"path": out, "res": res, "data": fake_dataset}
