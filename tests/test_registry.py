from __future__ import annotations

import sys
import textwrap
from pathlib import Path

import pytest

from stratapose.errors import PluginError
from stratapose.plugin.hookspecs import hookimpl
from stratapose.plugin.records import CueRecord, DynamicsRecord
from stratapose.plugin.registry import load_registry


def _make_dist(site: Path, dist: str, entries: dict[str, str], modules: dict[str, str]) -> None:
    info = site / f"{dist}-0.1.dist-info"
    info.mkdir(parents=True)
    (info / "METADATA").write_text(f"Metadata-Version: 2.1\nName: {dist}\nVersion: 0.1\n")
    lines = "\n".join(f"{k} = {v}" for k, v in entries.items())
    (info / "entry_points.txt").write_text(f"[stratapose]\n{lines}\n")
    for mod, src in modules.items():
        (site / f"{mod}.py").write_text(textwrap.dedent(src))


GOOD = """
from stratapose.plugin.hookspecs import hookimpl
from stratapose.plugin.records import CueRecord

class Cue:
    pass

@hookimpl
def stratapose_register_cues():
    return [CueRecord(name="{name}", factory=Cue, description="a test cue")]
"""


@pytest.fixture
def site(tmp_path, monkeypatch):
    site = tmp_path / "site"
    site.mkdir()
    monkeypatch.syspath_prepend(str(site))
    yield site
    for mod in [m for m in sys.modules if m.startswith("sp_test_")]:
        del sys.modules[mod]


def test_entry_point_plugin_is_found_and_broken_ones_are_skipped(site):
    _make_dist(site, "good-cue", {"good": "sp_test_good"}, {"sp_test_good": GOOD.format(name="red")})
    _make_dist(site, "broken-cue", {"broken": "sp_test_broken"}, {"sp_test_broken": "raise RuntimeError('boom')\n"})
    _make_dist(
        site,
        "typo-cue",
        {"typo": "sp_test_typo"},
        {
            "sp_test_typo": """
            from stratapose.plugin.hookspecs import hookimpl
            @hookimpl
            def stratapose_register_cuez():
                return []
            """
        },
    )
    reg = load_registry(builtins=[])
    assert reg.cue("red").description == "a test cue"
    assert [r for r in reg.rows() if r[1] == "red"][0][2] == "good-cue"
    assert len(reg.broken) == 2
    text = "\n".join(reg.broken)
    assert "broken" in text and "boom" in text and "broken-cue" in text
    assert "stratapose_register_cuez" in text and "typo-cue" in text
    with pytest.raises(PluginError, match="boom|cuez"):
        load_registry(builtins=[], strict=True)


def test_duplicate_names_name_both_distributions(site):
    _make_dist(site, "first-dist", {"a": "sp_test_a"}, {"sp_test_a": GOOD.format(name="same")})
    _make_dist(site, "second-dist", {"b": "sp_test_b"}, {"sp_test_b": GOOD.format(name="same")})
    with pytest.raises(PluginError) as err:
        load_registry(builtins=[])
    assert "first-dist" in str(err.value) and "second-dist" in str(err.value)


def test_records_validate_themselves():
    with pytest.raises(PluginError, match="name"):
        CueRecord(name="Bad Name", factory=object)
    with pytest.raises(PluginError, match="callable"):
        DynamicsRecord(name="ok", factory=3)
    with pytest.raises(PluginError, match="per_camera"):
        CueRecord(name="ok", factory=object, per_camera="yes")


def test_wrong_record_type_and_unknown_name_are_reported():
    class P:
        @hookimpl
        def stratapose_register_cues(self):
            return [DynamicsRecord(name="x", factory=object)]

    reg = load_registry(builtins=[], use_entry_points=False, extra_plugins=[("p", P())])
    assert reg.broken and "CueRecord" in reg.broken[0]
    with pytest.raises(PluginError, match="known: none"):
        reg.cue("x")


def test_observer_hooks_are_called():
    seen = []

    class Obs:
        @hookimpl
        def stratapose_frame_end(self, frame, estimates):
            seen.append((frame, sorted(estimates)))

    reg = load_registry(builtins=[], use_entry_points=False, extra_plugins=[("obs", Obs())])
    reg.hook.stratapose_frame_end(frame=3, estimates={"alice": {}})
    assert seen == [(3, ["alice"])]
