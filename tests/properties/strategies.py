"""Random scenes and cameras for the property-based tests, as scene-file text (so the
loader is exercised too)."""

from __future__ import annotations

import json
import math

from hypothesis import strategies as st

finite = dict(allow_nan=False, allow_infinity=False)


def _vec(values) -> str:
    return json.dumps([float(v) for v in values])


@st.composite
def camera(draw, width=None, height=None):
    distance = draw(st.floats(3.0, 12.0, **finite))
    theta = draw(st.floats(0.15, math.pi - 0.15, **finite))
    phi = draw(st.floats(0.0, 2 * math.pi, **finite))
    eye = (distance * math.sin(theta) * math.cos(phi), distance * math.cos(theta),
           distance * math.sin(theta) * math.sin(phi))
    w = width or draw(st.integers(8, 40))
    h = height or draw(st.integers(8, 30))
    fov = draw(st.floats(20.0, 90.0, **finite))
    return {"eye": eye, "target": (0.0, 0.0, 0.0), "fov": fov, "width": w, "height": h}


@st.composite
def mesh(draw, index: int):
    kind = draw(st.sampled_from(["triangles", "box", "sphere", "quad"]))
    centre = [draw(st.floats(-1.5, 1.5, **finite)) for _ in range(3)]
    if kind == "triangles":
        count = draw(st.integers(1, 6))
        vertices = [[c + draw(st.floats(-1.5, 1.5, **finite)) for c in centre] for _ in range(3 * count)]
        faces = [[3 * k, 3 * k + 1, 3 * k + 2] for k in range(count)]
        return f"vertices = {json.dumps(vertices)}\nfaces = {json.dumps(faces)}\n", False
    if kind == "box":
        size = [draw(st.floats(0.2, 2.0, **finite)) for _ in range(3)]
        low = [c - s / 2 for c, s in zip(centre, size)]
        high = [c + s / 2 for c, s in zip(centre, size)]
        return f"box = {{ min = {_vec(low)}, max = {_vec(high)} }}\n", True
    if kind == "sphere":
        radius = draw(st.floats(0.2, 1.5, **finite))
        return f"sphere = {{ center = {_vec(centre)}, radius = {radius}, subdivisions = {draw(st.integers(0, 2))} }}\n", True
    size = [draw(st.floats(0.5, 3.0, **finite)) for _ in range(2)]
    normal = [draw(st.floats(-1.0, 1.0, **finite)) for _ in range(3)]
    normal[1] = abs(normal[1]) + 0.1
    return f"quad = {{ center = {_vec(centre)}, normal = {_vec(normal)}, size = {_vec(size)} }}\n", False


@st.composite
def material(draw, name: str, transparent: bool):
    colour = lambda: _vec(draw(st.floats(0.0, 1.0, **finite)) for _ in range(3))  # noqa: E731
    text = (f'[[materials]]\nname = "{name}"\nka = {colour()}\nkd = {colour()}\nks = {colour()}\n'
            f"shininess = {draw(st.floats(1.0, 200.0, **finite))}\n")
    if transparent and draw(st.booleans()):
        text += f"kt = {draw(st.floats(0.0, 0.9, **finite))}\n"
    return text


@st.composite
def light(draw):
    intensity = _vec(draw(st.floats(0.0, 2.0, **finite)) for _ in range(3))
    kind = draw(st.sampled_from(["point", "directional"]))
    if kind == "point":
        position = [draw(st.floats(-6.0, 6.0, **finite)) for _ in range(3)]
        position[1] = abs(position[1]) + 2.5
        attenuation = draw(st.sampled_from([[1.0, 0.0, 0.0], [0.0, 0.0, 1.0], [1.0, 0.1, 0.01]]))
        return (f'[[lights]]\ntype = "point"\nposition = {_vec(position)}\nintensity = {intensity}\n'
                f"attenuation = {_vec(attenuation)}\n"), intensity
    direction = [draw(st.floats(-1.0, 1.0, **finite)) for _ in range(3)]
    direction[1] = -abs(direction[1]) - 0.2
    return f'[[lights]]\ntype = "directional"\ndirection = {_vec(direction)}\nintensity = {intensity}\n', intensity


@st.composite
def scene_text(draw, transparent: bool = False, shadows: bool = False, width=None, height=None):
    """(TOML text, description of what was drawn) of a random scene."""
    cam = draw(camera(width, height))
    count = draw(st.integers(1, 3))
    parts = ['name = "random"\n',
             f"[camera]\neye = {_vec(cam['eye'])}\ntarget = {_vec(cam['target'])}\nfov_y = {cam['fov']}\n"
             f"width = {cam['width']}\nheight = {cam['height']}\nnear = 0.1\nfar = 100.0\n",
             f"[render]\nbackground = {_vec(draw(st.floats(0.0, 0.3, **finite)) for _ in range(3))}\n",
             f"[ambient]\nintensity = {_vec(draw(st.floats(0.0, 0.3, **finite)) for _ in range(3))}\n",
             f"[effects]\nshadows = {'true' if shadows else 'false'}\n"]
    for k in range(count):
        parts.append(draw(material(f"m{k}", transparent)))
    for k in range(count):
        geometry, closed = draw(mesh(k))
        parts.append(f'[[meshes]]\nname = "mesh{k}"\nmaterial = "m{k}"\n{geometry}')
    for _ in range(draw(st.integers(1, 3))):
        parts.append(draw(light())[0])
    return "\n".join(parts)
