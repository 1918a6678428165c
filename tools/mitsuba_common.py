"""What the Mitsuba 3 comparisons share: gpurt's EXR output read as linear RGB, and PSNR as `gpurt compare` reports it."""
import math

import numpy as np


def read_exr(path: str) -> np.ndarray:
    import mitsuba as mi

    return np.array(mi.Bitmap(path))[:, :, :3]


def psnr(a: np.ndarray, b: np.ndarray) -> float:
    """PSNR of the 8-bit sRGB encodings, as `gpurt compare` reports it."""

    def srgb(x):
        x = np.clip(x, 0.0, 1.0)
        return np.round(255.0 * np.where(x <= 0.0031308, 12.92 * x, 1.055 * x ** (1 / 2.4) - 0.055))

    mse = np.mean((srgb(a) - srgb(b)) ** 2)
    return float("inf") if mse == 0 else 10 * math.log10(255.0**2 / mse)
