#!/usr/bin/env python3
"""Embree's closest-hit speed on the camera rays of `cargo xtask meshes`, for BENCHMARKS.md.

    pip install embreex numpy
    python3 tools/embree_compare.py MESH.obj [scale [width height]]

Same camera as the bench (position (0, 0.6, -3.2), look at the origin, fov 40, 640x480 unless
given, a ray
through every pixel centre, x mirrored like gpurt's right = forward x up), one Embree scene of
the mesh's triangles, closest hit; prints the median of 7 runs in Mrays/s on all CPU threads
Embree uses.
"""
import math
import sys
import time

import numpy as np
from embreex import rtcore_scene as rtcs
from embreex.mesh_construction import TriangleMesh


def load_obj(path, scale):
    verts, tris = [], []
    with open(path) as f:
        for line in f:
            w = line.split()
            if not w:
                continue
            if w[0] == "v":
                verts.append([float(c) * scale for c in w[1:4]])
            elif w[0] == "f":
                idx = [int(c.split("/")[0]) for c in w[1:]]
                idx = [i - 1 if i > 0 else len(verts) + i for i in idx]
                for k in range(1, len(idx) - 1):
                    tris.append([idx[0], idx[k], idx[k + 1]])
    v = np.array(verts, dtype=np.float32)
    return v[np.array(tris)]


def camera_rays(width=640, height=480, fov=40.0):
    eye = np.array([0.0, 0.6, -3.2])
    forward = -eye / np.linalg.norm(eye)
    right = np.cross(forward, [0.0, 1.0, 0.0])
    right /= np.linalg.norm(right)
    up = np.cross(right, forward)
    t = math.tan(math.radians(fov) / 2)
    a = width / height
    xs = (np.arange(width) + 0.5) / width * 2 - 1
    ys = 1 - (np.arange(height) + 0.5) / height * 2
    gx, gy = np.meshgrid(xs * t * a, ys * t)
    d = forward + gx[..., None] * right + gy[..., None] * up
    d /= np.linalg.norm(d, axis=-1, keepdims=True)
    d = d.reshape(-1, 3).astype(np.float32)
    o = np.tile(eye.astype(np.float32), (d.shape[0], 1))
    return o, d


def main():
    path = sys.argv[1]
    scale = float(sys.argv[2]) if len(sys.argv) > 2 else 1.0
    width, height = (int(sys.argv[3]), int(sys.argv[4])) if len(sys.argv) > 4 else (640, 480)
    tris = load_obj(path, scale)
    scene = rtcs.EmbreeScene()
    TriangleMesh(scene, tris)
    o, d = camera_rays(width, height)
    scene.run(o, d)
    times = []
    for _ in range(7):
        start = time.perf_counter()
        ids = scene.run(o, d)
        times.append(time.perf_counter() - start)
    med = sorted(times)[3]
    hits = int((np.asarray(ids) >= 0).sum())
    print(f"{path}: {len(tris)} triangles, {len(o)} rays ({hits} hit), median {med * 1e3:.1f} ms, {len(o) / med / 1e6:.2f} Mrays/s")


if __name__ == "__main__":
    main()
