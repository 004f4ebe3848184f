"""Ties of scenes/shadow_rays.py's rule: (point, light) pairs where two float32 ray
casters may rightly decide a shadow differently. Shared by the tests that hold two
implementations of the rule to each other (both references; Mitsuba's two variants).

A pair is a tie where the light lies within the float32 slack of the receiver's plane
(a terminator), or a shadow boundary lies within that slack of the shadow ray: the
exact factor changes when the point moves a relative TIE_REL along its plane, or when
the light moves plane_slack of its own distance from the eye along an axis (the light's
position is float32 in a reference, and an occluder close to the light magnifies that
rounding by the ratio of the distances onto the receiver).
"""

from __future__ import annotations

import dataclasses

import numpy as np
from crossrender.references import embree
from crossrender.scenes.shadow_rays import FLOAT32_ULP, SHADOW_ULPS, plane_slack, toward

TIE_REL = 1e-6
AXES = np.vstack([np.eye(3), -np.eye(3)])


def _moved_lights(scene, light) -> list:
    if light.type == "directional":
        step = SHADOW_ULPS * FLOAT32_ULP
        return [dataclasses.replace(light, direction=np.asarray(light.direction, dtype=np.float64) + step * axis)
                for axis in AXES]
    position = np.asarray(light.position, dtype=np.float64)
    step = float(plane_slack((position - scene.camera.eye)[None])[0])
    return [dataclasses.replace(light, position=position + step * axis) for axis in AXES]


def shadow_ties(scene, light, tracer, points, normals) -> np.ndarray:
    """Which of the (N,) pairs of world `points` and geometric `normals` with `light` are ties."""
    if light.type == "directional":
        to_light = np.broadcast_to(-np.asarray(light.direction, dtype=np.float64), points.shape)
        to_light = to_light / np.linalg.norm(to_light, axis=1, keepdims=True)
        height = np.full(len(points), np.inf)
    else:
        segment = np.asarray(light.position, dtype=np.float64) - points
        to_light = segment / np.linalg.norm(segment, axis=1, keepdims=True)
        height = np.einsum("ij,ij->i", segment, toward(normals, to_light))
    terminator = np.abs(height) <= plane_slack(points - scene.camera.eye)
    exact = embree.shadow_factor(scene, points, light, normals=normals, embree=tracer).mean(axis=1)
    helper = np.where(np.abs(normals[:, :1]) < 0.9, [[1.0, 0.0, 0.0]], [[0.0, 1.0, 0.0]])
    first = np.cross(normals, helper)
    first /= np.linalg.norm(first, axis=1, keepdims=True)
    second = np.cross(normals, first)
    step = TIE_REL * np.maximum(np.linalg.norm(points - scene.camera.eye, axis=1), 1.0)[:, None]
    boundary = np.zeros(len(points), dtype=bool)
    for direction in (first, -first, second, -second):
        moved = embree.shadow_factor(scene, points + direction * step, light, normals=normals, embree=tracer)
        boundary |= np.abs(moved.mean(axis=1) - exact) > 0.5
    for moved_light in _moved_lights(scene, light):
        moved = embree.shadow_factor(scene, points, moved_light, normals=normals, embree=tracer)
        boundary |= np.abs(moved.mean(axis=1) - exact) > 0.5
    return terminator | boundary
