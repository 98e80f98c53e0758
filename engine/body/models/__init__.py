"""The built-in body models: ``paper-22`` (the paper's) and ``neck-25`` (with a head rotation)."""
