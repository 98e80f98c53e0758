"""The batch manifest: which takes to track, with per-take overrides.

A manifest is a TOML file (paths relative to it)::

    format_version = 1
    config = "tracker.toml"        # optional: every take's config (the --config flag wins)
    seed = 0                       # optional: every take's seed

    [[takes]]
    name = "bump"                  # OUT/<name>/; default: the scene folder's name
    scene = "takes/bump"           # required
    seed = 3                       # optional, overrides the manifest's seed
    config = "bump.toml"           # optional, overrides the manifest's config
    [takes.overrides]              # optional, a tracker.toml-shaped table merged last
    tracker = { particles = 300 }

Every key is checked; unknown keys, a missing scene, a name used twice and names that are
not ``^[A-Za-z0-9_.-]+$`` are errors naming the manifest and the key.
"""

from __future__ import annotations

import re
import tomllib
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from stratapose.errors import InputError

__all__ = ["Take", "read_takes", "TOP_KEYS", "TAKE_KEYS"]

TOP_KEYS = ("format_version", "config", "seed", "takes")
TAKE_KEYS = ("name", "scene", "seed", "config", "overrides")
NAME = re.compile(r"^[A-Za-z0-9_.-]+$")


@dataclass(frozen=True)
class Take:
    """One take: ``name`` (its folder under OUT), ``scene`` folder, ``config`` file (None:
    defaults), ``seed`` and ``overrides`` (a tracker.toml-shaped dict); ``where`` names its
    origin for messages."""

    name: str
    scene: Path
    config: Path | None = None
    seed: int = 0
    overrides: dict[str, Any] = field(default_factory=dict)
    where: str = ""


def _seed(value: Any, where: str) -> int:
    if isinstance(value, bool) or not isinstance(value, int) or value < 0:
        raise InputError(f"{where}: expected an integer >= 0, got {value!r}")
    return value


def _manifest(path: Path) -> list[Take]:
    try:
        data = tomllib.loads(path.read_text(encoding="utf-8"))
    except OSError as exc:
        raise InputError(f"{path}: cannot read the manifest ({exc.strerror or exc})") from None
    except (tomllib.TOMLDecodeError, UnicodeDecodeError) as exc:
        raise InputError(f"{path}: invalid TOML: {exc}") from None
    for key in data:
        if key not in TOP_KEYS:
            raise InputError(f"{path}: {key}: unknown key (known: {', '.join(TOP_KEYS)})")
    if data.get("format_version") != 1 or isinstance(data.get("format_version"), bool):
        raise InputError(f"{path}: format_version: expected 1, got {data.get('format_version')!r}")
    base = path.parent
    config = data.get("config")
    if config is not None and not isinstance(config, str):
        raise InputError(f"{path}: config: expected a path, got {config!r}")
    seed = _seed(data.get("seed", 0), f"{path}: seed")
    takes = data.get("takes")
    if not isinstance(takes, list) or not takes or not all(isinstance(t, dict) for t in takes):
        raise InputError(f"{path}: takes: expected at least one [[takes]] table with a scene")
    out = []
    for i, t in enumerate(takes):
        where = f"{path}: takes[{i}]"
        for key in t:
            if key not in TAKE_KEYS:
                raise InputError(f"{where}.{key}: unknown key (known: {', '.join(TAKE_KEYS)})")
        scene = t.get("scene")
        if not isinstance(scene, str):
            raise InputError(f"{where}.scene: expected the scene folder's path, got {scene!r}")
        cfg = t.get("config", config)
        if cfg is not None and not isinstance(cfg, str):
            raise InputError(f"{where}.config: expected a path, got {cfg!r}")
        overrides = t.get("overrides", {})
        if not isinstance(overrides, dict):
            raise InputError(f"{where}.overrides: expected a table shaped like tracker.toml, got {overrides!r}")
        name = t.get("name", Path(scene).name)
        out.append(Take(name=name, scene=base / scene, config=base / cfg if cfg else None,
                        seed=_seed(t.get("seed", seed), f"{where}.seed"), overrides=overrides, where=f"{where}.name"))
    return out


def read_takes(items: list[str], config: str | None = None) -> list[Take]:
    """The takes of ``items`` (scene folders and manifests, ``*.toml``, in order); ``config``
    (the --config flag) replaces every take's config file.

    Raises
    ------
    InputError
        A missing item, a bad manifest, a take name used twice or not a plain name.
    """
    takes: list[Take] = []
    for item in items:
        p = Path(item)
        if p.suffix == ".toml" and p.is_file():
            takes += _manifest(p)
        elif p.is_dir():
            takes.append(Take(name=p.resolve().name, scene=p, where=f"TAKES {item}"))
        else:
            raise InputError(f"{item}: neither a scene folder nor a manifest (.toml) file")
    if config is not None:
        takes = [Take(t.name, t.scene, Path(config), t.seed, t.overrides, t.where) for t in takes]
    seen: dict[str, str] = {}
    for t in takes:
        if not isinstance(t.name, str) or not NAME.match(t.name):
            raise InputError(f"{t.where}: a take name must match ^[A-Za-z0-9_.-]+$, got {t.name!r}")
        if t.name in seen:
            raise InputError(f"{t.where}: take name {t.name!r} is used twice (also {seen[t.name]}); give each "
                             f"take its own name in a manifest")
        seen[t.name] = t.where
    return takes
