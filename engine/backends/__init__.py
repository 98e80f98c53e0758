"""Cue evaluation backends: OpenCL kernels (PoCL) and the NumPy reference."""
