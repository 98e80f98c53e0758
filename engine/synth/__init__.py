"""The synthetic studio: motions, BVH retargeting, camera ring, renderer, scene writer."""
