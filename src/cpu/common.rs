//! Twins of the types of shaders/common.wgsl, and the per-invocation counters that live there as private variables.

use glam::{DVec2, DVec3};

pub(super) const INF: f64 = f64::INFINITY;
pub(super) const NO_PRIM: u32 = u32::MAX;

/// Mirror of the WGSL struct `Ray` (common.wgsl).
#[derive(Clone, Copy, Debug)]
pub(super) struct Ray {
    pub origin: DVec3,
    pub dir: DVec3,
    pub origin_prim_ix: u32,
    pub inward: bool,
    pub origin_instance_ix: u32,
}

pub(super) const NO_INSTANCE: u32 = u32::MAX;

/// Twin of `hit_at` (common.wgsl).
pub(super) fn hit_at(t: f64, prim_ix: u32, local: DVec2) -> Hit {
    Hit { t, prim_ix, local, instance_ix: NO_INSTANCE }
}

/// Twin of `fresh_ray` (common.wgsl).
pub(super) fn fresh_ray(origin: DVec3, dir: DVec3) -> Ray {
    ray_leaving(origin, dir, NO_PRIM, NO_INSTANCE, false)
}

/// Twin of `ray_leaving` (common.wgsl).
pub(super) fn ray_leaving(origin: DVec3, dir: DVec3, prim_ix: u32, instance_ix: u32, inward: bool) -> Ray {
    Ray { origin, dir, origin_prim_ix: prim_ix, inward, origin_instance_ix: instance_ix }
}

/// Twin of `hit_instance` (common.wgsl).
pub(super) fn hit_instance(hit: &Hit) -> u32 {
    hit.instance_ix
}

/// Mirror of the WGSL struct `Hit` (common.wgsl).
#[derive(Clone, Copy, Debug)]
pub(super) struct Hit {
    pub t: f64,
    pub prim_ix: u32,
    pub local: DVec2,
    pub instance_ix: u32,
}

/// Per-invocation counters and diagnostic values (common.wgsl's private variables).
#[derive(Default, Clone, Copy)]
pub(super) struct Counters {
    pub n_rays: u64,
    pub n_depth_cap: u64,
    pub n_stack_overflow: u64,
    pub n_cutoff: u64,
    pub n_weight_range: u64,
    pub aov_hit: f64,
    pub aov_lit: u32,
    pub aov_visible: u32,
    pub aov_depth: u32,
    pub aov_cut: f64,
    pub aov_primary: bool,
    /// The pixel's hash and the sample traced (common.wgsl's `pixel_key`, `sample_ix`).
    pub pixel_key: u32,
    pub sample_ix: u32,
}

pub(super) fn max3(v: DVec3) -> f64 {
    v.x.max(v.y).max(v.z)
}
