"""Digests of what a batch of trials did, to pin behaviour across a
refactor: per recording, a hash of every tick's content except the wheel
torques and the record version, and a hash of the torques *as produced by
each tick*. Tick records of version 1 carried a tick's torques in the next
tick (the state at its start); version 2 carries them in their own tick. So
the torques of version-1 ticks 1..n are those of version-2 ticks 0..n-1.

`python tests/python/behaviour.py DIR` prints the fixture
(tests/python/fixtures/behaviour.json) for the recordings of the commands
in RUNS and DATASET, made in DIR by `make(DIR, binary)`;
`python tests/python/behaviour.py --bless [BINARY]` makes them in a
temporary folder with BINARY (default target/release/drivecoach) and
rewrites the fixture. The fixture was first made with the binary of the
commit before the session spec and the one executor (c3b871f), and blessed
again when the synthetic drivers began planning through the free corridor
(a new path planner and tracking: every synthetic-expert recording and the
dataset changed on purpose; the CNN run did not), and again when the
drivers' steering cap began counting understeer and the model was
retrained on the mixed courses with lanes among the features' references
(the dataset and the CNN run changed on purpose; the synthetic-expert runs
did not)."""

import hashlib
import json
import subprocess
import sys
from pathlib import Path

from mcap.reader import make_reader

TORQUES = ("hand_torque_nm", "guidance_torque_nm", "align_torque_nm")


def ticks(path: Path) -> list:
    with open(path, "rb") as f:
        return [json.loads(m.data) for _, _, m in make_reader(f).iter_messages(topics=["/drivecoach/tick"])]


def _hash(values) -> str:
    h = hashlib.sha256()
    for v in values:
        h.update(json.dumps(v, sort_keys=True, separators=(",", ":")).encode())
    return h.hexdigest()


def content(tick: dict) -> dict:
    t = json.loads(json.dumps(tick))
    t.pop("version", None)
    for k in TORQUES:
        t["wheel"].pop(k, None)
    return t


def torques(tick: dict) -> list:
    return [tick["wheel"][k] for k in TORQUES]


def digest(path: Path) -> dict:
    ts = ticks(path)
    version = ts[0].get("version", 1) if ts else 2
    # The torques each tick produced, whatever the record version.
    produced = [torques(t) for t in (ts[1:] if version == 1 else ts[:-1])]
    return {
        "ticks": len(ts),
        "content": _hash(content(t) for t in ts),
        "torques": _hash(produced),
    }


# name -> `drivecoach run` arguments (each also gets --json --out DIR/name).
RUNS = {
    "cnn": ["--trials", "17", "--seed", "1"],
    "d1": ["--trials", "17", "--seed", "1", "--expert", "d1"],
    "trainee": ["--mode", "trainee", "--driver", "novice", "--guidance", "fading", "--expert", "d1",
                "--trials", "5", "--seed", "1"],
    "demo": ["--mode", "demo", "--driver", "d2", "--expert", "d1", "--trials", "3", "--seed", "1"],
}
DATASET = ["--maneuvers", "20", "--seed", "1"]


def make(out: Path, binary: str, cwd: Path) -> None:
    for name, args in RUNS.items():
        r = subprocess.run([binary, "run", *args, "--json", "--out", str(out / name)],
                           capture_output=True, text=True, check=True, cwd=cwd)
        (out / f"{name}.json").write_text(r.stdout)
    subprocess.run([binary, "dataset", *DATASET, "--out", str(out / "dataset")],
                   capture_output=True, text=True, check=True, cwd=cwd)


def fixture(out: Path) -> dict:
    runs = {}
    for name in RUNS:
        report = json.loads((out / f"{name}.json").read_text())
        runs[name] = {
            "metrics": report["trials"],
            "recordings": [digest(p) for p in sorted((out / name).glob("trial*.mcap"))],
        }
    return {
        "runs": runs,
        "dataset": [digest(p) for p in sorted((out / "dataset").glob("m*.mcap"))],
    }


if __name__ == "__main__":
    if sys.argv[1:2] == ["--bless"]:
        import tempfile
        root = Path(__file__).resolve().parents[2]
        binary = sys.argv[2] if len(sys.argv) > 2 else str(root / "target/release/drivecoach")
        with tempfile.TemporaryDirectory() as tmp:
            make(Path(tmp), binary, root)
            text = json.dumps(fixture(Path(tmp)), indent=1)
        (Path(__file__).parent / "fixtures" / "behaviour.json").write_text(text + "\n")
    else:
        print(json.dumps(fixture(Path(sys.argv[1])), indent=1))
