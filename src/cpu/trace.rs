//! Twins of shaders/trace.wgsl: the ray tree walk, sample positions and the per-pixel entry point, and the row loop that runs them on every CPU thread.

use super::common::{fresh_ray, hit_instance, max3, ray_leaving, Counters, Hit, Ray, NO_PRIM};
use super::shade::{crossing, offset_ray};
use super::strata::{concentric_disc, permute};
use super::{Offsets, Reference};
use crate::encode::STACK_SIZE;
use crate::image_io::Image;
use crate::output::{RenderOutput, RenderStats};
use crate::prepare::Prepared;
use crate::scene::MaterialKind;
use glam::{DVec2, DVec3};
use std::sync::atomic::{AtomicU32, Ordering};
use std::time::{Duration, Instant};

/// Mirror of the WGSL struct `PendingRay` (trace.wgsl).
#[derive(Clone, Copy, Debug)]
struct PendingRay {
    ray: Ray,
    weight: DVec3,
    depth: u32,
    cone: DVec2,
}

/// The walk's state: trace.wgsl's private `radiance`, `next`/`has_next` and stack.
struct Tree {
    radiance: DVec3,
    next: Option<PendingRay>,
    stack: Vec<PendingRay>,
}

impl Tree {
    /// Twin of `stack_store` (trace.wgsl): the WGSL stores entry `n_stack` in a private array or
    /// in the invocation's share of workgroup memory, packed losslessly; here it is pushed.
    fn stack_store(&mut self, child: PendingRay) {
        self.stack.push(child);
    }

    /// Twin of `stack_load` (trace.wgsl): the deepest pending ray.
    fn stack_load(&mut self) -> Option<PendingRay> {
        self.stack.pop()
    }
}

/// Twin of `hash_u32` (trace.wgsl).
pub(super) fn hash_u32(x: u32) -> u32 {
    let h = x.wrapping_mul(747796405).wrapping_add(2891336453);
    let h = ((h >> ((h >> 28) + 4)) ^ h).wrapping_mul(277803737);
    (h >> 22) ^ h
}

/// Twin of `unit_float` (trace.wgsl).
pub(super) fn unit_float(h: u32) -> f64 {
    (h >> 8) as f64 * (1.0 / 16777216.0)
}

/// Twin of `is_finite3` (trace.wgsl).
fn is_finite3(c: [f32; 3]) -> bool {
    c.iter().all(|v| v.is_finite())
}

impl Reference<'_> {
    /// Twin of `emit` (trace.wgsl).
    fn emit(&self, tree: &mut Tree, child: PendingRay, counters: &mut Counters) {
        let r = &self.prep.settings;
        if !(child.weight.cmpge(DVec3::ZERO).all() && child.weight.cmple(DVec3::ONE).all()) {
            counters.n_weight_range += 1;
        }
        let weight = max3(child.weight);
        if weight <= 0.0 {
            return;
        }
        if weight < r.cutoff {
            tree.radiance += child.weight * self.escaped(&child);
            counters.n_cutoff += 1;
            counters.aov_cut += weight;
            return;
        }
        if child.depth > r.max_depth {
            tree.radiance += child.weight * self.escaped(&child);
            counters.n_depth_cap += 1;
            counters.aov_cut += weight;
            return;
        }
        if tree.next.is_none() {
            tree.next = Some(child);
            return;
        }
        if tree.stack.len() >= STACK_SIZE as usize {
            counters.n_stack_overflow += 1;
            return;
        }
        tree.stack_store(child);
    }

    /// Twin of `escaped` (trace.wgsl).
    fn escaped(&self, p: &PendingRay) -> DVec3 {
        match self.prep.scene.environment {
            Some(_) => self.environment(p.ray.dir, p.cone.y),
            None => self.prep.settings.background,
        }
    }

    /// Twin of `shade_hit` (trace.wgsl).
    fn shade_hit(&self, tree: &mut Tree, cur: &PendingRay, hit: &Hit, counters: &mut Counters) {
        let surf = self.surface_at(&cur.ray, hit);
        let mat = &self.prep.scene.materials[surf.material_ix];
        let front = cur.ray.dir.dot(surf.n) < 0.0;
        let ng_f = if front { surf.n } else { -surf.n };
        let n_f = if front { surf.ns } else { -surf.ns };
        let mut reflect_weight = DVec3::ZERO;
        let width = cur.cone.x + cur.cone.y * hit.t;
        let curv = self.surface_curvature(&surf, front);
        if mat.kind == MaterialKind::Phong || mat.ks > 0.0 {
            let local = self.shade_phong(&surf, n_f, ng_f, -cur.ray.dir, width, counters);
            tree.radiance += cur.weight * ((1.0 - mat.reflect) * local);
        }
        if mat.kind == MaterialKind::Phong {
            reflect_weight = cur.weight * mat.reflect;
        }
        if mat.kind == MaterialKind::Mirror {
            reflect_weight = cur.weight * mat.color;
        }
        let cos_i = -cur.ray.dir.dot(n_f);
        if mat.kind == MaterialKind::Glass {
            let c = cos_i.abs();
            let n_t = if cos_i < 0.0 { -n_f } else { n_f };
            let eta = if front { 1.0 / mat.ior } else { mat.ior };
            let (f, cos_t) = crossing(c, eta);
            if cos_t > 0.0 {
                let t_dir = (eta * cur.ray.dir + (eta * c - cos_t) * n_t).normalize();
                let tint = if front { mat.color } else { DVec3::ONE };
                let refracted = ray_leaving(
                    offset_ray(surf.p, -ng_f, surf.err, self.offset_err),
                    t_dir,
                    hit.prim_ix,
                    hit_instance(hit),
                    front,
                );
                let m = eta * c / cos_t;
                let cone = DVec2::new(width, m * cur.cone.y - (1.0 - m) * curv * width);
                let child = PendingRay { ray: refracted, weight: cur.weight * ((1.0 - f) * tint), depth: cur.depth + 1, cone };
                self.emit(tree, child, counters);
            }
            reflect_weight = cur.weight * f;
        }
        let r_dir = cur.ray.dir + (2.0 * cos_i) * n_f;
        let reflected =
            ray_leaving(offset_ray(surf.p, ng_f, surf.err, self.offset_err), r_dir, hit.prim_ix, hit_instance(hit), !front);
        let cone = DVec2::new(width, cur.cone.y + 2.0 * curv * width);
        self.emit(tree, PendingRay { ray: reflected, weight: reflect_weight, depth: cur.depth + 1, cone }, counters);
    }

    /// Twin of `trace_path` (trace.wgsl).
    fn trace_path(&self, primary: Ray, spread: f64, counters: &mut Counters) -> DVec3 {
        let mut tree = Tree { radiance: DVec3::ZERO, next: None, stack: Vec::with_capacity(STACK_SIZE as usize) };
        let mut cur = PendingRay { ray: primary, weight: DVec3::ONE, depth: 0, cone: DVec2::new(0.0, spread) };
        loop {
            counters.n_rays += 1;
            let hit = self.closest_hit(&cur.ray);
            counters.aov_primary = cur.depth == 0;
            counters.aov_depth = counters.aov_depth.max(cur.depth);
            if counters.aov_primary {
                counters.aov_hit = if hit.prim_ix == NO_PRIM { -1.0 } else { hit.prim_ix as f64 };
            }
            if hit.prim_ix == NO_PRIM {
                tree.radiance += cur.weight * self.escaped(&cur);
            } else {
                self.shade_hit(&mut tree, &cur, &hit, counters);
            }
            if let Some(n) = tree.next.take() {
                cur = n;
                continue;
            }
            match tree.stack_load() {
                Some(p) => cur = p,
                None => break,
            }
        }
        tree.radiance
    }

    /// Twin of `sample_offset` (trace.wgsl).
    fn sample_offset(&self, x: u32, y: u32, s: u32) -> DVec2 {
        if self.prep.settings.samples == 1 {
            return DVec2::splat(0.5);
        }
        let (n_x, n_y) = self.prep.strata();
        let h = hash_u32(hash_u32(x.wrapping_add(65536u32.wrapping_mul(y))) ^ s);
        let jitter = DVec2::new(unit_float(h), unit_float(hash_u32(h)));
        let cell = DVec2::new((s % n_x) as f64, (s / n_x) as f64);
        (cell + jitter) / DVec2::new(n_x as f64, n_y as f64)
    }

    /// Twin of `lens_ray` (trace.wgsl).
    fn lens_ray(&self, through: DVec3, x: u32, y: u32, s: u32) -> Ray {
        let mut uv = DVec2::splat(0.5);
        let n = self.prep.settings.samples;
        if n > 1 {
            let (n_x, n_y) = self.prep.strata();
            let key = hash_u32(hash_u32(x.wrapping_add(65536u32.wrapping_mul(y))) ^ 0x9e37_79b9);
            let j = permute(s, n, key);
            let h = hash_u32(key ^ j);
            let cell = DVec2::new((j % n_x) as f64, (j / n_x) as f64);
            uv = (cell + DVec2::new(unit_float(h), unit_float(hash_u32(h)))) / DVec2::new(n_x as f64, n_y as f64);
        }
        let d = concentric_disc(uv);
        let [_, du, dv] = self.prep.basis;
        let camera = &self.prep.scene.camera;
        let origin = camera.aperture * (d.x * du.normalize() + d.y * dv.normalize());
        fresh_ray(origin, (camera.focus_distance * through - origin).normalize())
    }

    /// Twin of `main` (trace.wgsl) for one pixel, over all its per-sample passes: the colour
    /// and the diagnostic values (hit id, shadow share, deepest ray, mean cut weight).
    fn pixel(&self, x: u32, y: u32, counters: &mut Counters) -> (DVec3, [f64; 4]) {
        let [p00, du, dv] = self.prep.basis;
        let samples = self.prep.settings.samples;
        let inv_samples = 1.0 / samples as f64;
        let mut color = DVec3::ZERO;
        let mut aov = [0.0; 4];
        let (begin, end) = self.prep.sample_range;
        for s in begin..end {
            (counters.aov_hit, counters.aov_lit, counters.aov_visible, counters.aov_depth, counters.aov_cut) =
                (-1.0, 0, 0, 0, 0.0);
            (counters.pixel_key, counters.sample_ix) = (hash_u32(x.wrapping_add(65536u32.wrapping_mul(y))), s);
            let off = self.sample_offset(x, y, s);
            let through = p00 + (x as f64 + off.x) * du + (y as f64 + off.y) * dv;
            let primary = if self.prep.features.lens {
                self.lens_ray(through, x, y, s)
            } else {
                fresh_ray(DVec3::ZERO, through.normalize())
            };
            color += self.trace_path(primary, self.prep.cone_spread() / through.length(), counters) * inv_samples;
            let shadow = if counters.aov_lit > 0 { counters.aov_visible as f64 / counters.aov_lit as f64 } else { -1.0 };
            if s == begin {
                aov = [counters.aov_hit, shadow, 0.0, 0.0];
            }
            aov[2] = aov[2].max(counters.aov_depth as f64);
            aov[3] += counters.aov_cut * inv_samples;
        }
        (color, aov)
    }
}

impl Counters {
    /// The status counters these per-invocation counts add to.
    fn stats(&self) -> RenderStats {
        RenderStats {
            n_rays: self.n_rays,
            n_depth_cap: self.n_depth_cap,
            n_stack_overflow: self.n_stack_overflow,
            n_cutoff: self.n_cutoff,
            n_weight_range: self.n_weight_range,
            ..Default::default()
        }
    }
}

/// A finished CPU render: non-finite pixels counted as the kernel's `main` does.
fn output(prep: &Prepared, image: Image, aov: Vec<[f32; 4]>, mut stats: RenderStats, start: Instant) -> RenderOutput {
    stats.n_nan = image.pixels.iter().filter(|p| !is_finite3(**p)).count() as u64;
    let time = start.elapsed();
    RenderOutput {
        image,
        stats,
        aov: prep.features.aov.then_some(aov),
        trace_time: time,
        trace_timer: "wall clock",
        total_time: time,
        prepare_time: Duration::ZERO,
        device_time: Duration::ZERO,
        compile_time: Duration::ZERO,
        accel_build_time: Duration::ZERO,
        n_bands: 1,
        bvh: None,
        scene_bytes: 0,
        n_refined: 0,
        kernel: None,
    }
}

/// One finished image row: its y, pixels and diagnostic values.
type Row = (u32, Vec<[f32; 3]>, Vec<[f32; 4]>);

/// Joins the worker threads of one render, calling `progress(done, total)` from this thread every
/// quarter second while they run (the f64 reference can take minutes) and once when all have
/// finished well. It looks every 5 ms, so a short render does not wait for the quarter.
fn join_reporting<T>(
    handles: Vec<std::thread::ScopedJoinHandle<'_, T>>,
    done: &AtomicU32,
    total: u32,
    progress: &mut dyn FnMut(u32, u32),
) -> Vec<T> {
    let (mut shown, mut last) = (0, Instant::now());
    while !handles.iter().all(|h| h.is_finished()) {
        std::thread::sleep(Duration::from_millis(5));
        let now = done.load(Ordering::Relaxed);
        if now != shown && now < total && last.elapsed() >= Duration::from_millis(250) {
            progress(now, total);
            (shown, last) = (now, Instant::now());
        }
    }
    let out = handles.into_iter().map(|h| h.join().unwrap_or_else(|e| std::panic::resume_unwind(e))).collect();
    progress(total, total);
    out
}

/// The reference image (f64, rounded to f32 at the end) and its counters, on all CPU threads;
/// `progress` counts rows.
pub fn render(prep: &Prepared, offsets: Offsets, progress: &mut dyn FnMut(u32, u32)) -> RenderOutput {
    let start = Instant::now();
    let reference = Reference::new(prep, offsets);
    let (w, h) = (prep.settings.width, prep.settings.height);
    let threads = std::thread::available_parallelism().map_or(1, |n| n.get()).min(h as usize).max(1);
    let mut image = Image::new(w, h);
    let mut aov = vec![[0.0f32; 4]; (w * h) as usize];
    let mut stats = RenderStats::default();
    let done = AtomicU32::new(0);
    // Interleaved rows spread the expensive parts of the image over all threads.
    let results: Vec<(Vec<Row>, Counters)> = std::thread::scope(|scope| {
        let handles: Vec<_> = (0..threads)
            .map(|t| {
                let (reference, done) = (&reference, &done);
                scope.spawn(move || {
                    let mut counters = Counters::default();
                    let mut rows = Vec::new();
                    for y in (t as u32..h).step_by(threads) {
                        let (row, aov): (Vec<[f32; 3]>, Vec<[f32; 4]>) = (0..w)
                            .map(|x| {
                                let (c, a) = reference.pixel(x, y, &mut counters);
                                ([c.x as f32, c.y as f32, c.z as f32], a.map(|v| v as f32))
                            })
                            .unzip();
                        rows.push((y, row, aov));
                        done.fetch_add(1, Ordering::Relaxed);
                    }
                    (rows, counters)
                })
            })
            .collect();
        join_reporting(handles, &done, h, progress)
    });
    for (rows, c) in results {
        for (y, row, aov_row) in rows {
            image.pixels[(y * w) as usize..((y + 1) * w) as usize].copy_from_slice(&row);
            aov[(y * w) as usize..((y + 1) * w) as usize].copy_from_slice(&aov_row);
        }
        stats += c.stats();
    }
    output(prep, image, aov, stats, start)
}

/// One traced list entry: its place in the list, colour and diagnostic values.
type Entry = (usize, [f32; 3], [f32; 4]);

/// The reference at the pixels of `list` (y · width + x), in list order as a one-row image: the
/// twin of a `HAS_PIXEL_LIST` pass; `progress` counts runs of entries.
pub fn render_list(prep: &Prepared, offsets: Offsets, list: &[u32], progress: &mut dyn FnMut(u32, u32)) -> RenderOutput {
    let start = Instant::now();
    let reference = Reference::new(prep, offsets);
    let width = prep.settings.width;
    let threads = std::thread::available_parallelism().map_or(1, |n| n.get()).max(1);
    // Interleaved runs of 64 entries (one tile) spread the expensive tiles over all threads.
    const RUN: usize = 64;
    let done = AtomicU32::new(0);
    let results: Vec<(Vec<Entry>, Counters)> = std::thread::scope(|scope| {
        let handles: Vec<_> = (0..threads)
            .map(|t| {
                let (reference, done) = (&reference, &done);
                scope.spawn(move || {
                    let mut counters = Counters::default();
                    let mut out = Vec::new();
                    for run in (t * RUN..list.len()).step_by(threads * RUN) {
                        for (i, &p) in list.iter().enumerate().skip(run).take(RUN) {
                            let (c, a) = reference.pixel(p % width, p / width, &mut counters);
                            out.push((i, [c.x as f32, c.y as f32, c.z as f32], a.map(|v| v as f32)));
                        }
                        done.fetch_add(1, Ordering::Relaxed);
                    }
                    (out, counters)
                })
            })
            .collect();
        join_reporting(handles, &done, list.len().div_ceil(RUN) as u32, progress)
    });
    let mut image = Image::new(list.len() as u32, 1);
    let mut aov = vec![[0.0f32; 4]; list.len()];
    let mut stats = RenderStats::default();
    for (entries, c) in results {
        for (i, p, a) in entries {
            image.pixels[i] = p;
            aov[i] = a;
        }
        stats += c.stats();
    }
    output(prep, image, aov, stats, start)
}
