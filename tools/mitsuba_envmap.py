#!/usr/bin/env python3
"""Environment maps against Mitsuba 3: a panorama seen directly, in a mirror ball and through a glass ball.

    pip install mitsuba numpy
    tools/mitsuba_envmap.py target/release/gpurt [--spp-mitsuba 1024] [--spp-gpurt 256]

Only delta surfaces (a perfect mirror, an ior-1.5 dielectric) under the panorama, no lights: a
Whitted tracer and a path tracer must agree there exactly, up to sampling noise and texture
filtering. The panorama is scenes/textures/globe.png, decoded to linear once and written as
EXR for both renderers. Mitsuba's `envmap` reads u = atan2(d.x, -d.z) / 2π from its image's
left edge, half a turn from gpurt's u = 0.5 + atan2(d.x, -d.z) / 2π, so Mitsuba's map is turned
180° about +y; both put the image's top row up. Prints the PSNR of each region (direct, mirror,
glass) and of the whole image, and Mitsuba's own noise (two seeds).
"""
import argparse
import math
import os
import subprocess
import sys
import tempfile

import numpy as np

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from mitsuba_common import psnr, read_exr  # noqa: E402

W, H, FOV = 160, 120, 60.0
CAMERA = dict(position=[0.0, 0.3, -4.0], look_at=[0.0, 0.3, 0.0], up=[0.0, 1.0, 0.0])
MIRROR = ([-1.1, 0.3, 0.0], 0.9)
GLASS = ([1.1, 0.3, 0.0], 0.9)


def gpurt_scene(env: str) -> str:
    return "\n".join(
        [
            "[camera]",
            f"position = {CAMERA['position']}",
            f"look_at = {CAMERA['look_at']}",
            f"fov = {FOV}",
            "[render]",
            f"width = {W}",
            f"height = {H}",
            f"environment = {env!r}".replace("'", '"'),
            "cutoff = 0.0",
            "[materials.mirror]",
            'type = "mirror"',
            "color = [1.0, 1.0, 1.0]",
            "[materials.glass]",
            'type = "glass"',
            "ior = 1.5",
            "[[spheres]]",
            f"center = {MIRROR[0]}",
            f"radius = {MIRROR[1]}",
            'material = "mirror"',
            "[[spheres]]",
            f"center = {GLASS[0]}",
            f"radius = {GLASS[1]}",
            'material = "glass"',
        ]
    ) + "\n"


def mitsuba_render(env: str, spp: int, seed: int) -> np.ndarray:
    import mitsuba as mi

    T = mi.ScalarTransform4f
    scene = {
        "type": "scene",
        "integrator": {"type": "path", "max_depth": 12},
        "sensor": {
            "type": "perspective",
            "fov": FOV,
            "fov_axis": "y",
            "to_world": T().look_at(origin=CAMERA["position"], target=CAMERA["look_at"], up=CAMERA["up"]),
            "film": {"type": "hdrfilm", "width": W, "height": H, "rfilter": {"type": "box"}, "pixel_format": "rgb"},
            "sampler": {"type": "independent", "sample_count": spp, "seed": seed},
        },
        "sky": {"type": "envmap", "filename": env, "to_world": T().rotate([0, 1, 0], 180)},
        "mirror": {"type": "sphere", "center": MIRROR[0], "radius": MIRROR[1], "bsdf": {"type": "conductor", "material": "none"}},
        "glass": {
            "type": "sphere",
            "center": GLASS[0],
            "radius": GLASS[1],
            "bsdf": {"type": "dielectric", "int_ior": 1.5, "ext_ior": 1.0},
        },
    }
    return np.array(mi.render(mi.load_dict(scene)))[:, :, :3]


def regions() -> dict:
    """Pixel masks of the mirror ball, the glass ball and the rest (the sky seen directly), from
    each pixel centre's ray against the spheres (computed apart from both renderers)."""
    p = np.array(CAMERA["position"])
    f = np.array(CAMERA["look_at"]) - p
    f /= np.linalg.norm(f)
    right = np.cross(f, CAMERA["up"])
    right /= np.linalg.norm(right)
    up = np.cross(right, f)
    t = math.tan(math.radians(FOV) / 2)
    ys, xs = np.mgrid[0:H, 0:W]
    d = f + ((xs + 0.5) / W * 2 - 1)[..., None] * t * (W / H) * right - ((ys + 0.5) / H * 2 - 1)[..., None] * t * up
    d /= np.linalg.norm(d, axis=2, keepdims=True)

    def hits(c, r):
        oc = p - np.array(c)
        b = (d * oc).sum(axis=2)
        return b * b - (oc @ oc - r * r) > 0

    mirror, glass = hits(*MIRROR), hits(*GLASS)
    return {"direct": ~(mirror | glass), "mirror": mirror, "glass": glass, "whole": np.ones_like(mirror)}


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("gpurt")
    p.add_argument("--spp-mitsuba", type=int, default=1024)
    p.add_argument("--spp-gpurt", type=int, default=256)
    args = p.parse_args()
    import mitsuba as mi

    mi.set_variant("scalar_rgb")
    repo = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
    with tempfile.TemporaryDirectory() as tmp:
        env = os.path.join(tmp, "globe.exr")
        mi.Bitmap(os.path.join(repo, "scenes/textures/globe.png")).convert(
            mi.Bitmap.PixelFormat.RGB, mi.Struct.Type.Float32, srgb_gamma=False
        ).write(env)
        scene = os.path.join(tmp, "env.toml")
        with open(scene, "w") as f:
            f.write(gpurt_scene(env))
        out = os.path.join(tmp, "gpurt.exr")
        subprocess.run([args.gpurt, "render", scene, "--spp", str(args.spp_gpurt), "-o", out, "-q"], check=True)
        g = read_exr(out)
        m1 = mitsuba_render(env, args.spp_mitsuba, 1)
        m2 = mitsuba_render(env, args.spp_mitsuba, 2)
    print(f"environment map, {W}x{H}: gpurt {args.spp_gpurt} spp against Mitsuba 3 {args.spp_mitsuba} spp (path, max_depth 12)")
    for name, mask in regions().items():
        print(f"  {name:7s}: PSNR gpurt / Mitsuba {psnr(g[mask], m1[mask]):6.2f} dB, Mitsuba's own noise {psnr(m1[mask], m2[mask]):6.2f} dB")
    print(f"  whole image mirrored left to right (orientation check): {psnr(g[:, ::-1], m1):.2f} dB")
    return 0


if __name__ == "__main__":
    sys.exit(main())
