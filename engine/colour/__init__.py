"""Colour conventions shared by the scene (chroma keying) and the cue backends (packed HSV)."""
