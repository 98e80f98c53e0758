"""`stratapose info`: versions, OpenCL platforms and devices, the PoCL kernel cache."""

from __future__ import annotations

import argparse
import platform
import sys

from stratapose import __version__
from stratapose.backends.opencl_env import prepare_pocl
from stratapose.versions import package_versions


def register(sub) -> argparse.ArgumentParser:
    p = sub.add_parser("info", help="print versions and the OpenCL platforms and devices found")
    p.add_argument("--threads", type=int, default=None, help="PoCL worker threads")
    return p


def run(args: argparse.Namespace) -> int:
    cache = prepare_pocl(args.threads)  # before the first platform query
    print(f"stratapose {__version__}")
    print(f"python {sys.version.split()[0]} ({platform.machine()}, {platform.system()})")
    for name, v in package_versions().items():
        if name != "stratapose":
            print(f"  {name}: {v}")
    print(f"PoCL kernel cache: {cache}")
    try:
        import pyopencl as cl

        platforms = cl.get_platforms()
    except Exception as exc:  # no ICD, no pyopencl: report, do not crash
        print(f"OpenCL: unavailable ({type(exc).__name__}: {exc})")
        return 0
    if not platforms:
        print("OpenCL: no platforms found")
    for i, plat in enumerate(platforms):
        print(f"OpenCL platform {i}: {plat.name} ({plat.version})")
        try:
            devices = plat.get_devices()
        except Exception as exc:
            print(f"  no devices ({exc})")
            continue
        for j, dev in enumerate(devices):
            print(
                f"  device {j}: {dev.name.strip()}  compute units {dev.max_compute_units}, "
                f"global memory {dev.global_mem_size // (1 << 20)} MiB, {dev.version}"
            )
    return 0
