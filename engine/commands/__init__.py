"""One module per subcommand; each defines ``register(subparsers)`` and ``run(args) -> int``."""

COMMANDS = ["info", "synth", "scene", "calib", "init", "show", "validate", "demo", "bench", "evaluate", "track", "model", "plugins"]
