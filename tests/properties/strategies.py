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


def _unit(draw, low_y=-1.0):
    """A unit vector whose y is at least low_y."""
    y = draw(st.floats(low_y, 1.0, **finite))
    phi = draw(st.floats(0.0, 2 * math.pi, **finite))
    r = math.sqrt(max(1.0 - y * y, 0.0))
    return [r * math.cos(phi), y, r * math.sin(phi)]


def _frame(normal):
    """Two unit vectors spanning the plane of `normal` (SCENE_FORMAT.md's quad axes)."""
    r = (0.0, 1.0, 0.0) if abs(normal[1]) <= 0.999 else (1.0, 0.0, 0.0)
    u = (r[1] * normal[2] - r[2] * normal[1], r[2] * normal[0] - r[0] * normal[2], r[0] * normal[1] - r[1] * normal[0])
    length = math.sqrt(sum(c * c for c in u))
    u = tuple(c / length for c in u)
    v = (normal[1] * u[2] - normal[2] * u[1], normal[2] * u[0] - normal[0] * u[2], normal[0] * u[1] - normal[1] * u[0])
    return u, v


def _plus(a, b, scale=1.0):
    return [x + scale * y for x, y in zip(a, b)]


SHADOW_CAMERA = ("[camera]\neye = {eye}\ntarget = {target}\nfov_y = {fov}\nwidth = 32\nheight = 24\n"
                 "near = 0.01\nfar = 100.0\n")


@st.composite
def occluder_near_light_scene(draw):
    """A point light, a small occluder 1e-4 to 1 from it, and a receiver plane beyond
    whose shadow the occluder casts, seen by a camera on the light's side."""
    height = 10.0 ** draw(st.floats(-4.0, 0.0, **finite))  # the occluder's distance from the light
    axis = _unit(draw)  # from the light toward the receiver
    light = [draw(st.floats(-1.0, 1.0, **finite)) for _ in range(3)]
    distance = draw(st.floats(1.5, 4.0, **finite))  # light to receiver
    receiver = _plus(light, axis, distance)
    tilt = _unit(draw)
    normal = [-a + 0.6 * t for a, t in zip(axis, tilt)]  # the receiver faces the light
    occluder = _plus(light, axis, height)
    # a shadow about a third of the view wide: size / height = shadow / distance
    size = height * draw(st.floats(0.3, 0.8, **finite)) / distance
    side = [-a for a in axis]
    eye = _plus(_plus(light, side, 2.5), _unit(draw), 1.0)
    grazing = draw(st.booleans())
    extra = ""
    if grazing:
        # a second light nearly in the receiver's plane (N.L about 1e-3), beyond the occluder
        extra = (f'[[lights]]\ntype = "directional"\ndirection = {_vec(_plus(axis, normal, -1e-3))}\n'
                 "intensity = 0.5\n")
    return (
        'name = "occluder-near-light"\n'
        + SHADOW_CAMERA.format(eye=_vec(eye), target=_vec(receiver), fov=draw(st.floats(40.0, 80.0, **finite)))
        + "[ambient]\nintensity = 0.05\n"
        + '[[materials]]\nname = "m"\nkd = 0.8\n'
        + f'[[meshes]]\nname = "receiver"\nmaterial = "m"\n'
          f"quad = {{ center = {_vec(receiver)}, normal = {_vec(normal)}, size = [8.0, 8.0] }}\n"
        + f'[[meshes]]\nname = "occluder"\nmaterial = "m"\n'
          f"quad = {{ center = {_vec(occluder)}, normal = {_vec(side)}, size = [{size}, {size}] }}\n"
        + f'[[lights]]\ntype = "point"\nposition = {_vec(light)}\nintensity = 2.0\n' + extra
    )


@st.composite
def coplanar_receivers_scene(draw):
    """Two or three coplanar, overlapping quads under a box that shadows them, lit by a
    point light 1e-4 to 1 above their plane and a directional light."""
    normal = _unit(draw, low_y=0.3)
    u, v = _frame(normal)
    centre = [draw(st.floats(-2.0, 2.0, **finite)) for _ in range(3)]
    quads = []
    for k in range(draw(st.integers(2, 3))):
        offset = _plus(_plus(centre, u, draw(st.floats(-0.5, 0.5, **finite))), v, draw(st.floats(-0.5, 0.5, **finite)))
        quads.append(f'[[meshes]]\nname = "floor{k}"\nmaterial = "m{k % 2}"\n'
                     f"quad = {{ center = {_vec(offset)}, normal = {_vec(normal)}, size = [3.0, 3.0] }}\n")
    lift = 10.0 ** draw(st.floats(-4.0, 0.0, **finite))
    light = _plus(_plus(centre, u, -2.0), normal, lift)
    box_centre = _plus(centre, normal, 0.3)
    box = (f'[[meshes]]\nname = "box"\nmaterial = "m0"\nclosed = true\n'
           f"box = {{ min = {_vec([c - 0.25 for c in box_centre])}, max = {_vec([c + 0.25 for c in box_centre])} }}\n")
    eye = _plus(centre, normal, draw(st.floats(3.0, 6.0, **finite)))
    eye = _plus(eye, u, draw(st.floats(-1.0, 1.0, **finite)))
    direction = _plus([-c for c in normal], u, draw(st.floats(-1.0, 1.0, **finite)))
    return (
        'name = "coplanar-receivers"\n'
        + SHADOW_CAMERA.format(eye=_vec(eye), target=_vec(centre), fov=draw(st.floats(30.0, 70.0, **finite)))
        + "[ambient]\nintensity = 0.05\n"
        + '[[materials]]\nname = "m0"\nkd = [0.7, 0.6, 0.5]\n[[materials]]\nname = "m1"\nkd = [0.5, 0.6, 0.7]\n'
        + "".join(quads) + box
        + f'[[lights]]\ntype = "point"\nposition = {_vec(light)}\nintensity = 4.0\n'
        + f'[[lights]]\ntype = "directional"\ndirection = {_vec(direction)}\nintensity = 0.6\n'
    )


@st.composite
def clip_plane_scene(draw):
    """Triangles lying exactly on the near plane and on the far plane, and one crossing
    each, for a camera looking down -z (perspective, 20 to 120 degrees, or
    orthographic), near 1e-3 to 1."""
    near = 10.0 ** draw(st.floats(-3.0, 0.0, **finite))
    far = near * draw(st.floats(20.0, 200.0, **finite))
    orthographic = draw(st.booleans())
    fov = draw(st.floats(20.0, 120.0, **finite))
    eye = [draw(st.sampled_from([0.0, 0.5, 3.25])), draw(st.sampled_from([0.0, 0.25])), 0.0]

    def half_height(depth):
        return 1.0 if orthographic else depth * math.tan(math.radians(fov) / 2)

    def on_plane(name, depth, material):
        h = half_height(depth)
        a = [draw(st.floats(-0.8, 0.8, **finite)) * h for _ in range(2)]
        size = draw(st.floats(0.1, 0.6, **finite)) * h
        z = eye[2] - depth
        vertices = [[eye[0] + a[0], eye[1] + a[1], z], [eye[0] + a[0] + size, eye[1] + a[1], z],
                    [eye[0] + a[0], eye[1] + a[1] + size, z]]
        return (f'[[meshes]]\nname = "{name}"\nmaterial = "{material}"\nvertices = {json.dumps(vertices)}\n'
                "faces = [[0, 1, 2]]\n")

    def crossing(name, depth, material):
        h = half_height(depth)
        x = draw(st.floats(-0.5, 0.5, **finite)) * h
        vertices = [[eye[0] + x, eye[1] - 0.5 * h, eye[2] - 0.5 * depth], [eye[0] + x + 0.4 * h, eye[1] - 0.5 * h,
                    eye[2] - 2.0 * depth], [eye[0] + x, eye[1] + 0.5 * h, eye[2] - 1.5 * depth]]
        return (f'[[meshes]]\nname = "{name}"\nmaterial = "{material}"\nvertices = {json.dumps(vertices)}\n'
                "faces = [[0, 1, 2]]\n")

    projection = ('projection = "orthographic"\northo_height = 2.0\n' if orthographic else f"fov_y = {fov}\n")
    return (
        'name = "clip-planes"\n'
        f"[camera]\neye = {_vec(eye)}\ntarget = {_vec([eye[0], eye[1], eye[2] - 1.0])}\n{projection}"
        f"width = 32\nheight = 24\nnear = {near!r}\nfar = {far!r}\n"
        "[ambient]\nintensity = 0.3\n"
        '[[materials]]\nname = "a"\nka = [0.9, 0.2, 0.2]\n[[materials]]\nname = "b"\nka = [0.2, 0.9, 0.2]\n'
        + on_plane("on-near", near, "a") + on_plane("on-far", far, "b")
        + crossing("through-near", near, "b") + crossing("through-far", far, "a")
        + '[[lights]]\ntype = "point"\nposition = [0.0, 5.0, 5.0]\nintensity = 0.0\ncasts_shadows = false\n'
    )
