"""The evaluation report through the CLI, on a small scale: the files are
there, the figures are well-formed PNGs of the promised size, and the
numbers in report.json agree with report.md. (That the report's trials are
`drivecoach run`'s needs no test of its own any more: both parse into one
`TrialPlan` and run on one executor.)"""

import json
import struct
import zlib

import pytest

from conftest import run

COUNTS = ("--trials", "3", "--many", "6", "--novice-trials", "2", "--seed", "1")
FIGURES = ("fig08_steering_cnn_vs_experts.png", "fig09_10_paths.png", "fig11_12_speed_angle.png")


@pytest.fixture(scope="module")
def report(tmp_path_factory):
    out = tmp_path_factory.mktemp("report")
    r = run("report", "--out", str(out), *COUNTS)
    assert "wrote" in r.stdout
    return out, json.loads((out / "report.json").read_text()), (out / "report.md").read_text()


def png_image(data: bytes):
    """Walk the chunks (checking each CRC), inflate the image data and
    return (width, height, raw scanline bytes)."""
    assert data[:8] == b"\x89PNG\r\n\x1a\n", "PNG signature"
    pos, idat, header = 8, b"", None
    while pos < len(data):
        (length,) = struct.unpack(">I", data[pos:pos + 4])
        kind = data[pos + 4:pos + 8]
        body = data[pos + 8:pos + 8 + length]
        (crc,) = struct.unpack(">I", data[pos + 8 + length:pos + 12 + length])
        assert zlib.crc32(kind + body) == crc, f"CRC of {kind!r}"
        if kind == b"IHDR":
            header = struct.unpack(">IIBBBBB", body)
        elif kind == b"IDAT":
            idat += body
        elif kind == b"IEND":
            break
        pos += 12 + length
    assert header is not None, "IHDR chunk"
    return header, zlib.decompress(idat)


def test_report_writes_markdown_json_and_the_figures(report):
    out, _, md = report
    for name in ("report.md", "report.json", *FIGURES):
        assert (out / name).stat().st_size > 0, name
    for name in FIGURES:
        assert f"]({name})" in md, f"report.md shows {name}"


def test_figures_are_png_images_of_the_promised_size(report):
    out, _, _ = report
    for name in FIGURES:
        (width, height, depth, colour, _, _, interlace), raw = png_image((out / name).read_bytes())
        assert (width, height) == (1600, 900), name
        channels = {2: 3, 6: 4}[colour]
        assert depth == 8 and interlace == 0
        assert len(raw) == height * (1 + width * channels), f"{name}: every scanline decodes"
        assert len(set(raw[::997])) > 3, f"{name} is not blank"


def test_what_was_run_is_recorded(report):
    _, r, md = report
    s = r["setup"]
    assert (s["trials"], s["many"], s["novice_trials"], s["seed"]) == (3, 6, 2, 1)
    assert s["model"] == "models/expert.onnx" and s["model"] in md
    assert (s["speed_min_kmh"], s["speed_max_kmh"]) == pytest.approx((15.0, 60.0))
    assert len(r["paper"]["trials"]) == 3 and r["many"]["trials"] == 6
    assert [m["guidance"] for m in r["novice"]["modes"]] == ["off", "fixed", "fading"]


def test_markdown_shows_the_json_numbers(report):
    _, r, md = report
    p = r["paper"]
    assert f"| cone-free | {p['cone_free']}/3 |" in md
    assert f"| cone-free | {r['many']['cone_free']}/6 |" in md
    assert f"| cones hit | {p['total_cones_hit']} |" in md
    for t in p["trials"]:
        verdict = "pass" if t["verdict"]["passed"] else "fail:"
        assert f"| {t['trial']} | {t['seed']} | {verdict}" in md
        assert f"| {'yes' if t['completed'] else 'no'} | {t['cones_hit']} |" in md
        assert f"| {t['peak_wheel_angle_deg']:.1f} |" in md
    assert r["smoothness"]["verdict"] in md
    for m in r["novice"]["modes"]:
        assert f"| {m['guidance']} | 2 | {m['completed']} | {m['cone_free']} | {m['total_cones_hit']} |" in md
    assert f"{p['wall_time_s']:.2f} s" in md


def test_judgements_follow_from_the_numbers(report):
    _, r, _ = report
    many = r["many"]
    assert many["meets_target"] == (many["success_rate"] >= 0.99)
    assert many["success_rate"] == pytest.approx(many["cone_free"] / 6)
    hits = [m["total_cones_hit"] for m in r["novice"]["modes"]]
    for key, with_guidance in (("cut_fixed", hits[1]), ("cut_fading", hits[2])):
        if hits[0] == 0:
            assert r["novice"][key] is None
        else:
            assert r["novice"][key] == pytest.approx(1 - with_guidance / hits[0])
    s = r["smoothness"]
    assert len(s["traces"]) == 3 and [e["expert"] for e in s["experts"]] == ["d1", "d2", "d3", "d4"]
    for e in s["experts"]:
        i = [x["expert"] for x in s["experts"]].index(e["expert"])
        smaller = sum(t["cnn"]["peak_wheel_angle_deg"] < t["experts"][i]["peak_wheel_angle_deg"] for t in s["traces"])
        assert e["cnn_peak_smaller"] == smaller
    assert s["claim_holds"] == (s["peaks_smaller"] and s["reversals_not_higher"] and s["cnn_clean"] == 3)


def test_bad_arguments_are_named(tmp_path):
    r = run("report", "--out", str(tmp_path), "--model", "no/such/model.onnx", check=False)
    assert r.returncode == 1 and "no/such/model.onnx" in r.stderr
