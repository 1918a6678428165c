//! A glTF file rendered as a scene of its own (`gpurt render model.glb`): its first camera and its lights, or a camera framing its bounds and a default light, each said in the warnings.

use super::gltf::{load_gltf_shared, scene_lights, GltfCamera};
use super::schema::RawMesh;
use super::{Camera, Light, LightKind, RenderSettings, Scene, SceneError};
use glam::DVec3;
use std::path::Path;

/// Whether `path` names a glTF file (`.gltf` or `.glb`, any case).
pub fn is_gltf(path: &Path) -> bool {
    path.extension().and_then(|e| e.to_str()).is_some_and(|e| e.eq_ignore_ascii_case("gltf") || e.eq_ignore_ascii_case("glb"))
}

/// The vertical field of view of the framing camera, degrees.
const FRAMING_FOV: f64 = 40.0;

/// The scene of a glTF file alone: its meshes as they stand, its first perspective camera (its
/// aspect ratio setting the image's height at 640 wide), its lights; without a camera, one
/// looking at its bounds from the front (+z), a little above and to the side, framing them;
/// without lights, one directional light from above the camera's left.
pub fn load_gltf_scene(path: &Path) -> Result<Scene, SceneError> {
    let shown = crate::console::shown(path);
    let fail = |message: String| SceneError { file: shown.clone(), line: 0, column: 0, message };
    let model = load_gltf_shared(path, true).map_err(|e| fail(e.message))?;
    let mut scene = empty_scene();
    let name = path.file_name().map_or_else(|| shown.clone(), |n| n.to_string_lossy().into_owned());
    let raw = RawMesh {
        file: toml::Spanned::new(0..0, name),
        material: None,
        translate: None,
        rotate: None,
        scale: None,
        smooth: None,
        name: None,
        place: None,
    };
    let mut texels_left = crate::limits::MAX_TEXELS;
    let err = |_: std::ops::Range<usize>, message: String| fail(message);
    let (lights, cameras) =
        super::mesh::add_gltf_model(&mut scene, &model, path, (&raw, "the file"), None, &mut texels_left, &err)?;
    super::instances::prune(&mut scene);
    if scene.placed_triangles() == 0 {
        scene.warnings.push(format!("{shown}: no triangles to render"));
    }
    let (lo, hi) = scene.placed_bounds();
    let centre = if lo.x <= hi.x { 0.5 * (lo + hi) } else { DVec3::ZERO };
    let radius = if lo.x <= hi.x { (0.5 * (hi - lo).length()).max(1e-9) } else { 1.0 };
    match cameras.iter().find(|c| usable(c)) {
        Some(c) => {
            scene.camera = from_gltf(c, centre);
            if let Some(aspect) = c.aspect.filter(|a| *a > 0.0 && a.is_finite()) {
                scene.render.height =
                    ((scene.render.width as f64 / aspect).round() as u32).clamp(1, crate::limits::MAX_DIMENSION);
            }
        }
        None => {
            scene.camera = framing(centre, radius);
            scene.warnings.push(format!(
                "{shown}: no camera in the file: framing its bounds from the front (+z), {FRAMING_FOV}° field of view"
            ));
        }
    }
    scene.lights = scene_lights(&lights, centre);
    if scene.lights.is_empty() {
        let towards = scene.camera.look_at - scene.camera.position;
        let (right, up, _) = scene.camera.basis();
        let direction = (towards.normalize() - up + 0.5 * right).normalize();
        scene.lights.push(Light { kind: LightKind::Directional(direction), color: DVec3::ONE, intensity: 1.0, samples: 1 });
        scene.warnings.push(format!("{shown}: no lights in the file: one directional light from above the camera's left"));
    }
    Ok(scene)
}

fn empty_scene() -> Scene {
    Scene {
        camera: framing(DVec3::ZERO, 1.0),
        render: RenderSettings::default(),
        lights: Vec::new(),
        textures: Vec::new(),
        materials: Vec::new(),
        spheres: Vec::new(),
        polygons: Vec::new(),
        discs: Vec::new(),
        triangles: Vec::new(),
        planes: Vec::new(),
        boxes: Vec::new(),
        cylinders: Vec::new(),
        warnings: Vec::new(),
        mesh_files: Vec::new(),
        meshes: Vec::new(),
        shared_meshes: Vec::new(),
        instances: Vec::new(),
        environment: None,
    }
}

fn usable(c: &GltfCamera) -> bool {
    c.position.is_finite()
        && c.forward.length() > 0.5
        && c.forward.cross(c.up).length() > 1e-6
        && c.yfov_degrees > 0.0
        && c.yfov_degrees < 180.0
}

/// The file's camera, looking at the point along its view as far away as the bounds' centre.
fn from_gltf(c: &GltfCamera, centre: DVec3) -> Camera {
    let distance = (centre - c.position).length().max(1e-6);
    Camera::pinhole(c.position, c.position + distance * c.forward, c.up, c.yfov_degrees)
}

/// A camera that sees the sphere around the bounds whole, from the front and a little above.
fn framing(centre: DVec3, radius: f64) -> Camera {
    let from = DVec3::new(0.35, 0.3, 1.0).normalize();
    let distance = 1.1 * radius / (0.5 * FRAMING_FOV).to_radians().sin();
    Camera::pinhole(centre + distance * from, centre, DVec3::Y, FRAMING_FOV)
}
