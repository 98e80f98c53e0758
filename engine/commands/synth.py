"""`stratapose synth` (not yet implemented)."""

from __future__ import annotations

import argparse

from stratapose.errors import StrataposeError


def register(sub) -> argparse.ArgumentParser:
    return sub.add_parser("synth", help="(not yet implemented)")


def run(args: argparse.Namespace) -> int:
    raise StrataposeError("'synth' is not implemented yet")
