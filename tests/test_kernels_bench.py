"""`stratapose bench kernels`: the JSON records of the conventions (tiny custom case)."""

from __future__ import annotations

import json
import subprocess
import sys

import pytest

FIELDS = {"case", "cues", "backend", "people", "cameras", "particles", "width", "height", "points_per_part",
          "contour_points", "repeats", "median_ms", "p25_ms", "p75_ms", "evals_per_s", "lookups_per_s",
          "speedup_vs_numpy"}


def _bench(*args: str) -> tuple[list[dict], str]:
    cmd = [sys.executable, "-m", "stratapose", "bench", "kernels", "--people", "1", "--cameras", "2",
           "--particles", "6", "--size", "160x120", "--repeats", "2", "--json", *args]
    out = subprocess.run(cmd, capture_output=True, text=True, timeout=300)
    assert out.returncode == 0, out.stderr
    return json.loads(out.stdout), out.stderr


def test_json_records():
    records, log = _bench()
    assert "custom" in log  # progress text goes to stderr, stdout is only the JSON
    for r in records:
        assert set(r) == FIELDS
        assert r["p25_ms"] <= r["median_ms"] <= r["p75_ms"]
        assert r["median_ms"] > 0 and r["evals_per_s"] > 0
    backends = {r["backend"] for r in records}
    cues = {(r["backend"], r["cues"]) for r in records if r["case"] == "custom"}
    for b in backends:
        assert {(b, c) for c in ("overlap", "edge", "edge-dt", "colour", "all:edge-dt", "all:edge")} <= cues
    limits = [r for r in records if r["case"] == "limit"]
    assert sorted(r["backend"] for r in limits) == sorted(backends) and all(r["cues"] == "gather" for r in limits)
    custom = [r for r in records if r["case"] == "custom"]
    assert all(r["people"] == 1 and r["cameras"] == 2 and r["particles"] == 6 for r in custom)
    assert all(r["width"] == 160 and r["height"] == 120 and r["points_per_part"] >= 200 for r in custom)
    assert all(r["speedup_vs_numpy"] is not None and r["speedup_vs_numpy"] > 0 for r in records)
    edge = [r for r in custom if r["cues"] in ("edge", "edge-dt")]
    assert all(r["contour_points"] > 0 for r in edge)


def test_no_reference_and_bad_flags():
    records, _ = _bench("--no-reference", "--backend", "numpy")
    assert {r["backend"] for r in records} == {"numpy"}
    assert all(r["speedup_vs_numpy"] is None for r in records)
    cmd = [sys.executable, "-m", "stratapose", "bench", "kernels", "--repeats", "0"]
    out = subprocess.run(cmd, capture_output=True, text=True, timeout=60)
    assert out.returncode == 2 and "--repeats" in out.stderr


@pytest.mark.slow
def test_default_cases():  # pragma: no cover - minutes on a 2-core machine
    cmd = [sys.executable, "-m", "stratapose", "bench", "kernels", "--json", "--repeats", "3"]
    out = subprocess.run(cmd, capture_output=True, text=True, timeout=3600)
    assert out.returncode == 0, out.stderr
    cases = {r["case"] for r in json.loads(out.stdout)}
    assert cases == {"light", "heavy", "limit"}


def test_cue_records_of_builtin_cues():
    """``--cue`` times registered cues through the plugin protocol; two built-in cues in one run
    each get their own context (and backend group)."""
    records, log = _bench("--cue", "overlap", "--cue", "edge", "--backend", "numpy")
    assert "timing overlap, edge" in log
    assert [r["cues"] for r in records] == ["cue:overlap", "cue:edge"]
    for r in records:
        assert set(r) == FIELDS | {"prepare_ms", "evaluate_ms", "pack_ms", "distribution"}
        assert r["distribution"] == "stratapose" and r["speedup_vs_numpy"] == 1.0
        assert r["evaluate_ms"] > 0 and r["lookups_per_s"] > 0
