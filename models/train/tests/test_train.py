import numpy as np

from drivecoach_train import train


def _run(data, tmp_path, name, seed):
    return train.main(["--data", data, "--out", str(tmp_path / name), "--epochs", "2", "--dense", "8,4",
                       "--max-steps-per-epoch", "30", "--chunk", "16", "--seed", str(seed), "--no-pin", "--quiet"])


def test_seeded_training_is_reproducible(fake_dataset, tmp_path):
    a = _run(fake_dataset, tmp_path, "a.onnx", 0)
    b = _run(fake_dataset, tmp_path, "b.onnx", 0)
    c = _run(fake_dataset, tmp_path, "c.onnx", 1)
    for la, lb in zip(a["params"]["dense"] + a["params"]["conv"], b["params"]["dense"] + b["params"]["conv"]):
        np.testing.assert_array_equal(la["w"], lb["w"])
    assert not np.array_equal(a["params"]["dense"][0]["w"], c["params"]["dense"][0]["w"])
    assert a["training"]["history"][-1]["train_mse_norm"] == b["training"]["history"][-1]["train_mse_norm"]
    assert a["training"]["total_steps"] == 60
