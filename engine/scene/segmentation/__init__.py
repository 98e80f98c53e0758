"""Silhouettes of a scene: ``[segmentation]`` settings, the ``chroma`` keyer, mask cleaning.

Modules, lowest first: :mod:`~stratapose.scene.segmentation.settings` (the
``[segmentation]`` table), :mod:`~stratapose.scene.segmentation.cleanup` (small blobs and
holes), :mod:`~stratapose.scene.segmentation.chroma` (the chroma keyer),
:mod:`~stratapose.scene.segmentation.silhouettes` (per-frame silhouettes of a loaded scene,
from the keyer or from ``masks/``). This package imports none of them, so that the scene
model can import the settings without the keyer.
"""
