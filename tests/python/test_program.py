"""Training-program documents against their published schema
(`drivecoach program schema`, draft 2020-12, checked by the Python
`jsonschema` package, not by the server's own code): the shipped default
program is valid, and documents breaking each rule the schema states are
refused by it and by `drivecoach program check`, which names the step."""

import copy
import json

import jsonschema
import pytest

from conftest import ROOT, run

DEFAULT = ROOT / "courses" / "programs" / "default.json"


@pytest.fixture(scope="module")
def validator():
    schema = json.loads(run("program", "schema").stdout)
    jsonschema.Draft202012Validator.check_schema(schema)
    return jsonschema.Draft202012Validator(schema)


def test_the_default_program_is_valid(validator):
    doc = json.loads(DEFAULT.read_text())
    assert list(validator.iter_errors(doc)) == []
    out = run("program", "check", str(DEFAULT)).stdout
    assert out.strip() == "ok: Slalom basics, 5 steps, 16 runs"


BROKEN = [
    # (what, change to the default document, words of the server's refusal)
    ("guidance in a test", lambda d: d["steps"][0].update(guidance={"mode": "fixed"}), "step 1 (baseline)"),
    ("pedals", lambda d: d["steps"][1].update(speed={"kind": "pedals"}), "pedals"),
    ("no gap on a retention test", lambda d: d["steps"][4].pop("gap_hours"), "gap_hours"),
    ("a gap on a training step", lambda d: d["steps"][1].update(gap_hours=2), "only a retention"),
    ("an unknown course", lambda d: d["steps"][2].update(courses=["moon"]), "unknown course `moon`"),
    ("no runs", lambda d: d["steps"][3].update(runs=0), "runs must be"),
    ("an unknown field", lambda d: d.update(colour="red"), "colour"),
]


@pytest.mark.parametrize("what,change,words", BROKEN, ids=[b[0] for b in BROKEN])
def test_each_broken_rule_is_refused_by_the_schema_and_the_server(validator, tmp_path, what, change, words):
    doc = copy.deepcopy(json.loads(DEFAULT.read_text()))
    change(doc)
    assert list(validator.iter_errors(doc)), f"the schema accepts {what}"
    path = tmp_path / "program.json"
    path.write_text(json.dumps(doc))
    r = run("program", "check", str(path), check=False)
    assert r.returncode == 1 and words in r.stderr, r.stderr
