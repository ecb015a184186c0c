"""Shared fixtures for the black-box tests: the real `drivecoach` binary and
datasets it writes. The binary is taken from DRIVECOACH_BIN or the release
build in target/."""

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(ROOT / "models" / "train"))


def binary() -> str:
    path = os.environ.get("DRIVECOACH_BIN", str(ROOT / "target" / "release" / "drivecoach"))
    if not os.path.exists(path):
        pytest.fail(f"drivecoach binary not found at {path}; build it with `cargo build --release`")
    return path


def run(*args: str, check: bool = True) -> subprocess.CompletedProcess:
    return subprocess.run([binary(), *args], capture_output=True, text=True, check=check, cwd=ROOT)


@pytest.fixture(scope="session")
def small_dataset(tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("dataset") / "ds"
    run("dataset", "--out", str(out), "--maneuvers", "16", "--seed", "5")
    return out


def manifest(path: Path) -> dict:
    return json.loads((path / "manifest.json").read_text())


@pytest.fixture
def moto(tmp_path):
    """An S3-compatible service (moto_server) on a free loopback port, with
    the bucket `recordings`; stopped after the test."""
    from s3 import Moto

    m = Moto(tmp_path / "moto.log").start()
    m.make_bucket("recordings")
    yield m
    m.stop()
