"""``stratapose bench longrun``: memory and speed over a long run.

A short synth take (``take_frames`` frames) is decoded once and replayed through the library
API's frame source (:class:`stratapose.MemorySource`, frame ``f`` showing frame
``f % take_frames``) for ``frames`` frames; the process's resident set size (RSS, from
``/proc/self/statm``) and the seconds per frame are sampled every ``every`` frames after a
warm-up. Flat means: the RSS spread (max - min) within 5 % of its median, and the per-frame
time of the last quarter within 25 % of the first quarter's (the 5 % criterion applies to
memory; time on a shared machine is noisier, so its drift is reported and judged separately).
"""

from __future__ import annotations

import os
import tempfile
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

__all__ = ["run_longrun", "format_longrun", "rss_bytes"]


def rss_bytes() -> int:
    """The resident set size of this process in bytes (0 where /proc is missing)."""
    try:
        with open("/proc/self/statm") as fh:
            return int(fh.read().split()[1]) * os.sysconf("SC_PAGE_SIZE")
    except (OSError, ValueError, IndexError):
        return 0


def run_longrun(frames: int = 10_000, take_frames: int = 100, every: int = 100, warmup: int = 500,
                particles: int = 200, cameras: int = 3, size: tuple[int, int] = (160, 120),
                backend: str = "auto", seed: int = 0, log: Callable[[str], None] = print) -> dict[str, Any]:
    """Run the long replay; returns the samples and the verdicts (see the module)."""
    import stratapose
    from stratapose.scene.reader import FrameReader

    with tempfile.TemporaryDirectory() as tmp:
        take = Path(tmp) / "take"
        stratapose.synthesise(take, people=1, cameras=cameras, num_frames=take_frames, size=size, seed=seed)
        scene = stratapose.load_scene(take)
        with FrameReader(scene) as reader:
            images = [reader.read(f) for f in scene.frames]
    first = scene.frames[0]

    def replay(f: int) -> list[np.ndarray]:
        return images[(f - first) % take_frames]

    source = stratapose.MemorySource(scene.rig, [(p.id, p.person) for p in scene.people], scene.init, replay,
                                     fps=scene.fps, frames=range(first, first + frames))
    cfg = stratapose.load_config(overrides={"tracker": {"particles": particles}})
    samples: list[dict[str, float]] = []
    t_block = time.perf_counter()
    n = 0
    for result in stratapose.track(source, cfg, seed=seed, backend=backend):
        n += 1
        if n % every == 0:
            now = time.perf_counter()
            if n > warmup:
                samples.append({"frame": n, "rss_mb": rss_bytes() / 2**20, "s_per_frame": (now - t_block) / every})
                if len(samples) % 10 == 0:
                    last = samples[-1]
                    log(f"frame {n}: RSS {last['rss_mb']:.1f} MB, {last['s_per_frame'] * 1e3:.2f} ms/frame")
            t_block = now
    rss = np.array([s["rss_mb"] for s in samples])
    spf = np.array([s["s_per_frame"] for s in samples])
    q = max(1, len(spf) // 4)
    spread = float((rss.max() - rss.min()) / np.median(rss)) if len(rss) else float("nan")
    drift = float(np.median(spf[-q:]) / np.median(spf[:q]) - 1) if len(spf) else float("nan")
    return {"frames": n, "take_frames": take_frames, "particles": particles, "cameras": cameras,
            "size": list(size), "backend": backend, "warmup": warmup, "every": every, "samples": samples,
            "rss_first_mb": float(rss[0]) if len(rss) else None, "rss_last_mb": float(rss[-1]) if len(rss) else None,
            "rss_spread": spread, "rss_flat": bool(spread <= 0.05),
            "ms_per_frame_first_quarter": float(np.median(spf[:q]) * 1e3) if len(spf) else None,
            "ms_per_frame_last_quarter": float(np.median(spf[-q:]) * 1e3) if len(spf) else None,
            "time_drift": drift, "time_flat": bool(abs(drift) <= 0.25)}


def format_longrun(r: dict[str, Any]) -> str:
    return "\n".join([
        f"long run: {r['frames']} frames replaying a {r['take_frames']}-frame take ({r['cameras']} cameras "
        f"{r['size'][0]}x{r['size'][1]}, {r['particles']} particles, backend {r['backend']}), sampled every "
        f"{r['every']} frames after {r['warmup']}",
        f"  RSS        {r['rss_first_mb']:.1f} MB -> {r['rss_last_mb']:.1f} MB, spread {r['rss_spread']:.2%} of the "
        f"median ({'flat' if r['rss_flat'] else 'NOT flat'}: <= 5 %)",
        f"  per frame  {r['ms_per_frame_first_quarter']:.2f} ms (first quarter) -> "
        f"{r['ms_per_frame_last_quarter']:.2f} ms (last quarter), drift {r['time_drift']:+.1%} "
        f"({'flat' if r['time_flat'] else 'NOT flat'}: within 25 %)",
    ])
