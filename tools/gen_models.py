#!/usr/bin/env python3
"""Generates gpurt's own small test meshes (stdlib only): python3 tools/gen_models.py [out_dir].

icosphere.obj  unit icosphere, 3 subdivisions (1280 triangles), shared vertices, closed, outward
torus.obj      torus R = 1, r = 0.35, 48 x 24 quads with normals and uvs (2304 triangles)
icosphere_coarse.obj, torus_coarse.obj
               the same once subdivided (80 triangles) and at 10 x 6 quads (r = 0.4), both with the
               exact surface normals as vn: far from the faces' own, the hard case for smooth glass
grid.obj       the unit square [-1, 1]^2 in the xy plane as 16 x 16 quads (512 triangles)
cube.obj/.mtl  unit cube [-0.5, 0.5]^3, per-face uvs, material `crate` textured with
               ../textures/checker.png
"""
import math
import os
import sys


def icosphere(levels):
    t = (1 + 5 ** 0.5) / 2
    verts = [(-1, t, 0), (1, t, 0), (-1, -t, 0), (1, -t, 0), (0, -1, t), (0, 1, t), (0, -1, -t), (0, 1, -t),
             (t, 0, -1), (t, 0, 1), (-t, 0, -1), (-t, 0, 1)]
    verts = [tuple(c / math.sqrt(sum(x * x for x in v)) for c in v) for v in verts]
    faces = [(0, 11, 5), (0, 5, 1), (0, 1, 7), (0, 7, 10), (0, 10, 11), (1, 5, 9), (5, 11, 4), (11, 10, 2), (10, 7, 6),
             (7, 1, 8), (3, 9, 4), (3, 4, 2), (3, 2, 6), (3, 6, 8), (3, 8, 9), (4, 9, 5), (2, 4, 11), (6, 2, 10),
             (8, 6, 7), (9, 8, 1)]
    for _ in range(levels):
        cache = {}

        def mid(a, b):
            key = (min(a, b), max(a, b))
            if key not in cache:
                m = [(verts[a][i] + verts[b][i]) / 2 for i in range(3)]
                n = math.sqrt(sum(x * x for x in m))
                verts.append(tuple(x / n for x in m))
                cache[key] = len(verts) - 1
            return cache[key]

        new = []
        for a, b, c in faces:
            ab, bc, ca = mid(a, b), mid(b, c), mid(c, a)
            new += [(a, ab, ca), (b, bc, ab), (c, ca, bc), (ab, bc, ca)]
        faces = new
    return verts, faces


def write_icosphere(path, levels=3, normals=False):
    verts, faces = icosphere(levels)
    with open(path, "w") as f:
        f.write("# gpurt test mesh: icosphere, %d subdivisions (tools/gen_models.py)\no icosphere\n" % levels)
        for v in verts:
            f.write("v %.9f %.9f %.9f\n" % v)
            if normals:
                f.write("vn %.9f %.9f %.9f\n" % v)
        for a, b, c in faces:
            if normals:
                f.write("f %d//%d %d//%d %d//%d\n" % (a + 1, a + 1, b + 1, b + 1, c + 1, c + 1))
            else:
                f.write("f %d %d %d\n" % (a + 1, b + 1, c + 1))


def write_torus(path, n_u=48, n_v=24, big=1.0, small=0.35):
    with open(path, "w") as f:
        f.write("# gpurt test mesh: torus R=%g r=%g (tools/gen_models.py)\no torus\n" % (big, small))
        for i in range(n_u + 1):
            for j in range(n_v + 1):
                u, v = 2 * math.pi * i / n_u, 2 * math.pi * j / n_v
                x = (big + small * math.cos(v)) * math.cos(u)
                z = (big + small * math.cos(v)) * math.sin(u)
                y = small * math.sin(v)
                f.write("v %.9f %.9f %.9f\n" % (x, y, z))
                f.write("vn %.9f %.9f %.9f\n" % (math.cos(v) * math.cos(u), math.sin(v), math.cos(v) * math.sin(u)))
                f.write("vt %.6f %.6f\n" % (i / n_u, j / n_v))
        for i in range(n_u):
            for j in range(n_v):
                a = i * (n_v + 1) + j + 1
                b, c, d = a + n_v + 1, a + n_v + 2, a + 1
                f.write("f %d/%d/%d %d/%d/%d %d/%d/%d %d/%d/%d\n" % (a, a, a, d, d, d, c, c, c, b, b, b))


def write_grid(path, n=16):
    with open(path, "w") as f:
        f.write("# gpurt test mesh: flat 16x16 grid over [-1,1]^2, z = 0 (tools/gen_models.py)\no grid\n")
        for j in range(n + 1):
            for i in range(n + 1):
                f.write("v %.9f %.9f 0\n" % (-1 + 2 * i / n, -1 + 2 * j / n))
        for j in range(n):
            for i in range(n):
                a = j * (n + 1) + i + 1
                f.write("f %d %d %d %d\n" % (a, a + 1, a + n + 2, a + n + 1))


def write_cube(obj_path, mtl_path):
    with open(mtl_path, "w") as f:
        f.write("# gpurt test material (tools/gen_models.py)\nnewmtl crate\nKd 0.9 0.8 0.6\nKs 0.2 0.2 0.2\nNs 24\nillum 2\n"
                "map_Kd ../textures/checker.png\n")
    corners = [(x, y, z) for x in (-0.5, 0.5) for y in (-0.5, 0.5) for z in (-0.5, 0.5)]
    # Faces as corner indices, counter-clockwise seen from outside.
    quads = [(0, 1, 3, 2), (4, 6, 7, 5), (0, 4, 5, 1), (2, 3, 7, 6), (0, 2, 6, 4), (1, 5, 7, 3)]
    with open(obj_path, "w") as f:
        f.write("# gpurt test mesh: unit cube with a textured material (tools/gen_models.py)\nmtllib cube.mtl\no cube\n")
        for c in corners:
            f.write("v %.1f %.1f %.1f\n" % c)
        for uv in ((0, 0), (1, 0), (1, 1), (0, 1)):
            f.write("vt %d %d\n" % uv)
        f.write("usemtl crate\n")
        for q in quads:
            f.write("f " + " ".join("%d/%d" % (q[k] + 1, k + 1) for k in range(4)) + "\n")


def main():
    out = sys.argv[1] if len(sys.argv) > 1 else os.path.join(os.path.dirname(__file__), "..", "scenes", "models")
    os.makedirs(out, exist_ok=True)
    write_icosphere(os.path.join(out, "icosphere.obj"))
    write_torus(os.path.join(out, "torus.obj"))
    write_icosphere(os.path.join(out, "icosphere_coarse.obj"), levels=1, normals=True)
    write_torus(os.path.join(out, "torus_coarse.obj"), n_u=10, n_v=6, small=0.4)
    write_grid(os.path.join(out, "grid.obj"))
    write_cube(os.path.join(out, "cube.obj"), os.path.join(out, "cube.mtl"))


if __name__ == "__main__":
    main()
