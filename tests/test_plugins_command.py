"""`stratapose plugins [--json] [--strict]`."""

from __future__ import annotations

import json
import sys
import textwrap
from pathlib import Path

import pytest

from stratapose.cli import main

#: The built-ins the issue asks for, by kind.
BUILTINS = {
    "cues": {"overlap", "edge", "edge-dt", "colour"},
    "dynamics": {"paper"},
    "body_models": {"paper-22"},
}

GOOD = """
from stratapose.plugin.hookspecs import hookimpl
from stratapose.plugin.records import CueRecord, DynamicsRecord

class Thing:
    pass

@hookimpl
def stratapose_register_cues():
    return [CueRecord(name="{cue}", factory=Thing, per_camera=True, description="a cue for the test")]

@hookimpl
def stratapose_register_dynamics():
    return [DynamicsRecord(name="still-test", factory=Thing, description="dynamics for the test")]
"""

TYPO = """
from stratapose.plugin.hookspecs import hookimpl

@hookimpl
def stratapose_register_cuez():
    return []
"""


def _dist(site: Path, dist: str, entry: str, module: str, source: str) -> None:
    info = site / f"{dist.replace('-', '_')}-0.1.dist-info"
    info.mkdir(parents=True)
    (info / "METADATA").write_text(f"Metadata-Version: 2.1\nName: {dist}\nVersion: 0.1\n")
    (info / "entry_points.txt").write_text(f"[stratapose]\n{entry} = {module}\n")
    (site / f"{module}.py").write_text(textwrap.dedent(source))


@pytest.fixture
def site(tmp_path, monkeypatch):
    site = tmp_path / "site"
    site.mkdir()
    monkeypatch.syspath_prepend(str(site))
    yield site
    for mod in [m for m in sys.modules if m.startswith("sp_cmd_")]:
        del sys.modules[mod]


def _run(capsys, *argv: str) -> tuple[int, str, str]:
    code = main(["plugins", *argv])
    out, err = capsys.readouterr()
    return code, out, err


def _section(text: str, heading: str) -> list[str]:
    """The lines of one section of the text listing (after ``heading (n):``, up to a blank line)."""
    lines = text.splitlines()
    start = next(i for i, line in enumerate(lines) if line.startswith(heading + " ("))
    body = []
    for line in lines[start + 1:]:
        if not line.strip():
            break
        body.append(line)
    return body


def test_text_lists_the_builtins_with_their_distribution(capsys):
    code, out, _ = _run(capsys)
    assert code == 0
    for kind, heading in (("cues", "cues"), ("dynamics", "dynamics models"), ("body_models", "body models")):
        rows = [line.split() for line in _section(out, heading)[1:]]  # skip the column header
        by_name = {r[0]: r for r in rows}
        assert BUILTINS[kind] <= set(by_name), (kind, out)
        for name in BUILTINS[kind]:
            assert by_name[name][1] == "stratapose"
            assert len(by_name[name]) > 2  # a description follows
    lines = out.splitlines()
    at = [i for i, line in enumerate(lines) if line.startswith("broken plugins (")]
    assert len(at) == 1
    assert not any(line.startswith(("cues (", "dynamics models (", "body models (")) for line in lines[at[0]:])


def test_json_parses_and_names_distributions(capsys):
    code, out, _ = _run(capsys, "--json")
    assert code == 0
    info = json.loads(out)
    assert set(info) == {"cues", "dynamics", "body_models", "broken"}
    assert isinstance(info["broken"], list)
    for kind, names in BUILTINS.items():
        rows = {r["name"]: r for r in info[kind]}
        assert names <= set(rows)
        for name in names:
            assert rows[name]["distribution"] == "stratapose"
            assert rows[name]["plugin"].startswith("stratapose.plugins.")
            assert rows[name]["description"]
    assert all(r["per_camera"] is False for r in info["cues"] if r["name"] in BUILTINS["cues"])


def test_broken_plugins_are_reported_and_strict_fails(site, capsys):
    _dist(site, "sp-cmd-good", "good", "sp_cmd_good", GOOD.format(cue="tinted"))
    _dist(site, "sp-cmd-broken", "broken", "sp_cmd_broken", "raise ImportError('no such thing: libfoo')\n")
    _dist(site, "sp-cmd-typo", "typo", "sp_cmd_typo", TYPO)

    code, out, _ = _run(capsys)
    assert code == 0
    cue_rows = {line.split()[0]: line.split() for line in _section(out, "cues")[1:]}
    assert cue_rows["tinted"][1] == "sp-cmd-good"
    assert "[per camera]" in " ".join(cue_rows["tinted"])
    dyn_rows = {line.split()[0]: line.split() for line in _section(out, "dynamics models")[1:]}
    assert dyn_rows["still-test"][1] == "sp-cmd-good"
    broken = _section(out, "broken plugins")
    assert out.splitlines()[-len(broken) - 1].startswith("broken plugins (2)")  # at the end
    text = "\n".join(broken)
    assert "broken" in text and "sp-cmd-broken" in text and "libfoo" in text
    assert "stratapose_register_cuez" in text and "sp-cmd-typo" in text

    code, out, _ = _run(capsys, "--json")
    assert code == 0
    info = json.loads(out)
    assert len(info["broken"]) == 2
    assert {"name": "tinted", "distribution": "sp-cmd-good", "plugin": "sp-cmd-good:good",
            "description": "a cue for the test", "per_camera": True} in info["cues"]

    code, out, _ = _run(capsys, "--strict")
    assert code == 1 and "libfoo" in out


def test_name_conflict_with_a_builtin_names_both_distributions(site, capsys):
    _dist(site, "sp-cmd-clash", "clash", "sp_cmd_clash", GOOD.format(cue="overlap"))
    code, out, err = _run(capsys)
    assert code == 1
    assert "'overlap'" in err and "distribution sp-cmd-clash" in err and "distribution stratapose " in err
