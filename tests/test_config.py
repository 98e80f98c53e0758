from __future__ import annotations

import pytest

from stratapose.tracking.config import DEFAULTS, load_config
from stratapose.errors import InputError


def test_defaults_and_paper_preset():
    cfg = load_config()
    assert cfg["tracker"]["cues"] == ["overlap", "edge-dt", "colour"]
    assert cfg["tracker"]["occlusion"] is True
    paper = load_config(preset="paper")
    assert paper["tracker"]["cues"] == ["overlap", "edge", "colour"]
    assert paper["tracker"]["occlusion"] is False
    # the paper weights particles by their fitness itself; the default samples as sharply
    # (beta 2 with exponent 3.0625 = beta 3.5 with exponent 1) and reports beta 2's fitness
    assert paper["tracker"]["weight_exponent"] == 1.0 and cfg["tracker"]["weight_exponent"] > 1.0
    for part, b in cfg["beta"].items():
        assert b * cfg["tracker"]["weight_exponent"] ** 0.5 == pytest.approx(paper["beta"][part])
    assert DEFAULTS["tracker"]["cues"] == ["overlap", "edge-dt", "colour"]  # not mutated


def test_file_overrides_and_third_party_weight(tmp_path):
    p = tmp_path / "tracker.toml"
    p.write_text('[tracker]\nparticles = 64\ncues = ["overlap", "red"]\n[weights]\nred = 0.3\n[beta]\nl_arm = 2.5\n')
    cfg = load_config(p)
    assert cfg["tracker"]["particles"] == 64
    assert cfg["weights"]["red"] == 0.3 and cfg["weights"]["overlap"] == DEFAULTS["weights"]["overlap"]
    assert cfg["beta"]["l_arm"] == 2.5 and cfg["beta"]["torso"] == DEFAULTS["beta"]["torso"]


@pytest.mark.parametrize(
    "text, needle",
    [
        ("[tracker]\nparticle = 5\n", "tracker.particle"),
        ("[trackr]\n", "[trackr]"),
        ("[tracker]\nparticles = 'many'\n", "tracker.particles"),
        ("[tracker]\ncompromise = 'min'\n", "tracker.compromise"),
        ("[beta]\nhead = \"steep\"\n", "beta.head"),
        ("[beta]\ntorso = -1.0\n", "beta.torso"),
        ("[tracker]\nweight_exponent = 0.0\n", "tracker.weight_exponent"),
        ("[tracker\n", "not valid TOML"),
    ],
)
def test_bad_configs_name_file_and_key(tmp_path, text, needle):
    p = tmp_path / "tracker.toml"
    p.write_text(text)
    with pytest.raises(InputError) as err:
        load_config(p)
    assert str(p) in str(err.value) and needle in str(err.value)


def test_missing_file_and_unknown_preset(tmp_path):
    with pytest.raises(InputError, match="not found"):
        load_config(tmp_path / "nope.toml")
    with pytest.raises(InputError, match="preset"):
        load_config(preset="fast")
