#!/usr/bin/env python3
"""Generates gpurt's own scene textures (stdlib only): python3 tools/gen_textures.py [out_dir].

checker.png: 256x256, 8x8 checks alternating linear 0.9 and 0.15 grey (lit check at the top left).
globe.png:   512x256 equirectangular globe: ocean, procedural land blobs, white poles above
             |lat| > 70 deg and dark 30-degree grid lines. Column centres run from longitude
             -180 to 180 deg left to right and rows from latitude 90 at the top to -90, as any
             equirectangular Earth map; gpurt's sphere mapping (u = 0.5 + lon/2pi, v = 0.5 + lat/pi,
             v = 0 at the bottom row) puts longitude 0 towards -z with east to the viewer's right.
Colours are given in linear RGB and stored sRGB-encoded, as gpurt expects of 8-bit textures.
"""
import math
import os
import struct
import sys
import zlib


def srgb8(c):
    c = min(max(c, 0.0), 1.0)
    s = 12.92 * c if c <= 0.0031308 else 1.055 * c ** (1 / 2.4) - 0.055
    return int(round(s * 255))


def write_png(path, width, height, rows):
    raw = b"".join(b"\x00" + bytes(row) for row in rows)

    def chunk(tag, data):
        return struct.pack(">I", len(data)) + tag + data + struct.pack(">I", zlib.crc32(tag + data) & 0xFFFFFFFF)

    png = b"\x89PNG\r\n\x1a\n" + chunk(b"IHDR", struct.pack(">IIBBBBB", width, height, 8, 2, 0, 0, 0))
    png += chunk(b"IDAT", zlib.compress(raw, 9)) + chunk(b"IEND", b"")
    with open(path, "wb") as f:
        f.write(png)


def checker():
    light, dark = srgb8(0.9), srgb8(0.15)
    rows = []
    for y in range(256):
        row = []
        for x in range(256):
            v = light if (x // 32 + y // 32) % 2 == 0 else dark
            row += [v, v, v]
        rows.append(row)
    return rows


# Continents: (longitude deg, latitude deg, angular radius deg), fixed so the texture is reproducible.
BLOBS = [(-100, 45, 28), (-60, -15, 24), (20, 10, 26), (15, 50, 16), (90, 45, 32), (135, -25, 18), (60, 20, 14), (-160, 60, 12)]


def globe():
    ocean, land, ice, grid = (0.1, 0.3, 0.7), (0.2, 0.6, 0.2), (0.95, 0.95, 0.95), (0.03, 0.03, 0.05)
    width, height = 512, 256
    centres = []
    for lon, lat, r in BLOBS:
        lo, la = math.radians(lon), math.radians(lat)
        centres.append(((math.cos(la) * math.cos(lo), math.sin(la), math.cos(la) * math.sin(lo)), math.radians(r)))
    rows = []
    for j in range(height):
        lat = (0.5 - (j + 0.5) / height) * math.pi
        row = []
        for i in range(width):
            lon = ((i + 0.5) / width - 0.5) * 2 * math.pi
            d = (math.cos(lat) * math.cos(lon), math.sin(lat), math.cos(lat) * math.sin(lon))
            wobble = 0.12 * math.sin(5 * lon + 3 * lat) + 0.08 * math.sin(11 * lat - 7 * lon)
            is_land = any(math.acos(max(-1.0, min(1.0, sum(a * b for a, b in zip(d, c))))) < r * (1 + wobble) for c, r in centres)
            colour = land if is_land else ocean
            if abs(math.degrees(lat)) > 70:
                colour = ice
            lat_d, lon_d = math.degrees(lat), math.degrees(lon)
            if min(lat_d % 30, -lat_d % 30) < 0.8 or min(lon_d % 30, -lon_d % 30) < 0.8:
                colour = grid
            row += [srgb8(c) for c in colour]
        rows.append(row)
    return rows


def main():
    out = sys.argv[1] if len(sys.argv) > 1 else os.path.join(os.path.dirname(__file__), "..", "scenes", "textures")
    os.makedirs(out, exist_ok=True)
    write_png(os.path.join(out, "checker.png"), 256, 256, checker())
    write_png(os.path.join(out, "globe.png"), 512, 256, globe())


if __name__ == "__main__":
    main()
