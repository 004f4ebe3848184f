"""Mesa's llvmpipe as a peer: the same meshes drawn into depth + primitive-id buffers,
and the same deferred shading.

It runs in a process of its own (llvmpipe links its own LLVM, which must not share a
process with Mitsuba's), with LP_NUM_THREADS=0 for one thread. Two drawings:

- visibility: the camera and the triangles come from the renderer's own camera
  (renderer.camera.view_of), so both sides rasterise the same projected geometry; saves
  the id buffer beside the workload as ids.npy (our id convention: mesh << 32 |
  triangle, -1 for background).
- shading: the shading pass alone. Our depth buffer's visible surfaces (camera-relative
  position, the normal as used) are uploaded as float textures and one full-screen draw
  evaluates the same illumination model (DESIGN.md: ambient, and per point light
  f(d) I (kd N.L + ks spec), spec = 0 where N.L <= 0) in float32; saves the radiance
  beside the G-buffer as radiance.npy.

`python -m benchmarks.llvmpipe_peer serve` is the peer that benchmarks/suite.py drives,
so that llvmpipe's draws are interleaved with the other sides' runs (A B A B) rather than
timed in a spell of their own. It reads one JSON request a line and answers one JSON
line each: {"load": "visibility" | "shading", "path": P} (answers the GL renderer and
the warm-up draw's seconds), {"draw": true} (the seconds of one draw, to glFinish),
{"save": true}; end of input ends it. A request that fails answers {"error": why}.

`python -m benchmarks.llvmpipe_peer [shade] PATH REPEATS` times REPEATS draws alone,
saves, and prints median, min and max seconds and the GL renderer as one JSON line.
"""

from __future__ import annotations

import json
import sys
import time
from pathlib import Path

import numpy as np


def export_workload(scene, path) -> None:
    from crossrender.renderer.camera import view_of

    view = view_of(scene.camera)
    n, f = view.near, view.far
    if view.perspective:
        projection = np.array([[view.sx, 0, 0, 0], [0, view.sy, 0, 0],
                               [0, 0, -(f + n) / (f - n), -2 * f * n / (f - n)], [0, 0, -1, 0]])
    else:
        projection = np.array([[view.sx, 0, 0, 0], [0, view.sy, 0, 0],
                               [0, 0, -2 / (f - n), -(f + n) / (f - n)], [0, 0, 0, 1]])
    rotation = np.eye(4)
    rotation[:3, :3] = view.rotation
    matrix = projection @ rotation  # camera-relative world -> clip, as the renderer projects
    vertices, ids = [], []
    for k, mesh in enumerate(scene.meshes):
        corners = mesh.vertices[mesh.triangles].reshape(-1, 3)
        vertices.append(corners - scene.camera.eye)
        ids.append((np.int64(k) << 32) | np.arange(len(mesh.triangles), dtype=np.int64))
    np.savez(path, vertices=np.concatenate(vertices), ids=np.concatenate(ids), matrix=matrix,
             eye=np.asarray(scene.camera.eye), width=scene.camera.width, height=scene.camera.height)


def export_shading(scene, frame, path) -> None:
    """The G-buffer of `frame` (a depth-buffer Frame of `scene`) and the scene's lights
    and material, for `shade`. One material and point lights only: the benchmark's
    illumination workload; anything else raises ValueError."""
    from crossrender.renderer.camera import pixel_rays, view_of

    if len(scene.materials) != 1 or any(light.type != "point" for light in scene.lights):
        raise ValueError("the llvmpipe shading peer takes one material and point lights")
    if len(scene.lights) > MAX_LIGHTS:
        raise ValueError(f"the llvmpipe shading peer takes at most {MAX_LIGHTS} lights")
    view = view_of(scene.camera)
    if not view.perspective:
        raise ValueError("the llvmpipe shading peer takes a perspective camera")
    origins, directions = pixel_rays(view)
    covered = frame.ids >= 0
    depth = np.where(covered, frame.depth, 0.0)
    positions = np.zeros(frame.ids.shape + (4,), dtype=np.float32)
    positions[..., :3] = origins + depth[..., None] * directions  # camera-relative
    positions[..., 3] = covered
    normals = np.zeros(frame.ids.shape + (4,), dtype=np.float32)
    normals[..., :3] = frame.normal
    (material,) = scene.materials.values()
    eye = np.asarray(scene.camera.eye, dtype=np.float64)
    np.savez(path, positions=positions, normals=normals,
             light_position=np.array([np.asarray(light.position) - eye for light in scene.lights]),
             light_intensity=np.array([light.intensity for light in scene.lights]),
             light_attenuation=np.array([light.attenuation for light in scene.lights]),
             ka=material.ka, kd=material.kd, ks=material.ks, shininess=material.shininess,
             ambient=np.asarray(scene.ambient), blinn=scene.render.specular == "blinn")


MAX_LIGHTS = 8

VERTEX = """
#version 330
uniform mat4 clip_from_eye;
in vec3 position;
void main() { gl_Position = clip_from_eye * vec4(position, 1.0); }
"""
FRAGMENT = """
#version 330
out int primitive;
// plus one, so that the frame is cleared to background with zeros: glClear takes floats
void main() { primitive = gl_PrimitiveID + 1; }
"""


FULL_SCREEN = """
#version 330
void main() {
    vec2 corner = vec2((gl_VertexID << 1) & 2, gl_VertexID & 2);
    gl_Position = vec4(corner * 2.0 - 1.0, 0.0, 1.0);
}
"""
SHADE = """
#version 330
uniform sampler2D positions;
uniform sampler2D normals;
uniform vec3 ka, kd, ks, ambient;
uniform float shininess;
uniform int blinn;
uniform int n_lights;
uniform vec3 light_position[%d];
uniform vec3 light_intensity[%d];
uniform vec3 light_attenuation[%d];
out vec4 radiance;
void main() {
    ivec2 pixel = ivec2(gl_FragCoord.xy);
    vec4 p = texelFetch(positions, pixel, 0);
    if (p.w == 0.0) { radiance = vec4(0.0); return; }
    vec3 n = texelFetch(normals, pixel, 0).xyz;
    vec3 v = normalize(-p.xyz);
    vec3 total = ka * ambient;
    for (int i = 0; i < n_lights; ++i) {
        vec3 d = light_position[i] - p.xyz;
        float distance = length(d);
        vec3 l = d / distance;
        float n_dot_l = dot(n, l);
        if (n_dot_l <= 0.0) continue;
        vec3 a = light_attenuation[i];
        float denominator = a.x + a.y * distance + a.z * distance * distance;
        float f = denominator > 0.0 ? min(1.0, 1.0 / denominator) : 1.0;
        float cos_phi = blinn == 1 ? dot(n, normalize(l + v)) : dot(v, 2.0 * n_dot_l * n - l);
        float spec = cos_phi > 0.0 ? pow(cos_phi, shininess) : 0.0;
        total += f * light_intensity[i] * (kd * n_dot_l + ks * spec);
    }
    radiance = vec4(total, 1.0);
}
""" % (MAX_LIGHTS, MAX_LIGHTS, MAX_LIGHTS)


class _Drawing:
    """One workload loaded into a standalone EGL context of its own."""

    def __init__(self, path: str):
        import moderngl

        self.moderngl = moderngl
        self.path = Path(path)
        self.ctx = moderngl.create_standalone_context(backend="egl")
        self.renderer = self.ctx.info["GL_RENDERER"]

    def draw(self) -> float:
        start = time.perf_counter()
        self._draw()
        self.ctx.finish()
        return time.perf_counter() - start

    def release(self) -> None:
        self.ctx.release()


class Visibility(_Drawing):
    def __init__(self, path: str):
        super().__init__(path)
        moderngl, ctx = self.moderngl, self.ctx
        data = np.load(path)
        self.ids = data["ids"]
        self.width, self.height = int(data["width"]), int(data["height"])
        program = ctx.program(vertex_shader=VERTEX, fragment_shader=FRAGMENT)
        program["clip_from_eye"].write(np.ascontiguousarray(data["matrix"].T, dtype=np.float32).tobytes())
        buffer = ctx.buffer(np.ascontiguousarray(data["vertices"], dtype=np.float32).tobytes())
        self.array = ctx.vertex_array(program, [(buffer, "3f", "position")])
        self.target = ctx.texture((self.width, self.height), 1, dtype="i4")
        depth = ctx.depth_renderbuffer((self.width, self.height))
        self.frame = ctx.framebuffer(color_attachments=[self.target], depth_attachment=depth)
        self.frame.use()
        ctx.enable(moderngl.DEPTH_TEST)

    def _draw(self) -> None:
        self.frame.clear(red=0.0, depth=1.0)
        self.array.render(self.moderngl.TRIANGLES)

    def save(self) -> Path:
        # GL's rows run bottom to top
        primitive = np.frombuffer(self.target.read(), dtype=np.int32).reshape(self.height, self.width)[::-1] - 1
        path = self.path.with_name("ids.npy")
        np.save(path, np.where(primitive >= 0, self.ids[np.maximum(primitive, 0)], -1))
        return path


class Shading(_Drawing):
    def __init__(self, path: str):
        super().__init__(path)
        moderngl, ctx = self.moderngl, self.ctx
        data = np.load(path)
        positions, normals = data["positions"], data["normals"]
        self.height, self.width = positions.shape[:2]
        program = ctx.program(vertex_shader=FULL_SCREEN, fragment_shader=SHADE)
        for name in ("ka", "kd", "ks", "ambient"):
            program[name].value = tuple(float(x) for x in data[name])
        program["shininess"].value = float(data["shininess"])
        program["blinn"].value = int(bool(data["blinn"]))
        count = len(data["light_position"])
        program["n_lights"].value = count
        for name in ("light_position", "light_intensity", "light_attenuation"):
            values = np.zeros((MAX_LIGHTS, 3), dtype=np.float32)
            values[:count] = data[name]
            program[name].write(values.tobytes())
        self.textures = []  # GL's rows run bottom to top
        for unit, (name, image) in enumerate((("positions", positions), ("normals", normals))):
            texture = ctx.texture((self.width, self.height), 4, np.ascontiguousarray(image[::-1]).tobytes(),
                                  dtype="f4")
            texture.filter = (moderngl.NEAREST, moderngl.NEAREST)
            texture.use(unit)
            program[name].value = unit
            self.textures.append(texture)
        self.target = ctx.texture((self.width, self.height), 4, dtype="f4")
        self.frame = ctx.framebuffer(color_attachments=[self.target])
        self.frame.use()
        self.triangle = ctx.vertex_array(program, [])

    def _draw(self) -> None:
        self.triangle.render(self.moderngl.TRIANGLES, vertices=3)

    def save(self) -> Path:
        radiance = np.frombuffer(self.target.read(), dtype=np.float32).reshape(self.height, self.width, 4)
        path = self.path.with_name("radiance.npy")
        np.save(path, radiance[::-1, :, :3])
        return path


DRAWINGS = {"visibility": Visibility, "shading": Shading}


def serve(requests=sys.stdin, answers=sys.stdout) -> None:
    drawing = None

    def answer(message: dict) -> None:
        answers.write(json.dumps(message) + "\n")
        answers.flush()

    for line in requests:
        try:
            request = json.loads(line)
            if "load" in request:
                if drawing is not None:
                    drawing.release()
                    drawing = None
                drawing = DRAWINGS[request["load"]](request["path"])
                answer({"renderer": drawing.renderer, "warmup": drawing.draw()})  # shader compilation
            elif drawing is None:
                answer({"error": "nothing loaded"})
            elif "draw" in request:
                answer({"seconds": drawing.draw()})
            elif "save" in request:
                answer({"saved": str(drawing.save())})
            else:
                answer({"error": f"unknown request {sorted(request)}"})
        except Exception as err:  # the driver reports it and goes on without llvmpipe
            answer({"error": f"{type(err).__name__}: {err}"})


def main(arguments: list[str]) -> None:
    if arguments[0] == "serve":
        serve()
        return
    kind, arguments = ("shading", arguments[1:]) if arguments[0] == "shade" else ("visibility", arguments)
    drawing = DRAWINGS[kind](arguments[0])
    drawing.draw()  # warm-up: shader compilation
    times = [drawing.draw() for _ in range(int(arguments[1]))]
    drawing.save()
    print(json.dumps({"median": float(np.median(times)), "min": float(min(times)), "max": float(max(times)),
                      "renderer": drawing.renderer}))


if __name__ == "__main__":
    main(sys.argv[1:])
