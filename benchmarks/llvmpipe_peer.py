"""Mesa's llvmpipe as a peer: the same meshes drawn into depth + primitive-id buffers.

Run by benchmarks/suite.py in a subprocess (`python -m benchmarks.llvmpipe_peer
WORKLOAD.npz REPEATS`), with LP_NUM_THREADS=0 for one thread: llvmpipe links its own
LLVM, which must not share a process with Mitsuba's. The camera and the triangles come
from the renderer's own camera (renderer.camera.view_of), so both sides rasterise the
same projected geometry; prints one JSON line (median, min, max seconds per frame, the
GL renderer) and writes the id buffer beside the workload as ids.npy (our id convention:
mesh << 32 | triangle, -1 for background).
"""

from __future__ import annotations

import json
import sys
import time
from pathlib import Path

import numpy as np


def export_workload(scene, path) -> None:
    from renderer.camera import view_of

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


VERTEX = """
#version 330
uniform mat4 clip_from_eye;
in vec3 position;
void main() { gl_Position = clip_from_eye * vec4(position, 1.0); }
"""
FRAGMENT = """
#version 330
out int primitive;
void main() { primitive = gl_PrimitiveID; }
"""


def main() -> None:
    import moderngl

    data = np.load(sys.argv[1])
    repeats = int(sys.argv[2])
    width, height = int(data["width"]), int(data["height"])
    ctx = moderngl.create_standalone_context(backend="egl")
    program = ctx.program(vertex_shader=VERTEX, fragment_shader=FRAGMENT)
    program["clip_from_eye"].write(np.ascontiguousarray(data["matrix"].T, dtype=np.float32).tobytes())
    buffer = ctx.buffer(np.ascontiguousarray(data["vertices"], dtype=np.float32).tobytes())
    array = ctx.vertex_array(program, [(buffer, "3f", "position")])
    target = ctx.texture((width, height), 1, dtype="i4")
    depth = ctx.depth_renderbuffer((width, height))
    frame = ctx.framebuffer(color_attachments=[target], depth_attachment=depth)
    frame.use()
    ctx.enable(moderngl.DEPTH_TEST)

    def draw() -> float:
        start = time.perf_counter()
        frame.clear(depth=1.0)
        target.write(np.full((height, width), -1, dtype=np.int32).tobytes())
        array.render(moderngl.TRIANGLES)
        ctx.finish()
        return time.perf_counter() - start

    draw()  # warm-up: shader compilation
    times = [draw() for _ in range(repeats)]
    primitive = np.frombuffer(target.read(), dtype=np.int32).reshape(height, width)[::-1]
    ids = np.where(primitive >= 0, data["ids"][np.maximum(primitive, 0)], -1)
    np.save(Path(sys.argv[1]).with_name("ids.npy"), ids)
    print(json.dumps({"median": float(np.median(times)), "min": float(min(times)), "max": float(max(times)),
                      "renderer": ctx.info["GL_RENDERER"]}))


if __name__ == "__main__":
    main()
