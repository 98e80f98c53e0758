"""`stratapose show` (not yet implemented)."""

from __future__ import annotations

import argparse

from stratapose.errors import StrataposeError


def register(sub) -> argparse.ArgumentParser:
    return sub.add_parser("show", help="(not yet implemented)")


def run(args: argparse.Namespace) -> int:
    raise StrataposeError("'show' is not implemented yet")
