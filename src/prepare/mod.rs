//! The one f64 preparation of a scene for a render: settings, camera basis, camera-relative frames, lights, BVH and kernel features, read by both the f32 packing and the CPU reference.

pub mod features;
pub mod instances;
mod solids;

pub use features::Features;
pub use solids::{Cuboid, Cylinder};

use crate::bvh::{self, Bvh};
use crate::limits::LimitError;
use crate::scene::kinds::{Kind, PrimRanges, KINDS};
use crate::scene::{Adaptive, LightKind, MaterialKind, RenderSettings, Scene};
use glam::{DQuat, DVec2, DVec3};
use std::time::{Duration, Instant};

/// Render settings given on the command line; each replaces the scene's `[render]` value.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct Overrides {
    pub width: Option<u32>,
    pub height: Option<u32>,
    pub samples: Option<u32>,
    pub max_depth: Option<u32>,
    pub cutoff: Option<f64>,
    /// Some(true): adaptive sampling, Some(false): `samples` everywhere, None: as the scene says
    /// (a `samples` override alone means uniform sampling).
    pub adaptive: Option<bool>,
    pub aa_threshold: Option<f64>,
    pub spp_max: Option<u32>,
    pub spp_min: Option<u32>,
    /// `--accel`.
    pub accel: Option<crate::scene::AccelChoice>,
    /// `--glass-shadows`.
    pub glass_shadows: Option<crate::scene::GlassShadows>,
}

impl Overrides {
    /// The scene's settings with these replaced.
    pub fn applied(&self, r: &RenderSettings) -> RenderSettings {
        let adaptive = self.adaptive.unwrap_or(r.adaptive.is_some() && self.samples.is_none());
        let base = r.adaptive.unwrap_or_default();
        RenderSettings {
            width: self.width.unwrap_or(r.width),
            height: self.height.unwrap_or(r.height),
            samples: self.samples.unwrap_or(r.samples),
            max_depth: self.max_depth.unwrap_or(r.max_depth),
            cutoff: self.cutoff.unwrap_or(r.cutoff),
            accel: self.accel.unwrap_or(r.accel),
            glass_shadows: self.glass_shadows.unwrap_or(r.glass_shadows),
            adaptive: adaptive.then(|| Adaptive {
                threshold: self.aa_threshold.unwrap_or(base.threshold),
                max_samples: self.spp_max.unwrap_or(base.max_samples),
                min_samples: self.spp_min.unwrap_or(base.min_samples),
            }),
            ..r.clone()
        }
    }

    pub fn apply(&self, scene: &mut Scene) {
        scene.render = self.applied(&scene.render);
    }
}

/// Whether to trace through a BVH; `Auto` uses one for meshes or more than `BVH_THRESHOLD`
/// primitives, where it wins over testing every primitive (brute force is a debug option).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum BvhChoice {
    #[default]
    Auto,
    Always,
    Never,
}

/// Whether a kernel without a BVH gets the primitive counts as pipeline constants: `Auto`
/// decides by the driver and the render's size (`gpu::tuning`; with a BVH they are always
/// uniforms).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum CountsChoice {
    #[default]
    Auto,
    Constant,
    Uniform,
}

/// Where the kernel reads the small per-object tables (materials, lights, spheres, polygons and
/// their triangles, texture infos) from: `Auto` decides by the driver (`gpu::tuning::uniform_scene`); `Uniform`
/// wherever they fit a 64 KiB uniform array each and the device allows it, else storage.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum TablesChoice {
    #[default]
    Auto,
    Uniform,
    Storage,
}

/// Everything a caller may choose about one render besides the scene: one value for the command
/// line, watch, the benchmarks and the tests, on the GPU and the CPU path alike.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct RenderOptions {
    pub overrides: Overrides,
    pub bvh: BvhChoice,
    pub counts: CountsChoice,
    pub tables: TablesChoice,
    /// Fill the diagnostic buffers (`output::AOVS`).
    pub aov: bool,
    /// Render only this part of the image (`--region`, `--tile`); its pixels equal the same
    /// part of a full render, bit for bit.
    pub region: Option<crate::tiles::Region>,
    /// Trace only samples begin..end of the pattern of `samples` (`--sample-range`): the image is
    /// their sum divided by `samples`, a partial that `gpurt merge` adds to the others.
    pub sample_range: Option<(u32, u32)>,
}

/// The most primitives `BvhChoice::Never` (brute force, a debug option) is allowed: every ray
/// tests every primitive, and lavapipe stops an invocation after 65535 loop iterations.
pub const BRUTE_FORCE_MAX_PRIMS: usize = 4096;

/// Pixel-samples (full image × samples per pixel) from which a kernel without a BVH gets its
/// primitive counts as pipeline constants on lavapipe before Mesa 23 (`gpu::tuning`). There
/// constants unrolled the primitive loops: the showcase traced ~30% faster but compiled ~0.7 s
/// longer cold, and every scene edit compiles anew; below this much work the uniform-count
/// kernel finished first (BENCHMARKS.md, "Constant or uniform counts, by the render's size").
/// Both kernels give the same bytes (tested).
pub const SPECIALISE_MIN: u64 = 3 << 20;

/// Pixel-samples of the full image (not of a tile or partial), so the pieces of one render
/// decide alike and share one kernel.
fn work(settings: &RenderSettings) -> u64 {
    settings.width as u64 * settings.height as u64 * settings.samples.max(1) as u64
}

/// The number of primitives above which `BvhChoice::Auto` builds a BVH.
pub const BVH_THRESHOLD: usize = 32;

/// A sphere, camera-relative.
#[derive(Debug, Clone, PartialEq)]
pub struct Sphere {
    pub center: DVec3,
    pub radius: f64,
    pub material_ix: usize,
    /// World directions to the texture frame (the inverse of the scene's `rotate`).
    pub frame: DQuat,
}

/// A disc as the kernel sees it, camera-relative, in a frame like a polygon's: its plane through
/// `origin`, the plane's point nearest the camera (so a far disc keeps its height to the precision
/// of its distance, not of its centre's), and its centre in the frame (`u_axis`, `v_axis`).
#[derive(Debug, Clone, PartialEq)]
pub struct Disc {
    pub origin: DVec3,
    pub normal: DVec3,
    pub u_axis: DVec3,
    pub v_axis: DVec3,
    pub center: DVec2,
    pub radius: f64,
    pub inner_radius: f64,
    pub material_ix: usize,
    /// Texture coordinates are `uv_offset + uv_mul · (position − center)` in the frame.
    pub uv_mul: f64,
    pub uv_offset: f64,
}

impl Disc {
    fn new(d: &crate::scene::Disc, eye: DVec3) -> Disc {
        let c = d.center - eye;
        let origin = d.normal * d.normal.dot(c);
        let (uv_mul, uv_offset) = match d.uv_scale {
            Some(s) => (s, 0.0),
            None => (0.5 / d.radius, 0.5),
        };
        Disc {
            origin,
            normal: d.normal,
            u_axis: d.u_axis,
            v_axis: d.v_axis,
            center: DVec2::new((c - origin).dot(d.u_axis), (c - origin).dot(d.v_axis)),
            radius: d.radius,
            inner_radius: d.inner_radius,
            material_ix: d.material_ix,
            uv_mul,
            uv_offset,
        }
    }

    /// The disc's bounds, camera-relative: its centre ± radius · √(1 − n_i²) per axis.
    fn bounds(&self) -> bvh::Bounds {
        let c = self.origin + self.center.x * self.u_axis + self.center.y * self.v_axis;
        let half = self.radius * (DVec3::ONE - self.normal * self.normal).max(DVec3::ZERO).powf(0.5);
        bvh::Bounds { lo: c - half, hi: c + half }
    }
}

/// An infinite plane as the kernel sees it, camera-relative: through `origin`, its point nearest
/// the camera, with the texture frame of `scene::texture_frame`; texture coordinates are
/// `uv_scale · local + uv_offset`, `uv_offset` the world mapping's value at `origin` reduced to
/// one period (so they keep their precision however far the camera is from the plane's `point`).
#[derive(Debug, Clone, PartialEq)]
pub struct Plane {
    pub origin: DVec3,
    pub normal: DVec3,
    pub u_axis: DVec3,
    pub v_axis: DVec3,
    pub material_ix: usize,
    pub uv_scale: f64,
    pub uv_offset: DVec2,
}

impl Plane {
    fn new(p: &crate::scene::Plane, eye: DVec3) -> Plane {
        let origin = p.normal * p.normal.dot(p.point - eye);
        let from_point = eye + origin - p.point;
        let at_origin = p.uv_scale * DVec2::new(from_point.dot(p.u_axis), from_point.dot(p.v_axis));
        Plane {
            origin,
            normal: p.normal,
            u_axis: p.u_axis,
            v_axis: p.v_axis,
            material_ix: p.material_ix,
            uv_scale: p.uv_scale,
            uv_offset: at_origin - at_origin.floor(),
        }
    }
}

/// A polygon as the kernel sees it: its plane's frame, camera-relative.
#[derive(Debug, Clone, PartialEq)]
pub struct Polygon {
    pub frame: PolygonFrame,
    pub normal: DVec3,
    pub u_axis: DVec3,
    pub v_axis: DVec3,
    pub material_ix: usize,
    /// Per triangle, the corners' texture coordinates.
    pub uvs: Vec<[DVec2; 3]>,
}

/// What the kernel knows of a polygon beyond the scene's description, in f64, camera-relative.
#[derive(Debug, Clone, PartialEq)]
pub struct PolygonFrame {
    /// The frame's origin: the point of the polygon's plane nearest the camera, so the plane is
    /// placed to the precision of its distance from the camera, not of its far corner's (a
    /// 1e4-wide floor under a camera 1e-3 above it keeps its height to 1e-10).
    pub origin: DVec3,
    /// 2D bounding box (min.xy, max.xy) in the polygon frame.
    pub bbox: [f64; 4],
    /// The polygon is its bounding box.
    pub rect: bool,
    /// Texture coordinates are one affine function of the position (the first triangle's).
    pub affine_uv: bool,
    /// Per triangle: the three edge lines (a, b, c, 1/L_i(v_i)), see `tri_lines`.
    pub tri_lines: Vec<[[f64; 4]; 3]>,
}

/// A light, camera-relative: a point light's position, the unit direction towards a
/// directional light or an area light's shape, its radiance (colour × intensity, the whole
/// light's) and its samples per hit as a grid (`strata` of `light_samples`; 1 × 1 but for area
/// lights).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Light {
    pub kind: LightKind,
    pub radiance: DVec3,
    pub strata: (u32, u32),
}

/// The scene prepared for one render, in f64 and camera-relative (the camera sits at the origin).
#[derive(Debug, Clone)]
pub struct Prepared<'a> {
    pub scene: &'a Scene,
    /// The scene's `[render]` with the overrides applied: what every renderer reads.
    pub settings: RenderSettings,
    /// See `pixel_basis`.
    pub basis: [DVec3; 3],
    pub spheres: Vec<Sphere>,
    pub polygons: Vec<Polygon>,
    pub discs: Vec<Disc>,
    /// Mesh triangle corners (normals and uvs are read from the scene).
    pub triangles: Vec<[DVec3; 3]>,
    pub planes: Vec<Plane>,
    pub boxes: Vec<Cuboid>,
    pub cylinders: Vec<Cylinder>,
    /// Where each kind of primitive lies in the primitive index (`scene::kinds`).
    pub ranges: PrimRanges,
    /// The samples this pass traces, begin..end of `settings.samples` (`RenderOptions::sample_range`).
    pub sample_range: (u32, u32),
    pub lights: Vec<Light>,
    /// Materials some primitive uses (only their textures are uploaded).
    pub used_materials: Vec<bool>,
    pub bvh: Option<Bvh>,
    /// The shared meshes' bottom levels and the instances of them (the top level `bvh` holds
    /// the instances as `PRIM_INSTANCE` entries).
    pub mesh_levels: Vec<instances::MeshLevel>,
    pub instances: Vec<instances::PlacedInstance>,
    /// Host time spent building the BVH (zero without one).
    pub bvh_build_time: Duration,
    pub features: Features,
    /// What the options asked of the primitive counts, and the full image's pixel-samples: what
    /// the GPU path decides `features.uniform_counts` by for its driver (`gpu::tuning`).
    pub counts: CountsChoice,
    pub work: u64,
    /// What the options asked of the small tables (`features.uniform_scene`, decided likewise).
    pub tables: TablesChoice,
}

impl Prepared<'_> {
    /// Bounds of the bounded primitives before the triangles, in prim_ix order (`KINDS`),
    /// camera-relative: the boxes of the driver's acceleration structure (it bounds the
    /// triangles itself).
    pub fn bounds_before_triangles(&self) -> Vec<bvh::Bounds> {
        let p = self;
        prim_bounds(&p.spheres, &p.discs, (&p.boxes, &p.cylinders), &[], (p.scene, &p.ranges))
    }

    /// The sample pattern's grid of strata, (columns, rows): exactly `samples` cells, as square as
    /// the count allows (rows = its largest divisor ≤ √samples: 4 × 4 for 16, 2 × 1 for 2, 7 × 1
    /// for 7), so every sample has a cell of the pixel's area / samples and the cells tile the
    /// pixel; a ⌈√n⌉² grid with n < ⌈√n⌉² cells used would leave part of the pixel unsampled.
    pub fn strata(&self) -> (u32, u32) {
        strata(self.settings.samples)
    }

    /// The spread angle of a primary ray cone per unit of its direction's length `|p00 + x·du + y·dv|`:
    /// one pixel, or the side of a square of one stratum's area, but not under an eighth of a pixel (pbrt-v4's
    /// bound for ray differentials), so a converged reference still filters what no sample count
    /// resolves.
    pub fn cone_spread(&self) -> f64 {
        self.basis[2].length() * (1.0 / (self.settings.samples as f64).sqrt()).max(0.125)
    }

    pub fn n_prims(&self) -> usize {
        self.ranges.total() as usize
    }
}

/// See `Prepared::strata`.
pub fn strata(samples: u32) -> (u32, u32) {
    let root = (samples as f64).sqrt() as u32;
    let rows = (1..=root.max(1)).rev().find(|r| samples % r == 0).unwrap_or(1);
    (samples / rows, rows)
}

/// The primary ray through image position (x, y) (pixel units, y down) has the direction
/// `p00 + x·du + y·dv`, camera-relative.
pub fn pixel_basis(camera: &crate::scene::Camera, r: &RenderSettings) -> [DVec3; 3] {
    let (right, up, forward) = camera.basis();
    let tan_half = (camera.fov.to_radians() * 0.5).tan();
    let aspect = r.width as f64 / r.height as f64;
    let p00 = forward - right * (tan_half * aspect) + up * tan_half;
    let du = right * (2.0 * tan_half * aspect / r.width as f64);
    let dv = -up * (2.0 * tan_half / r.height as f64);
    [p00, du, dv]
}

/// Checks the render settings (the scene's with the overrides applied) and the options together.
pub fn check_settings(settings: &RenderSettings, opts: &RenderOptions) -> Result<(), LimitError> {
    // The whole image may be any size a side allows; what this process renders (its region)
    // must fit in memory: a farm renders a 65536 × 8192 panorama as tiles.
    crate::limits::check_dimensions(settings.width, settings.height)?;
    crate::limits::check_samples(settings.samples)?;
    if let Some(r) = opts.region {
        r.check(settings.width, settings.height)
            .map_err(|e| LimitError { what: "--region/--tile".into(), limit: e.to_string() })?;
    }
    let region = opts.region.unwrap_or(crate::tiles::Region::full(settings.width, settings.height));
    crate::limits::check_pixels(region.width(), region.height())?;
    if let Some((begin, end)) = opts.sample_range {
        if begin >= end || end > settings.samples {
            return Err(LimitError {
                what: format!("--sample-range {begin}..{end}"),
                limit: format!("must be a non-empty part of 0..{} (the samples of the pattern)", settings.samples),
            });
        }
        // (A partial's diagnostics are its own samples': `gpurt view` combines its passes'; the
        // command line refuses them in a partial file, `cli::render::check_pieces`.)
        if settings.adaptive.is_some() {
            return Err(LimitError {
                what: "--sample-range with adaptive sampling".into(),
                limit: "partials are uniform sample sums; render them with --aa uniform".into(),
            });
        }
    }
    if let Some(a) = settings.adaptive {
        crate::limits::check_samples(a.max_samples)?;
        if a.min_samples >= a.max_samples {
            return Err(LimitError {
                what: format!("--spp-min {} with --spp-max {}", a.min_samples, a.max_samples),
                limit: "the first pass's samples must be fewer than a refined pixel's".into(),
            });
        }
        if opts.aov {
            return Err(LimitError {
                what: "diagnostic images (--aov) with adaptive sampling".into(),
                limit: "AOVs are written for uniform sampling only; use --aa uniform".into(),
            });
        }
    }
    Ok(())
}

/// Checks the options against the scene and prepares it: the render limits are checked here,
/// before any allocation for the image or any GPU work (the adapter's, at pipeline creation).
pub fn prepare<'a>(scene: &'a Scene, opts: &RenderOptions) -> Result<Prepared<'a>, LimitError> {
    prepare_pass(scene, opts, false)
}

/// `prepare` for one pass of a render; `pixel_list`: the pass traces a list of pixels (the
/// passes of adaptive sampling).
pub fn prepare_pass<'a>(scene: &'a Scene, opts: &RenderOptions, pixel_list: bool) -> Result<Prepared<'a>, LimitError> {
    let settings = opts.overrides.applied(&scene.render);
    check_settings(&settings, opts)?;
    let ranges = PrimRanges::of(scene);
    check_prim_counts(scene, &ranges, opts)?;
    let eye = scene.camera.position;
    let spheres: Vec<Sphere> = scene
        .spheres
        .iter()
        .map(|s| Sphere { center: s.center - eye, radius: s.radius, material_ix: s.material_ix, frame: s.rotation.inverse() })
        .collect();
    let polygons = kernel_polygons(scene, eye);
    let discs: Vec<Disc> = scene.discs.iter().map(|d| Disc::new(d, eye)).collect();
    let (triangles, n_world_triangles) = kernel_triangles(scene, eye);
    let planes: Vec<Plane> = scene.planes.iter().map(|p| Plane::new(p, eye)).collect();
    let boxes: Vec<Cuboid> = scene.boxes.iter().map(|b| Cuboid::new(b, eye)).collect();
    let cylinders: Vec<Cylinder> = scene.cylinders.iter().map(|c| Cylinder::new(c, eye)).collect();
    let lights = relative_lights(scene);

    let used_materials = used_materials(scene);
    // Over the bounded primitives only: unbounded ones are tested apart from it.
    let n_bounded = ranges.bounded() as usize;
    let use_bvh = n_bounded > 0
        && match opts.bvh {
            BvhChoice::Auto => !triangles.is_empty() || n_bounded > BVH_THRESHOLD,
            BvhChoice::Always => true,
            BvhChoice::Never => false,
        };
    let build_start = Instant::now();
    let first_shared = ranges.first(Kind::Triangle) + n_world_triangles as u32;
    let (mesh_levels, instances) = instances::instanced(scene, eye, first_shared);
    let bvh = use_bvh.then(|| {
        let world = prim_bounds(&spheres, &discs, (&boxes, &cylinders), &triangles[..n_world_triangles], (scene, &ranges));
        top_level(world, &instances, first_shared)
    });
    let bvh_build_time = if use_bvh { build_start.elapsed() } else { Duration::ZERO };

    let features = features(
        &Uses { scene, used_materials: &used_materials, ranges: &ranges, lights: &lights, polygons: &polygons },
        use_bvh,
        opts,
        pixel_list,
        &settings,
    );
    let sample_range = opts.sample_range.unwrap_or((0, settings.samples));
    let work = work(&settings);
    Ok(Prepared {
        scene,
        basis: pixel_basis(&scene.camera, &settings),
        settings,
        spheres,
        polygons,
        discs,
        triangles,
        planes,
        boxes,
        cylinders,
        ranges,
        sample_range,
        lights,
        used_materials,
        bvh,
        mesh_levels,
        instances,
        bvh_build_time,
        features,
        counts: opts.counts,
        tables: opts.tables,
        work,
    })
}

/// The polygons in their frames seen from `eye`, with each triangle's corner uvs.
fn kernel_polygons(scene: &Scene, eye: DVec3) -> Vec<Polygon> {
    scene
        .polygons
        .iter()
        .map(|p| Polygon {
            frame: polygon_frame(p, eye),
            normal: p.normal,
            u_axis: p.u_axis,
            v_axis: p.v_axis,
            material_ix: p.material_ix,
            uvs: p.triangles.iter().map(|t| t.map(|i| p.uvs[i])).collect(),
        })
        .collect()
}

/// The world's triangles camera-relative, then the shared meshes' in their own frames; and how
/// many are the world's.
fn kernel_triangles(scene: &Scene, eye: DVec3) -> (Vec<[DVec3; 3]>, usize) {
    let mut triangles: Vec<[DVec3; 3]> = scene.triangles.iter().map(|t| t.v.map(|v| v - eye)).collect();
    let n_world = triangles.len();
    triangles.extend(scene.shared_meshes.iter().flat_map(|m| m.triangles.iter().map(|t| t.v)));
    (triangles, n_world)
}

/// The top level over the world's bounded primitives (`bounds`, the primitive indices before
/// `first_shared`) and the instances, their entries marked `PRIM_INSTANCE`.
fn top_level(mut bounds: Vec<bvh::Bounds>, instances: &[instances::PlacedInstance], first_shared: u32) -> Bvh {
    bounds.extend(instances.iter().map(|i| i.bounds));
    instances::mark_instances(bvh::build(&bounds), first_shared)
}

/// Refuses more primitives than brute force may test (`--bvh never`) or the kernel can index.
fn check_prim_counts(scene: &Scene, ranges: &PrimRanges, opts: &RenderOptions) -> Result<(), LimitError> {
    let n_prims = ranges.total() as usize;
    if opts.bvh == BvhChoice::Never && n_prims > BRUTE_FORCE_MAX_PRIMS {
        return Err(LimitError {
            what: format!("--bvh never with {n_prims} primitives"),
            limit: format!(
                "at most {BRUTE_FORCE_MAX_PRIMS}: brute force tests every primitive for every ray, and drivers such as \
                 lavapipe stop an invocation after 65535 loop iterations (the picture would be wrong); use --bvh auto"
            ),
        });
    }
    if opts.bvh == BvhChoice::Never && !scene.instances.is_empty() {
        return Err(LimitError {
            what: "--bvh never with instances".to_string(),
            limit: "instances are traced through the BVH only; use --bvh auto".to_string(),
        });
    }
    let max_prims = (1usize << crate::encode::PRIM_IX_BITS) - 1;
    // The BVH's entries (every primitive and instance) are indexed in as many bits.
    let n_prims = n_prims + scene.instances.len();
    if n_prims > max_prims {
        return Err(LimitError {
            what: format!("{n_prims} primitives and instances"),
            limit: format!("at most {max_prims}: the kernel packs a primitive index in {} bits", crate::encode::PRIM_IX_BITS),
        });
    }
    Ok(())
}

/// The lights, camera-relative: a point light's position, the unit direction towards a
/// directional light or an area light's shape, and its radiance.
fn relative_lights(scene: &Scene) -> Vec<Light> {
    let eye = scene.camera.position;
    scene
        .lights
        .iter()
        .map(|l| Light {
            kind: match l.kind {
                LightKind::Point(p) => LightKind::Point(p - eye),
                LightKind::Directional(d) => LightKind::Directional(-d),
                LightKind::Rectangle { corner, edge1, edge2 } => LightKind::Rectangle { corner: corner - eye, edge1, edge2 },
                LightKind::Sphere { center, radius } => LightKind::Sphere { center: center - eye, radius },
            },
            radiance: l.color * l.intensity,
            strata: strata(l.samples),
        })
        .collect()
}

/// Whether some primitive uses each material (only used materials' textures are uploaded).
fn used_materials(scene: &Scene) -> Vec<bool> {
    let mut used = vec![false; scene.materials.len()];
    for m in KINDS.iter().flat_map(|k| k.materials(scene)) {
        used[m] = true;
    }
    for m in scene.instances.iter().filter_map(|i| i.material_ix) {
        used[m] = true;
    }
    used
}

/// What `features` reads of the scene and its preparation.
struct Uses<'a> {
    scene: &'a Scene,
    used_materials: &'a [bool],
    ranges: &'a PrimRanges,
    lights: &'a [Light],
    polygons: &'a [Polygon],
}

/// The kernel features the scene uses: its kinds, used materials' kinds, textures and bounces,
/// lights, the BVH and the options'; the driver-chosen ones at their defaults.
fn features(u: &Uses, use_bvh: bool, opts: &RenderOptions, pixel_list: bool, settings: &RenderSettings) -> Features {
    let (scene, used_materials, lights, polygons) = (u.scene, u.used_materials, u.lights, u.polygons);
    let has = |k: Kind| u.ranges.count(k) > 0;
    let n_prims = u.ranges.total();
    let used =
        |pred: &dyn Fn(&crate::scene::Material) -> bool| scene.materials.iter().zip(used_materials).any(|(m, u)| *u && pred(m));
    let phong = used(&|m| m.kind == MaterialKind::Phong);
    // Mirrors and glass shade (their highlight) only where they have one.
    let highlights = used(&|m| m.kind != MaterialKind::Phong && m.ks > 0.0);
    let lit = !lights.is_empty() && (phong || highlights);
    let environment = scene.environment.is_some();
    // The environment is a texture too (its mip levels, the rays' cones).
    let textures = used(&|m| m.kind == MaterialKind::Phong && m.texture_ix.is_some()) || environment;
    Features {
        objects: n_prims > 0,
        spheres: has(Kind::Sphere),
        polygons: has(Kind::Polygon),
        discs: has(Kind::Disc),
        boxes: has(Kind::Box),
        cylinders: has(Kind::Cylinder),
        planes: has(Kind::Plane),
        lights: lit,
        directional: lit && lights.iter().any(|l| matches!(l.kind, LightKind::Directional(_))),
        area_lights: lit && lights.iter().any(|l| l.kind.is_area()),
        textures,
        bounces: used(&|m| m.kind != MaterialKind::Phong || m.reflect > 0.0),
        glass: used(&|m| m.kind == MaterialKind::Glass),
        glass_shadows: lit
            && settings.glass_shadows == crate::scene::GlassShadows::Filter
            && used(&|m| m.kind == MaterialKind::Glass),
        triangles: has(Kind::Triangle),
        bvh: use_bvh,
        aov: opts.aov,
        lens: scene.camera.aperture > 0.0,
        environment,
        polygon_tris: polygons.iter().any(|p| !p.frame.rect),
        pixel_list,
        // The device's driver may decide otherwise (`gpu::tuning`); this is the default.
        uniform_counts: crate::gpu::tuning::uniform_counts(
            crate::gpu::tuning::DriverClass::Other,
            opts.counts,
            work(settings),
            use_bvh,
        ),
        workgroup_stack: false,
        workgroup_bvh_stack: false,
        // Chosen for the device by the GPU path (`gpu::tuning::uniform_scene`).
        uniform_scene: false,
        // Chosen for the device and `accel` by the GPU path (`gpu::tuning::ray_queries`).
        ray_query: false,
        instances: !scene.instances.is_empty(),
    }
}

/// Bounds of every primitive in prim_ix order (`KINDS`), camera-relative.
fn prim_bounds(
    spheres: &[Sphere],
    discs: &[Disc],
    (boxes, cylinders): (&[Cuboid], &[Cylinder]),
    triangles: &[[DVec3; 3]],
    (scene, ranges): (&Scene, &PrimRanges),
) -> Vec<bvh::Bounds> {
    let eye = scene.camera.position;
    let of_points = |pts: &mut dyn Iterator<Item = DVec3>| pts.fold(bvh::Bounds::EMPTY, |b, p| b.grow(p));
    let mut bounds = Vec::with_capacity(ranges.bounded() as usize);
    for kind in KINDS {
        match kind {
            Kind::Sphere => {
                bounds.extend(spheres.iter().map(|s| bvh::Bounds { lo: s.center - s.radius, hi: s.center + s.radius }))
            }
            Kind::Polygon => bounds.extend(scene.polygons.iter().map(|p| of_points(&mut p.vertices.iter().map(|v| *v - eye)))),
            Kind::Disc => bounds.extend(discs.iter().map(Disc::bounds)),
            Kind::Box => bounds.extend(boxes.iter().map(Cuboid::bounds)),
            Kind::Cylinder => bounds.extend(cylinders.iter().map(Cylinder::bounds)),
            // Unbounded, and last: the BVH covers the indices before it.
            Kind::Plane => {}
            Kind::Triangle => bounds.extend(triangles.iter().map(|t| of_points(&mut t.iter().copied()))),
        }
    }
    bounds
}

/// The frame of polygon `p` seen from `eye`; 2D positions are measured from `PolygonFrame::origin`.
pub fn polygon_frame(p: &crate::scene::Polygon, eye: DVec3) -> PolygonFrame {
    let v0 = p.vertices[0] - eye;
    let origin = p.normal * p.normal.dot(v0);
    let shift = DVec2::new(v0.dot(p.u_axis), v0.dot(p.v_axis));
    let local: Vec<DVec2> = (0..p.vertices.len()).map(|i| p.local(i) + shift).collect();
    let lo = local.iter().fold(DVec2::splat(f64::INFINITY), |m, v| m.min(*v));
    let hi = local.iter().fold(DVec2::splat(f64::NEG_INFINITY), |m, v| m.max(*v));
    let eps = 1e-9 * (hi - lo).max_element();
    let on_corner = |v: &DVec2| {
        ((v.x - lo.x).abs() <= eps || (v.x - hi.x).abs() <= eps) && ((v.y - lo.y).abs() <= eps || (v.y - hi.y).abs() <= eps)
    };
    PolygonFrame {
        origin,
        bbox: [lo.x, lo.y, hi.x, hi.y],
        // Four vertices on the box's corners of a simple polygon are the four distinct corners.
        rect: local.len() == 4 && local.iter().all(on_corner),
        affine_uv: uv_is_affine(p, &local),
        tri_lines: p.triangles.iter().map(|t| tri_lines(&local, *t)).collect(),
    }
}

/// Whether the first triangle's linear uv interpolation reproduces every vertex's uv.
fn uv_is_affine(p: &crate::scene::Polygon, local: &[DVec2]) -> bool {
    let [i0, i1, i2] = p.triangles[0];
    let (a, b, c) = (local[i0], local[i1], local[i2]);
    let det = (b - a).perp_dot(c - a);
    let scale = p.uvs.iter().fold(1.0f64, |m, uv| m.max(uv.abs().max_element()));
    local.iter().zip(&p.uvs).all(|(q, uv)| {
        let w1 = (q - a).perp_dot(c - a) / det;
        let w2 = (b - a).perp_dot(q - a) / det;
        let fit = p.uvs[i0] + (p.uvs[i1] - p.uvs[i0]) * w1 + (p.uvs[i2] - p.uvs[i0]) * w2;
        (fit - *uv).abs().max_element() <= 1e-9 * scale
    })
}

/// Edge lines of triangle `t` (indices into the polygon's 2D vertices `local`): line i is the edge
/// opposite vertex i, (a, b, c) with a·x + b·y + c > 0 inside, and 1 / L_i(v_i) for barycentrics.
/// The line of an edge is computed once, from its lower-indexed vertex, and negated exactly where
/// the triangle runs the edge the other way, so neighbouring triangles share it bit for bit.
pub fn tri_lines(local: &[DVec2], t: [usize; 3]) -> [[f64; 4]; 3] {
    let line = |a: usize, b: usize, opposite: usize| -> [f64; 4] {
        let (lo, hi, sign) = if a < b { (a, b, 1.0) } else { (b, a, -1.0) };
        let (pa, pb) = (local[lo], local[hi]);
        let (la, lb) = (-(pb.y - pa.y), pb.x - pa.x);
        let lc = -(la * pa.x + lb * pa.y);
        let (la, lb, lc) = (sign * la, sign * lb, sign * lc);
        let q = local[opposite];
        [la, lb, lc, 1.0 / (la * q.x + lb * q.y + lc)]
    };
    [line(t[1], t[2], t[0]), line(t[2], t[0], t[1]), line(t[0], t[1], t[2])]
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn counts_are_decided_by_the_full_image_and_never_constant_with_a_bvh() {
        let scene = crate::scene::showcase().expect("the showcase parses");
        let at = |opts: RenderOptions| {
            let p = prepare(&scene, &opts).expect("within the limits");
            (p.features.uniform_counts, p.counts, p.work)
        };
        let samples = |n| Overrides { samples: Some(n), ..Default::default() };
        let pixels = scene.render.width as u64 * scene.render.height as u64;
        let whole = RenderOptions { overrides: samples(4), ..Default::default() };
        assert_eq!(at(whole), (false, CountsChoice::Auto, 4 * pixels));
        let uniform = RenderOptions { counts: CountsChoice::Uniform, ..whole };
        assert!(at(uniform).0);
        let bvh = RenderOptions { counts: CountsChoice::Constant, bvh: BvhChoice::Always, ..whole };
        assert!(at(bvh).0, "through a BVH the counts are uniforms");
        // A region or a sample range renders part of the same image: the same decision.
        let part = RenderOptions {
            region: Some(crate::tiles::Region { x0: 0, y0: 0, x1: 8, y1: 8 }),
            sample_range: Some((0, 1)),
            ..whole
        };
        assert_eq!(at(part), at(whole));
    }

    #[test]
    fn strata_tile_the_pixel_with_exactly_one_cell_per_sample() {
        assert_eq!(strata(1), (1, 1));
        assert_eq!(strata(2), (2, 1));
        assert_eq!(strata(16), (4, 4));
        assert_eq!(strata(6), (3, 2));
        assert_eq!(strata(7), (7, 1));
        assert_eq!(strata(65536), (256, 256));
        for n in 1..=1024 {
            let (cols, rows) = strata(n);
            assert_eq!(cols * rows, n, "{n}");
            assert!(rows <= cols, "{n}");
            // As square as n allows: no divisor of n lies between rows and sqrt(n).
            assert!((rows + 1..=(n as f64).sqrt() as u32).all(|r| n % r != 0), "{n}: {cols}×{rows}");
        }
    }
}
