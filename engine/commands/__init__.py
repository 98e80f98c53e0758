"""One module per subcommand; each defines ``register(subparsers)`` and ``run(args) -> int``."""

COMMANDS = ["info", "synth", "scene", "calib", "init", "model", "masks", "show", "validate", "demo", "bench",
            "evaluate", "track", "plugins", "export", "render", "plot", "batch"]
