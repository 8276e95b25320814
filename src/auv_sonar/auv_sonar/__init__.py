"""Synthetic 61-beam forward-looking sonar node (ray casting against spheres, cylinders and boxes)."""
