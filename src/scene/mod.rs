//! The validated scene, in f64 world coordinates: what the parser produces and every renderer reads.

mod assets;
pub mod gltf;
mod instances;
pub mod kinds;
mod mesh;
pub mod mip;
pub mod model;
pub mod obj;
mod parse;
mod polygon;
mod schema;

pub use assets::{Assets, SHOWCASE_ASSETS, SHOWCASE_TOML};
pub use parse::{load_file, parse, showcase};

use glam::{DQuat, DVec2, DVec3};
use std::fmt;

#[derive(Debug, Clone, PartialEq)]
pub struct Scene {
    pub camera: Camera,
    pub render: RenderSettings,
    pub lights: Vec<Light>,
    pub textures: Vec<Texture>,
    pub materials: Vec<Material>,
    pub spheres: Vec<Sphere>,
    pub polygons: Vec<Polygon>,
    pub discs: Vec<Disc>,
    pub triangles: Vec<Triangle>,
    pub planes: Vec<Plane>,
    pub boxes: Vec<Cuboid>,
    pub cylinders: Vec<Cylinder>,
    /// Things worth telling the user that are not errors (e.g. a textured mesh without uvs).
    pub warnings: Vec<String>,
    /// Every mesh, MTL and MTL texture file the scene read (textures are in `textures`).
    pub mesh_files: Vec<std::path::PathBuf>,
    /// Each `[[meshes]]` entry as placed, for the render report.
    pub meshes: Vec<MeshInfo>,
    /// What escaping rays see instead of `render.background` (`[render] environment`).
    pub environment: Option<Environment>,
    /// Meshes placed by `[[instances]]`: their triangles once each (after `triangles` in the
    /// triangle index, `Scene::triangle`), in the frame their own entry placed them.
    pub shared_meshes: Vec<SharedMesh>,
    /// Every placement of a shared mesh, its own entry's included (unless `place = false`).
    pub instances: Vec<Instance>,
}

/// A mesh that `[[instances]]` place: its triangles stored once, as its `[[meshes]]` or
/// `[[gltf]]` entry placed them (its scale, rotation and translation are the instances' frame).
#[derive(Debug, Clone, PartialEq)]
pub struct SharedMesh {
    /// The entry's `name` (`by_name`), else its file (a repeated file, a glTF file's mesh).
    pub name: String,
    /// Whether `[[instances]]` place it by `name`.
    pub by_name: bool,
    pub triangles: Vec<Triangle>,
}

impl SharedMesh {
    /// The bounds of its triangles, (lo, hi); None without any.
    pub fn bounds(&self) -> Option<(DVec3, DVec3)> {
        let grow = |(lo, hi): (DVec3, DVec3), v: DVec3| (lo.min(v), hi.max(v));
        (!self.triangles.is_empty())
            .then(|| self.triangles.iter().flat_map(|t| t.v).fold((DVec3::INFINITY, DVec3::NEG_INFINITY), grow))
    }
}

/// One placement of a shared mesh: world = linear · p + translate for each of its points p.
#[derive(Debug, Clone, PartialEq)]
pub struct Instance {
    pub mesh_ix: usize,
    pub linear: glam::DMat3,
    pub translate: DVec3,
    /// The instance's `material`, in place of its triangles' own.
    pub material_ix: Option<usize>,
}

impl Instance {
    /// The world bounds of the instance of a mesh bounded by (`lo`, `hi`): the box's eight corners placed.
    pub fn bounds(&self, (mesh_lo, mesh_hi): (DVec3, DVec3)) -> (DVec3, DVec3) {
        (0..8).fold((DVec3::INFINITY, DVec3::NEG_INFINITY), |(lo, hi), k| {
            let corner = DVec3::select(glam::BVec3::new(k & 1 != 0, k & 2 != 0, k & 4 != 0), mesh_hi, mesh_lo);
            let p = self.linear * corner + self.translate;
            (lo.min(p), hi.max(p))
        })
    }
}

/// An equirectangular panorama around the scene (`environment`, `environment_rotate`,
/// `environment_intensity`): an escaping ray in direction d, turned by -rotate about +y, reads
/// u = 0.5 + atan2(d.x, -d.z) / 2π, v = 0.5 + atan2(d.y, |d.xz|) / π (v up, OBJ's convention),
/// so looking along -z with up +y faces the image's centre column and +x is to its right: the
/// panorama reads as photographed from inside, unmirrored.
#[derive(Debug, Clone, PartialEq)]
pub struct Environment {
    /// The path as the scene gives it (relative to the scene file).
    pub file: String,
    /// Its decoded image among `Scene::textures`.
    pub texture_ix: usize,
    /// Degrees about +y, counter-clockwise seen from above.
    pub rotate: f64,
    /// A factor on its linear radiance.
    pub intensity: f64,
}

impl Environment {
    /// `rotate` in radians, reduced to [-π, π) first in degrees (exactly), so the kernel's f32
    /// sine and cosine get an argument they are accurate for, whatever turn the scene gives.
    pub fn turn_radians(&self) -> f64 {
        ((self.rotate + 180.0).rem_euclid(360.0) - 180.0).to_radians()
    }
}

impl Scene {
    /// How many triangles the triangle index holds: the world's, then each shared mesh's.
    pub fn n_triangles(&self) -> usize {
        self.triangles.len() + self.shared_meshes.iter().map(|m| m.triangles.len()).sum::<usize>()
    }

    /// Every triangle of the triangle index, in order: the world's (in world space), then each
    /// shared mesh's (in its own frame).
    pub fn all_triangles(&self) -> impl Iterator<Item = &Triangle> + '_ {
        self.triangles.iter().chain(self.shared_meshes.iter().flat_map(|m| &m.triangles))
    }

    /// Triangle `ix` of the triangle index (`all_triangles`).
    pub fn triangle(&self, ix: usize) -> &Triangle {
        let mut rest = ix;
        if rest < self.triangles.len() {
            return &self.triangles[rest];
        }
        rest -= self.triangles.len();
        for m in &self.shared_meshes {
            if rest < m.triangles.len() {
                return &m.triangles[rest];
            }
            rest -= m.triangles.len();
        }
        panic!("triangle {ix} past the {} of the triangle index", self.n_triangles())
    }

    /// Triangles placed in the world: the world's and every instance's.
    pub fn placed_triangles(&self) -> u64 {
        let shared: u64 = self.instances.iter().map(|i| self.shared_meshes[i.mesh_ix].triangles.len() as u64).sum();
        self.triangles.len() as u64 + shared
    }

    /// The bounds of everything placed: the world's triangles and every instance's box.
    pub fn placed_bounds(&self) -> (DVec3, DVec3) {
        let grow = |(lo, hi): (DVec3, DVec3), p: DVec3| (lo.min(p), hi.max(p));
        let world = self.triangles.iter().flat_map(|t| t.v).fold((DVec3::INFINITY, DVec3::NEG_INFINITY), grow);
        let meshes: Vec<Option<(DVec3, DVec3)>> = self.shared_meshes.iter().map(SharedMesh::bounds).collect();
        self.instances
            .iter()
            .filter_map(|i| meshes[i.mesh_ix].map(|b| i.bounds(b)))
            .fold(world, |b, (lo, hi)| grow(grow(b, lo), hi))
    }

    /// The mean of every placed triangle corner (the world's and every instance's), the origin
    /// where there is none.
    pub fn placed_centre(&self) -> DVec3 {
        let sums: Vec<(DVec3, f64)> = self
            .shared_meshes
            .iter()
            .map(|m| (m.triangles.iter().flat_map(|t| t.v).sum(), 3.0 * m.triangles.len() as f64))
            .collect();
        let (mut sum, mut n) = (self.triangles.iter().flat_map(|t| t.v).sum::<DVec3>(), 3.0 * self.triangles.len() as f64);
        for i in &self.instances {
            let (s, k) = sums[i.mesh_ix];
            (sum, n) = (sum + i.linear * s + k * i.translate, n + k);
        }
        if n > 0.0 {
            sum / n
        } else {
            DVec3::ZERO
        }
    }

    /// Every file the scene read (`scene_path`, the file it was loaded from, if any): what an
    /// output must not be (render checks it before rendering, watch after every scene edit).
    pub fn input_files(&self, scene_path: Option<&std::path::Path>) -> Vec<std::path::PathBuf> {
        let mut inputs: Vec<std::path::PathBuf> = self.mesh_files.clone();
        if let Some(p) = scene_path {
            inputs.push(p.to_path_buf());
            let dir = p.parent().map(std::path::Path::to_path_buf).unwrap_or_default();
            inputs.extend(self.textures.iter().map(|t| dir.join(&t.file)));
        }
        inputs
    }
}

/// A placed mesh: its file (as the scene gives it), triangle count and world bounds after the
/// transform (users place models by them).
#[derive(Debug, Clone, PartialEq)]
pub struct MeshInfo {
    pub file: String,
    pub n_triangles: usize,
    pub lo: DVec3,
    pub hi: DVec3,
}

/// A mesh triangle in world space: positions, shading normals (the geometric normal for flat
/// shading) and texture coordinates per corner.
#[derive(Debug, Clone, PartialEq)]
pub struct Triangle {
    pub v: [DVec3; 3],
    pub n: [DVec3; 3],
    pub uv: [DVec2; 3],
    pub material_ix: usize,
}

#[derive(Debug, Clone, PartialEq)]
pub struct Camera {
    pub position: DVec3,
    pub look_at: DVec3,
    pub up: DVec3,
    /// Vertical field of view in degrees.
    pub fov: f64,
    /// The thin lens's radius (`aperture`, world units): 0 is a pinhole, everything sharp.
    pub aperture: f64,
    /// Distance along the view direction of the plane in focus (`focus_distance`; default: to
    /// `look_at`).
    pub focus_distance: f64,
}

impl Camera {
    /// A pinhole camera (no lens) focused at `look_at`.
    pub fn pinhole(position: DVec3, look_at: DVec3, up: DVec3, fov: f64) -> Camera {
        Camera { position, look_at, up, fov, aperture: 0.0, focus_distance: (look_at - position).length() }
    }

    /// Orthonormal (right, up, forward) with right = forward × up: +x is on the image's left
    /// for a camera looking along +z.
    pub fn basis(&self) -> (DVec3, DVec3, DVec3) {
        let forward = (self.look_at - self.position).normalize();
        let right = forward.cross(self.up).normalize();
        let up = right.cross(forward);
        (right, up, forward)
    }
}

#[derive(Debug, Clone, PartialEq)]
pub struct RenderSettings {
    pub width: u32,
    pub height: u32,
    pub samples: u32,
    pub max_depth: u32,
    pub background: DVec3,
    pub ambient: f64,
    /// Throughput cut-off: a secondary ray whose weight (largest channel of the product of
    /// reflectances along its path) is below this is not traced and returns `background`.
    /// 0 traces every ray the depth cap allows.
    pub cutoff: f64,
    /// Adaptive sampling instead of `samples` per pixel everywhere (`samples = "adaptive"`).
    pub adaptive: Option<Adaptive>,
    /// Which acceleration structure the GPU traces (`accel`; `--accel` overrides it).
    pub accel: AccelChoice,
    /// What glass does to shadow rays (`glass_shadows`; `--glass-shadows` overrides it).
    pub glass_shadows: GlassShadows,
}

/// What a shadow ray does at glass: stops (`Opaque`, the default, what every earlier picture
/// shows), or passes on, weighted at each glass surface it crosses by the light the glass
/// transmits there, its tint where it enters and 1 − Fresnel reflectance, without bending
/// (`Filter`: POV-Ray's `filter`, a tinted, lighter shadow; docs/shading.md).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum GlassShadows {
    #[default]
    Opaque,
    Filter,
}

impl GlassShadows {
    /// The names `glass_shadows` and `--glass-shadows` take.
    pub const NAMES: [&'static str; 2] = ["opaque", "filter"];

    pub fn parse(name: &str) -> Option<GlassShadows> {
        match name {
            "opaque" => Some(GlassShadows::Opaque),
            "filter" => Some(GlassShadows::Filter),
            _ => None,
        }
    }
}

/// The acceleration structure a GPU render traces: the driver's through ray queries
/// (`Hardware`, where the adapter has them), gpurt's BVH walked in the kernel (`Software`), or
/// whichever measured faster for the adapter (`Auto`, `gpu::tuning::ray_queries`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum AccelChoice {
    #[default]
    Auto,
    Hardware,
    Software,
}

impl AccelChoice {
    /// The names `accel` and `--accel` take.
    pub const NAMES: [&'static str; 3] = ["auto", "hardware", "software"];

    pub fn parse(name: &str) -> Option<AccelChoice> {
        match name {
            "auto" => Some(AccelChoice::Auto),
            "hardware" => Some(AccelChoice::Hardware),
            "software" => Some(AccelChoice::Software),
            _ => None,
        }
    }

    pub fn name(self) -> &'static str {
        match self {
            AccelChoice::Auto => "auto",
            AccelChoice::Hardware => "hardware",
            AccelChoice::Software => "software",
        }
    }
}

/// Adaptive anti-aliasing: `min_samples` at every pixel (the pattern of `samples =
/// min_samples`; 1 is the pixel centre), then `max_samples` stratified samples (the pattern of
/// `samples = max_samples`) at every pixel whose first-pass colour differs from a 4-neighbour's
/// by more than `threshold` (largest channel, sRGB-encoded, 0..1), and at that neighbour.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Adaptive {
    pub threshold: f64,
    pub max_samples: u32,
    /// Below `max_samples`.
    pub min_samples: u32,
}

impl Default for Adaptive {
    fn default() -> Self {
        Adaptive { threshold: 0.1, max_samples: 16, min_samples: 1 }
    }
}

impl Default for RenderSettings {
    fn default() -> Self {
        RenderSettings {
            width: 640,
            height: 480,
            samples: 1,
            max_depth: MAX_DEPTH,
            background: DVec3::new(0.05, 0.05, 0.1),
            ambient: 0.1,
            cutoff: DEFAULT_CUTOFF,
            adaptive: None,
            accel: AccelChoice::Auto,
            glass_shadows: GlassShadows::Opaque,
        }
    }
}

/// The default throughput cut-off, POV-Ray's default `adc_bailout`: a cut ray changes its pixel by
/// at most 1/255 of the radiance it could have brought back. Measured on the speed-against-error
/// front (reports/speed_vs_error.md); where exact was 2.8-11x slower for no visible gain.
pub const DEFAULT_CUTOFF: f64 = 1.0 / 255.0;

/// The deepest reflection/refraction a scene may ask for; the WGSL stack is sized from it.
pub const MAX_DEPTH: u32 = 10;

#[derive(Debug, Clone, PartialEq)]
pub struct Light {
    pub kind: LightKind,
    pub color: DVec3,
    pub intensity: f64,
    /// Shadow and Phong samples over an area light per hit and pixel sample (`light_samples`;
    /// 1 for point and directional lights).
    pub samples: u32,
}

#[derive(Debug, Clone, Copy, PartialEq)]
pub enum LightKind {
    /// A point light at this position.
    Point(DVec3),
    /// Sunlight: parallel rays travelling along this unit direction (as Mitsuba 3's
    /// `directional` emitter takes it), shadow rays to infinity.
    Directional(DVec3),
    /// An area light over the parallelogram `corner + u·edge1 + v·edge2`, u and v in [0, 1]
    /// (POV-Ray's `area_light` axes): the intensity spread evenly over it, no fall-off.
    Rectangle { corner: DVec3, edge1: DVec3, edge2: DVec3 },
    /// An area light over a sphere's outline as seen from the lit point (the disc of the
    /// sphere's points that face it), the intensity spread evenly over that disc, no fall-off.
    Sphere { center: DVec3, radius: f64 },
}

impl LightKind {
    /// Whether the light has a shape (soft shadows, `light_samples`).
    pub fn is_area(&self) -> bool {
        matches!(self, LightKind::Rectangle { .. } | LightKind::Sphere { .. })
    }

    /// Where the light sits: a point light's position, an area light's centre (None for sunlight).
    pub fn center(&self) -> Option<DVec3> {
        match *self {
            LightKind::Point(p) => Some(p),
            LightKind::Directional(_) => None,
            LightKind::Rectangle { corner, edge1, edge2 } => Some(corner + 0.5 * (edge1 + edge2)),
            LightKind::Sphere { center, .. } => Some(center),
        }
    }
}

/// A decoded texture: linear RGB, rows from the top of the image.
#[derive(Debug, Clone, PartialEq)]
pub struct Texture {
    pub name: String,
    /// The path as the scene file gives it (relative to the scene file).
    pub file: String,
    /// The mip-map chain, full size first (see `mip::mip_chain`).
    pub levels: Vec<TextureLevel>,
}

/// One level of a texture: linear RGB, rows from the top of the image down.
#[derive(Debug, Clone, PartialEq)]
pub struct TextureLevel {
    pub width: u32,
    pub height: u32,
    pub texels: Vec<[f32; 3]>,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum MaterialKind {
    Phong,
    Mirror,
    Glass,
}

#[derive(Debug, Clone, PartialEq)]
pub struct Material {
    pub name: String,
    pub kind: MaterialKind,
    pub color: DVec3,
    pub texture_ix: Option<usize>,
    pub ka: f64,
    pub kd: f64,
    pub ks: f64,
    pub shininess: f64,
    pub reflect: f64,
    pub ior: f64,
}

impl Material {
    /// What a material of `kind` has where the scene (or an MTL file) gives no value: the one
    /// place for material defaults. Mirrors and glass have no ambient or diffuse term, and their
    /// optional Phong highlight (ks, shininess) defaults to none.
    pub fn defaults(kind: MaterialKind) -> Material {
        let phong = kind == MaterialKind::Phong;
        Material {
            name: String::new(),
            kind,
            color: if kind == MaterialKind::Mirror { DVec3::splat(0.9) } else { DVec3::ONE },
            texture_ix: None,
            ka: if phong { 1.0 } else { 0.0 },
            kd: if phong { 0.8 } else { 0.0 },
            ks: if phong { 0.5 } else { 0.0 },
            shininess: 32.0,
            reflect: 0.0,
            ior: 1.5,
        }
    }
}

#[derive(Debug, Clone, PartialEq)]
pub struct Sphere {
    pub center: DVec3,
    pub radius: f64,
    pub material_ix: usize,
    /// The texture frame's orientation in the world (`rotate`, degrees about x, then y, then z).
    pub rotation: DQuat,
}

/// A flat disc, or an annulus where `inner_radius` > 0, in its plane through `center`.
#[derive(Debug, Clone, PartialEq)]
pub struct Disc {
    pub center: DVec3,
    /// Unit; the side the texture reads unmirrored from.
    pub normal: DVec3,
    pub radius: f64,
    pub inner_radius: f64,
    pub material_ix: usize,
    /// The texture frame in the plane, `u_axis × v_axis = normal`: `v_axis` is +y projected on
    /// the plane (+z for a disc within 2.6° of horizontal), so a texture stands upright.
    pub u_axis: DVec3,
    pub v_axis: DVec3,
    /// Planar mapping repeating every 1/uv_scale units from the centre; None: the image spans
    /// the disc's bounding square.
    pub uv_scale: Option<f64>,
}

impl Disc {
    /// The disc in the plane through `center` with `normal` (unit), its texture frame by the rule
    /// of `u_axis`.
    pub fn new(center: DVec3, normal: DVec3, radius: f64, inner_radius: f64, material_ix: usize, uv_scale: Option<f64>) -> Disc {
        let (u_axis, v_axis) = texture_frame(normal);
        Disc { center, normal, radius, inner_radius, material_ix, u_axis, v_axis, uv_scale }
    }
}

/// The texture frame (u_axis, v_axis) of a disc or plane with unit `normal`: `v_axis` is +y
/// projected on the plane (+z within 2.6° of horizontal), `u_axis = v_axis × normal`, so
/// `u_axis × v_axis = normal` and a texture stands upright and unmirrored seen from the front.
pub fn texture_frame(normal: DVec3) -> (DVec3, DVec3) {
    let up = if normal.y.abs() > 0.999 { DVec3::Z } else { DVec3::Y };
    let v_axis = (up - normal * normal.dot(up)).normalize();
    (v_axis.cross(normal), v_axis)
}

/// An infinite plane through `point`, textured by planar mapping: `uv = uv_scale · ((p − point)·u_axis,
/// (p − point)·v_axis)` in the frame of `texture_frame`.
#[derive(Debug, Clone, PartialEq)]
pub struct Plane {
    pub point: DVec3,
    /// Unit; the side the texture reads unmirrored from.
    pub normal: DVec3,
    pub material_ix: usize,
    pub u_axis: DVec3,
    pub v_axis: DVec3,
    pub uv_scale: f64,
}

/// A box (`[[boxes]]`; `Cuboid` in code, where `Box` is Rust's): centred on `center`, `half` its
/// half-sizes along its own axes (unit, right-handed: the rotated x, y and z).
#[derive(Debug, Clone, PartialEq)]
pub struct Cuboid {
    pub center: DVec3,
    pub axes: [DVec3; 3],
    pub half: DVec3,
    pub material_ix: usize,
    /// Planar mapping on every face repeating every 1/uv_scale units from its bottom-left corner;
    /// None: the image spans each face.
    pub uv_scale: Option<f64>,
}

/// A cylinder from `base` to `cap` (`[[cylinders]]`): a tube of `radius`, closed by two discs
/// unless `open`.
#[derive(Debug, Clone, PartialEq)]
pub struct Cylinder {
    pub base: DVec3,
    pub cap: DVec3,
    pub radius: f64,
    pub open: bool,
    pub material_ix: usize,
    /// Unit, from base to cap.
    pub axis: DVec3,
    pub length: f64,
    /// The tube's texture frame with `axis`: (x_axis, axis, z_axis) right-handed, the image's
    /// centre column towards −z_axis, which is −z across the axis (+y for an axis within 2.6°
    /// of z), so a standing cylinder's texture faces a camera in front as a sphere's does.
    pub x_axis: DVec3,
    pub z_axis: DVec3,
}

impl Cylinder {
    pub fn new(base: DVec3, cap: DVec3, radius: f64, open: bool, material_ix: usize) -> Cylinder {
        let d = cap - base;
        let length = d.length();
        let axis = (d / d.abs().max_element()).normalize();
        let back = if axis.z.abs() > 0.999 { DVec3::NEG_Y } else { DVec3::Z };
        let z_axis = (back - axis * axis.dot(back)).normalize();
        Cylinder { base, cap, radius, open, material_ix, axis, length, x_axis: axis.cross(z_axis), z_axis }
    }
}

/// Rotation by `degrees` about x, then y, then z (meshes' and spheres' `rotate`).
pub fn rotation_xyz(degrees: DVec3) -> glam::DMat3 {
    let r = degrees * (std::f64::consts::PI / 180.0);
    glam::DMat3::from_rotation_z(r.z) * glam::DMat3::from_rotation_y(r.y) * glam::DMat3::from_rotation_x(r.x)
}

/// A planar simple polygon with its triangulation (indices into `vertices`, counter-clockwise
/// about `normal`) and a 2D frame: first vertex, `u_axis` along the first edge, `v_axis` = normal × u_axis.
#[derive(Debug, Clone, PartialEq)]
pub struct Polygon {
    pub vertices: Vec<DVec3>,
    pub uvs: Vec<DVec2>,
    pub material_ix: usize,
    pub normal: DVec3,
    pub u_axis: DVec3,
    pub v_axis: DVec3,
    pub triangles: Vec<[usize; 3]>,
}

impl Polygon {
    /// Vertex `i` in the polygon's 2D frame.
    pub fn local(&self, i: usize) -> DVec2 {
        let d = self.vertices[i] - self.vertices[0];
        DVec2::new(d.dot(self.u_axis), d.dot(self.v_axis))
    }
}

/// A scene problem, located in the scene file.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct SceneError {
    pub file: String,
    pub line: u32,
    pub column: u32,
    pub message: String,
}

impl fmt::Display for SceneError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        if self.line == 0 {
            // The whole file is at fault (it cannot be read): no position to name.
            return write!(f, "{}: {}", self.file, self.message);
        }
        write!(f, "{}:{}:{}: {}", self.file, self.line, self.column, self.message)
    }
}

impl std::error::Error for SceneError {}
