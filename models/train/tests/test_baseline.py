"""The tree baseline script: its R² is scikit-learn's, it scores the CNN on
the same test ticks the training reported, and the tree learns the fake
dataset's known target."""

import numpy as np
from sklearn.metrics import r2_score

from drivecoach_train import baseline
from drivecoach_train.data import load_dataset


def test_r2_is_the_textbook_one():
    rng = np.random.default_rng(1)
    y = rng.normal(size=200)
    yhat = y + rng.normal(scale=0.3, size=200)
    assert abs(baseline.r2(y, yhat) - r2_score(y, yhat)) < 1e-12


def test_baseline_beside_the_cnn_on_the_same_split(trained):
    res = baseline.main(["--data", trained["data"], "--model", trained["path"]])
    ds = load_dataset(trained["data"], val_frac=0.0)
    assert res["test_samples"] == len(ds.test) and res["train_maneuvers"] == 8
    # The fake target is a smooth function of the features: the tree learns it.
    assert res["tree"]["test"]["r2"] > 0.5
    # The CNN's test score is the one the training run computed on the same ticks.
    assert abs(res["cnn"]["test"]["r2"] - trained["res"]["metrics"]["r2_test"]) < 1e-4
