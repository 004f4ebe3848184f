"""A tiny scene that takes every kernel through the same types a real render uses.

Built from the model classes directly (no file), so compiling needs nothing on disk.
"""

from __future__ import annotations

import numpy as np
from crossrender.scenes.model import (
    Camera,
    EffectSwitches,
    Light,
    Material,
    Mesh,
    RenderSettings,
    Scene,
    ShadowSettings,
)


def tiny_scene(shadows: bool = True) -> Scene:
    """Every light, a transparent pane and fresnel; its lights cast shadows if `shadows`."""
    grey = np.full(3, 0.5)
    material = Material(name="m", ka=grey, kd=grey, ks=grey, shininess=8.0, fresnel=0.04)
    glass = Material(name="glass", ka=grey, kd=grey, ks=grey, kt=np.full(3, 0.5))
    mesh = Mesh(
        name="t",
        material="m",
        material_index=0,
        closed=False,
        vertices=np.array([[-1.0, -1.0, 0.0], [1.0, -1.0, 0.0], [0.0, 1.0, 0.0]]),
        triangles=np.array([[0, 1, 2]], dtype=np.int64),
        triangle_polygon=np.array([0], dtype=np.int64),
        normals=np.array([[0.0, 0.0, 1.0]] * 3),
        source="inline",
    )
    lights = [
        Light(type="point", intensity=np.ones(3), position=np.array([0.0, 0.0, 2.0]), casts_shadows=shadows),
        Light(type="directional", intensity=np.ones(3), direction=np.array([0.0, 0.0, -1.0]),
              casts_shadows=shadows),
        Light(
            type="spot", intensity=np.ones(3), position=np.array([0.0, 0.0, 3.0]),
            direction=np.array([0.0, 0.0, -1.0]), exponent=2.0, cutoff=45.0, casts_shadows=shadows,
        ),
    ]
    return Scene(
        name="warm-up",
        description="compiles the kernels",
        camera=Camera(eye=np.array([0.0, 0.0, 3.0]), target=np.zeros(3), up=np.array([0.0, 1.0, 0.0]),
                      width=8, height=8),
        render=RenderSettings(),
        effect_switches=EffectSwitches(),
        ambient=np.full(3, 0.1),
        # the kernels' types do not depend on the resolution; 1024^2 maps made warm-up take seconds
        shadows=ShadowSettings(resolution=8),
        materials={"m": material, "glass": glass},
        meshes=[mesh, Mesh(
            name="pane", material="glass", material_index=1, closed=False,
            vertices=np.array([[-0.5, -0.5, 0.5], [0.5, -0.5, 0.5], [0.0, 0.5, 0.5]]),
            triangles=np.array([[0, 1, 2]], dtype=np.int64), triangle_polygon=np.array([0], dtype=np.int64),
            normals=None, source="inline",
        )],
        lights=lights,
        tolerances={},
    )
