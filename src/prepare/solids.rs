//! Boxes and cylinders as the kernel sees them: camera-relative, each in its own frame from its point nearest the camera.

use crate::bvh;
use glam::{DVec2, DVec3};

/// A box in its own frame (`axes`) from `origin`, the box's point nearest the camera, so the face
/// a camera stands over is placed to the precision of the camera's height, not of the box's
/// centre (as a polygon's frame is): the box spans `lo..hi` there.
#[derive(Debug, Clone, PartialEq)]
pub struct Cuboid {
    pub origin: DVec3,
    pub axes: [DVec3; 3],
    pub lo: DVec3,
    pub hi: DVec3,
    pub material_ix: usize,
    /// On a face whose u (or v) runs along +axis a (`box_uv` in shaders/shade.wgsl: v along the box's +y, +z on its top and bottom, `u = v × normal`), the coordinate is
    /// `uv_lo[a] + uv_mul[a]·q[a]`, along −axis a `uv_hi[a] − uv_mul[a]·q[a]`, q the position in
    /// the frame; repeating mappings are reduced to one period at `origin`.
    pub uv_mul: DVec3,
    pub uv_lo: DVec3,
    pub uv_hi: DVec3,
}

impl Cuboid {
    pub(super) fn new(b: &crate::scene::Cuboid, eye: DVec3) -> Cuboid {
        let c = b.center - eye;
        let in_frame = |v: DVec3| DVec3::new(v.dot(b.axes[0]), v.dot(b.axes[1]), v.dot(b.axes[2]));
        let near = in_frame(-c).clamp(-b.half, b.half);
        let origin = c + b.axes[0] * near.x + b.axes[1] * near.y + b.axes[2] * near.z;
        let (lo, hi) = (-b.half - near, b.half - near);
        let fract = |v: DVec3| v - v.floor();
        let (uv_mul, uv_lo, uv_hi) = match b.uv_scale {
            Some(s) => (DVec3::splat(s), fract(-lo * s), fract(hi * s)),
            None => {
                let m = 0.5 / b.half;
                (m, -lo * m, hi * m)
            }
        };
        Cuboid { origin, axes: b.axes, lo, hi, material_ix: b.material_ix, uv_mul, uv_lo, uv_hi }
    }

    /// The box's exact bounds, camera-relative: its centre ± Σ |axis_i| · half_i.
    pub(super) fn bounds(&self) -> bvh::Bounds {
        let (mid, half) = ((self.lo + self.hi) * 0.5, (self.hi - self.lo) * 0.5);
        let [x, y, z] = self.axes;
        let center = self.origin + x * mid.x + y * mid.y + z * mid.z;
        let reach = x.abs() * half.x + y.abs() * half.y + z.abs() * half.z;
        bvh::Bounds { lo: center - reach, hi: center + reach }
    }
}

/// A cylinder in its frame (`x_axis`, `axis`, `z_axis`) from `origin`, the axis's point nearest
/// the camera (within the segment): the tube runs `lo..hi` along the axis from it.
#[derive(Debug, Clone, PartialEq)]
pub struct Cylinder {
    pub origin: DVec3,
    pub axis: DVec3,
    pub x_axis: DVec3,
    pub z_axis: DVec3,
    pub lo: f64,
    pub hi: f64,
    pub radius: f64,
    pub open: bool,
    pub material_ix: usize,
    /// The top cap's texture frame (the disc rule for its normal, `scene::texture_frame`) in
    /// the cross-section's (x, z); the base's u runs the other way.
    pub cap_u: DVec2,
    pub cap_v: DVec2,
    /// The tube's v at `origin`: 0 at the base, 1 at the cap.
    pub v_origin: f64,
}

impl Cylinder {
    pub(super) fn new(c: &crate::scene::Cylinder, eye: DVec3) -> Cylinder {
        let base = c.base - eye;
        let h = (-base).dot(c.axis).clamp(0.0, c.length);
        let (u, v) = crate::scene::texture_frame(c.axis);
        let in_section = |w: DVec3| DVec2::new(w.dot(c.x_axis), w.dot(c.z_axis));
        Cylinder {
            origin: base + c.axis * h,
            axis: c.axis,
            x_axis: c.x_axis,
            z_axis: c.z_axis,
            lo: -h,
            hi: c.length - h,
            radius: c.radius,
            open: c.open,
            material_ix: c.material_ix,
            cap_u: in_section(u),
            cap_v: in_section(v),
            v_origin: h / c.length,
        }
    }

    /// The cylinder's exact bounds, camera-relative: its end discs', each its centre ± radius ·
    /// √(1 − axis_i²) per axis.
    pub(super) fn bounds(&self) -> bvh::Bounds {
        let (a, b) = (self.origin + self.axis * self.lo, self.origin + self.axis * self.hi);
        let half = self.radius * (DVec3::ONE - self.axis * self.axis).max(DVec3::ZERO).powf(0.5);
        bvh::Bounds { lo: a.min(b) - half, hi: a.max(b) + half }
    }
}
