"""Built-in plugins of stratapose (cues, dynamics, body models), registered explicitly."""
