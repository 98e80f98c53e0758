"""`stratapose validate` (not yet implemented)."""

from __future__ import annotations

import argparse

from stratapose.errors import StrataposeError


def register(sub) -> argparse.ArgumentParser:
    return sub.add_parser("validate", help="(not yet implemented)")


def run(args: argparse.Namespace) -> int:
    raise StrataposeError("'validate' is not implemented yet")
