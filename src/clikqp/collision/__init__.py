"""Collision geometry: obstacles fixed in the world, the robot's bodies and their distances.

`shapes` holds the obstacles (`Sphere`, `Capsule`, `Box`) and the closest-point routines;
`bodies` the robot's collision bodies (capsules for the closed-form arms, the URDF's
geometry through Pinocchio and coal) and `make_collision_geometry`.
"""

from clikqp.collision.bodies import CollisionGeometry, make_collision_geometry
from clikqp.collision.shapes import Box, Capsule, Obstacle, Sphere

__all__ = ["Box", "Capsule", "CollisionGeometry", "Obstacle", "Sphere", "make_collision_geometry"]
