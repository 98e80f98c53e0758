"""`stratapose demo` (not yet implemented)."""

from __future__ import annotations

import argparse

from stratapose.errors import StrataposeError


def register(sub) -> argparse.ArgumentParser:
    return sub.add_parser("demo", help="(not yet implemented)")


def run(args: argparse.Namespace) -> int:
    raise StrataposeError("'demo' is not implemented yet")
