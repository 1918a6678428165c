#!/usr/bin/env python3
"""Depth of field against Mitsuba 3: the same Lambert scene through the same thin lens.

    pip install mitsuba numpy
    tools/mitsuba_thinlens.py target/release/gpurt [--spp-mitsuba 4096] [--spp-gpurt 256]

A Lambert scene (ks = 0, no ambient, a directional light, black background: direct light and
hard shadows only, where a Whitted tracer and a path tracer with max_depth 2 must agree) seen
through a thin lens focused on the middle ball. Mitsuba's `thinlens` sensor takes the same lens
radius, focus distance and vertical field of view; a Lambert reflectance rho = kd * colour under
Mitsuba's `directional` irradiance E = pi * intensity gives gpurt's kd * colour * cos * intensity.
Prints the PSNR of gpurt's render against Mitsuba's (and of two Mitsuba renders with different
seeds, the reference's own noise floor), linear RGB written as EXR by both.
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

W, H, FOV = 160, 120, 40.0
CAMERA = dict(position=[0.0, 1.0, -5.0], look_at=[0.0, 0.6, 0.0], up=[0.0, 1.0, 0.0])
LENS = dict(aperture=0.15, focus_distance=5.5)
LIGHT = dict(direction=[0.4, -1.0, 0.5], intensity=1.0)
# (centre, radius, colour), the third one in focus (5.5 from the camera).
BALLS = [
    ([-1.6, 0.5, -2.0], 0.5, [0.85, 0.2, 0.15]),
    ([-0.5, 0.5, -0.5], 0.5, [0.2, 0.35, 0.85]),
    ([0.6, 0.5, 0.5], 0.5, [0.9, 0.7, 0.2]),
    ([1.7, 0.5, 3.0], 0.5, [0.85, 0.2, 0.15]),
    ([2.8, 0.5, 7.0], 0.5, [0.2, 0.35, 0.85]),
]
FLOOR = ([0.8, 0.8, 0.8], 40.0)  # colour, half side of the square floor at y = 0


def gpurt_scene() -> str:
    c, half = FLOOR
    lines = [
        "[camera]",
        f"position = {CAMERA['position']}",
        f"look_at = {CAMERA['look_at']}",
        f"up = {CAMERA['up']}",
        f"fov = {FOV}",
        f"aperture = {LENS['aperture']}",
        f"focus_distance = {LENS['focus_distance']}",
        "[render]",
        f"width = {W}",
        f"height = {H}",
        "ambient = 0.0",
        "background = [0.0, 0.0, 0.0]",
        "cutoff = 0.0",
        "[[lights]]",
        f"direction = {LIGHT['direction']}",
        f"intensity = {LIGHT['intensity']}",
        "[materials.floor]",
        'type = "phong"',
        f"color = {c}",
        "ka = 0.0",
        "kd = 1.0",
        "ks = 0.0",
        "[[polygons]]",
        f"vertices = [[{-half}, 0.0, {-half}], [{-half}, 0.0, {half}], [{half}, 0.0, {half}], [{half}, 0.0, {-half}]]",
        'material = "floor"',
    ]
    for i, (centre, radius, colour) in enumerate(BALLS):
        lines += [f"[materials.m{i}]", 'type = "phong"', f"color = {colour}", "ka = 0.0", "kd = 1.0", "ks = 0.0"]
        lines += ["[[spheres]]", f"center = {centre}", f"radius = {radius}", f'material = "m{i}"']
    return "\n".join(lines) + "\n"


def mitsuba_render(spp: int, seed: int) -> np.ndarray:
    import mitsuba as mi

    mi.set_variant("scalar_rgb")
    T = mi.ScalarTransform4f
    c, half = FLOOR
    scene = {
        "type": "scene",
        "integrator": {"type": "path", "max_depth": 2},
        "sensor": {
            "type": "thinlens",
            "fov": FOV,
            "fov_axis": "y",
            "aperture_radius": LENS["aperture"],
            "focus_distance": LENS["focus_distance"],
            "to_world": T().look_at(origin=CAMERA["position"], target=CAMERA["look_at"], up=CAMERA["up"]),
            "film": {"type": "hdrfilm", "width": W, "height": H, "rfilter": {"type": "box"}, "pixel_format": "rgb"},
            "sampler": {"type": "independent", "sample_count": spp, "seed": seed},
        },
        "sun": {
            "type": "directional",
            "direction": LIGHT["direction"],
            "irradiance": {"type": "rgb", "value": [math.pi * LIGHT["intensity"]] * 3},
        },
        # Mitsuba's rectangle spans [-1, 1]² in z = 0 facing +z: turned to face +y.
        "floor": {
            "type": "rectangle",
            "to_world": T().rotate([1, 0, 0], -90).scale([half, half, 1]),
            "bsdf": {"type": "diffuse", "reflectance": {"type": "rgb", "value": c}},
        },
    }
    for i, (centre, radius, colour) in enumerate(BALLS):
        scene[f"ball{i}"] = {
            "type": "sphere",
            "center": centre,
            "radius": radius,
            "bsdf": {"type": "diffuse", "reflectance": {"type": "rgb", "value": colour}},
        }
    image = np.array(mi.render(mi.load_dict(scene)))[:, :, :3]
    return image


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("gpurt")
    p.add_argument("--spp-mitsuba", type=int, default=4096)
    p.add_argument("--spp-gpurt", type=int, default=256)
    args = p.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        scene = os.path.join(tmp, "thinlens.toml")
        with open(scene, "w") as f:
            f.write(gpurt_scene())
        out = os.path.join(tmp, "gpurt.exr")
        subprocess.run([args.gpurt, "render", scene, "--spp", str(args.spp_gpurt), "-o", out, "-q"], check=True)
        g = read_exr(out)
        # The control: the same scene through a pinhole, which must read much farther off.
        with open(scene, "w") as f:
            f.write(gpurt_scene().replace(f"aperture = {LENS['aperture']}", "aperture = 0.0"))
        pinhole = os.path.join(tmp, "pinhole.exr")
        subprocess.run([args.gpurt, "render", scene, "--spp", str(args.spp_gpurt), "-o", pinhole, "-q"], check=True)
        g0 = read_exr(pinhole)
    m1 = mitsuba_render(args.spp_mitsuba, 1)
    m2 = mitsuba_render(args.spp_mitsuba, 2)
    mirrored = psnr(g[:, ::-1], m1)
    print(f"thin lens, {W}x{H}: gpurt {args.spp_gpurt} spp against Mitsuba 3 {args.spp_mitsuba} spp (path, max_depth 2)")
    print(f"  PSNR gpurt / Mitsuba: {psnr(g, m1):.2f} dB (mirrored left to right: {mirrored:.2f} dB)")
    print(f"  PSNR Mitsuba seed 1 / seed 2 (its own noise): {psnr(m1, m2):.2f} dB")
    print(f"  control, gpurt through a pinhole / Mitsuba's lens: {psnr(g0, m1):.2f} dB")
    print(f"  mean linear value gpurt {g.mean():.5f}, Mitsuba {m1.mean():.5f}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
