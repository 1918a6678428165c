//! `[[instances]]`: more placements of a named `[[meshes]]` or `[[gltf]]` entry, whose triangles are then stored once and each placement is a transform of them.

use super::mesh::{rigid_of, scale_of, Placement};
use super::schema::{RawInstances, RawMesh, RawScale, RawTransform, S};
use super::{Instance, Scene, SceneError, SharedMesh};
use crate::limits::{MAX_COORD, MAX_INSTANCES};
use glam::{DMat3, DVec3};
use std::collections::BTreeSet;
use std::ops::Range;

type Err<'a> = &'a dyn Fn(Range<usize>, String) -> SceneError;

/// The names `[[instances]]` refer to: errors for a name defined twice or never.
pub(super) fn shared_names(
    (meshes, gltf): (&[S<RawMesh>], &[S<RawMesh>]),
    instances: &[S<RawInstances>],
    err: Err,
) -> Result<BTreeSet<String>, SceneError> {
    let mut defined: BTreeSet<String> = BTreeSet::new();
    for (m, field) in entries(meshes, gltf) {
        let Some(name) = &m.get_ref().name else { continue };
        if name.get_ref().is_empty() {
            return Err(err(name.span(), format!("`{field}.name` must not be empty")));
        }
        if !defined.insert(name.get_ref().clone()) {
            return Err(err(name.span(), format!("`{field}.name`: another mesh is named `{}` already", name.get_ref())));
        }
    }
    let mut used = BTreeSet::new();
    for (i, inst) in instances.iter().enumerate() {
        let mesh = &inst.get_ref().mesh;
        if !defined.contains(mesh.get_ref()) {
            let known: Vec<&str> = defined.iter().map(String::as_str).collect();
            let hint = if known.is_empty() {
                " (no [[meshes]] or [[gltf]] entry has a `name`)".to_string()
            } else {
                format!(" (named meshes: {})", known.join(", "))
            };
            return Err(err(mesh.span(), format!("`instances[{i}].mesh`: no mesh is named `{}`{hint}", mesh.get_ref())));
        }
        used.insert(mesh.get_ref().clone());
    }
    Ok(used)
}

/// `[[meshes]]` then `[[gltf]]` entries with their field names.
fn entries<'a>(meshes: &'a [S<RawMesh>], gltf: &'a [S<RawMesh>]) -> impl Iterator<Item = (&'a S<RawMesh>, String)> {
    let m = meshes.iter().enumerate().map(|(i, m)| (m, format!("meshes[{i}]")));
    m.chain(gltf.iter().enumerate().map(|(i, m)| (m, format!("gltf[{i}]"))))
}

/// Moves the triangles the entry `raw` just placed (from `first` on) into a shared mesh where
/// an instance names it, and places it there too unless `place = false`; warns about
/// `place = false` on an entry nothing instances.
pub(super) fn share_placed(scene: &mut Scene, raw: &RawMesh, field: &str, first: usize, shared: &BTreeSet<String>) {
    let name = raw.name.as_ref().map(|n| n.get_ref().clone());
    let placed = raw.place.as_ref().is_none_or(|p| *p.get_ref());
    let Some(name) = name.filter(|n| shared.contains(n)) else {
        if !placed {
            scene.triangles.truncate(first);
            scene.warnings.push(format!("`{field}`: `place = false` and no [[instances]] name it: it is drawn nowhere"));
        }
        return;
    };
    let mesh_ix = store(scene, first, name, true);
    if placed {
        scene.instances.push(Instance { mesh_ix, linear: DMat3::IDENTITY, translate: DVec3::ZERO, material_ix: None });
    }
}

/// Moves the world's triangles from `first` on into a new shared mesh `name` (placed by that
/// name where `by_name`); its index.
pub(super) fn store(scene: &mut Scene, first: usize, name: String, by_name: bool) -> usize {
    let triangles = scene.triangles.split_off(first);
    scene.shared_meshes.push(SharedMesh { name, by_name, triangles });
    scene.shared_meshes.len() - 1
}

/// Every `[[instances]]` entry's placements into `scene.instances`, checked: the named mesh's
/// bounds placed must stay within ±MAX_COORD, and the scene within MAX_INSTANCES.
pub(super) fn add_instances(
    scene: &mut Scene,
    instances: &[S<RawInstances>],
    material_ix: &dyn Fn(&S<String>) -> Result<usize, SceneError>,
    err: Err,
) -> Result<(), SceneError> {
    for (i, inst) in instances.iter().enumerate() {
        let raw = inst.get_ref();
        let field = format!("instances[{i}]");
        let mesh_ix = scene.shared_meshes.iter().position(|m| m.by_name && &m.name == raw.mesh.get_ref()).unwrap_or(0);
        let material_ix = raw.material.as_ref().map(material_ix).transpose()?;
        let bounds = scene.shared_meshes[mesh_ix].bounds();
        let single = Placement { translate: &raw.translate, rotate: &raw.rotate, scale: &raw.scale };
        let placements: Vec<(Placement, String, Range<usize>)> = match &raw.transforms {
            Some(list) if raw.translate.is_some() || raw.rotate.is_some() || raw.scale.is_some() => {
                return Err(err(list.span(), format!("`{field}`: give `transforms` or translate/rotate/scale, not both")));
            }
            Some(list) => list
                .get_ref()
                .iter()
                .enumerate()
                .map(|(k, t)| (placement_of(t.get_ref()), format!("{field}.transforms[{k}]"), t.span()))
                .collect(),
            None => vec![(single, field.clone(), inst.span())],
        };
        for (placement, field, span) in placements {
            let scale = scale_of(&placement, &field, err)?;
            let (rotation, translate) = rigid_of(&placement, &field, err)?;
            let instance = Instance { mesh_ix, linear: rotation * DMat3::from_diagonal(scale), translate, material_ix };
            check_instance(scene, (&instance, bounds), &field, span, err)?;
            scene.instances.push(instance);
        }
    }
    Ok(())
}

/// Checks one more instance of a mesh already in `scene` bounded by `bounds` (None: empty): its
/// reach and the count.
pub(super) fn check_instance(
    scene: &Scene,
    (instance, bounds): (&Instance, Option<(DVec3, DVec3)>),
    field: &str,
    span: Range<usize>,
    err: Err,
) -> Result<(), SceneError> {
    if let Some(bounds) = bounds {
        check_placed(instance.bounds(bounds), &scene.shared_meshes[instance.mesh_ix].name, field, span.clone(), err)?;
    }
    if scene.instances.len() >= MAX_INSTANCES {
        return Err(err(span, format!("`{field}`: more than {MAX_INSTANCES} instances in one scene")));
    }
    Ok(())
}

fn placement_of(t: &RawTransform) -> Placement<'_> {
    Placement { translate: &t.translate, rotate: &t.rotate, scale: &t.scale }
}

/// Refuses an instance whose placed mesh (its bounds (lo, hi)) leaves ±MAX_COORD.
fn check_placed((lo, hi): (DVec3, DVec3), name: &str, field: &str, span: Range<usize>, err: Err) -> Result<(), SceneError> {
    if lo.is_finite() && hi.is_finite() && lo.abs().max(hi.abs()).max_element() <= MAX_COORD {
        return Ok(());
    }
    Err(err(span, format!("`{field}`: the placed mesh `{name}` reaches past ±{MAX_COORD:e}")))
}

/// Repeats among `[[meshes]]`: for each entry, the first entry of its group where two or more
/// place the same file with the same material and smoothing, unnamed, drawn, and each scaled
/// uniformly (so smoothed normals are the same computed before or after the placing). Such a
/// file is read and stored once and each entry is an instance of it.
pub(super) fn repeats(meshes: &[S<RawMesh>]) -> Vec<Option<usize>> {
    let key = |m: &RawMesh| {
        let uniform = match m.scale.as_ref().map(|s| s.get_ref()) {
            None | Some(RawScale::Uniform(_)) => true,
            Some(RawScale::PerAxis([x, y, z])) => x.abs() == y.abs() && y.abs() == z.abs(),
        };
        let placed = m.place.as_ref().is_none_or(|p| *p.get_ref());
        (m.name.is_none() && placed && uniform)
            .then(|| (m.file.get_ref().clone(), m.material.as_ref().map(|s| s.get_ref().clone()), m.smooth))
    };
    let keys: Vec<_> = meshes.iter().map(|m| key(m.get_ref())).collect();
    keys.iter()
        .map(|k| {
            let k = k.as_ref()?;
            let first = keys.iter().position(|o| o.as_ref() == Some(k))?;
            (keys.iter().filter(|o| o.as_ref() == Some(k)).count() >= 2).then_some(first)
        })
        .collect()
}

/// Entry `raw` (`field`) of a repeated file as an instance of its stored mesh `mesh_ix`: its
/// transform, checked, and its report line with the placed bounds.
pub(super) fn place_repeat(scene: &mut Scene, raw: &RawMesh, field: &str, mesh_ix: usize, err: Err) -> Result<(), SceneError> {
    let (linear, translate) = super::mesh::transform(raw, field, err)?;
    let instance = Instance { mesh_ix, linear, translate, material_ix: None };
    let bounds = scene.shared_meshes[mesh_ix].bounds();
    check_instance(scene, (&instance, bounds), field, raw.file.span(), err)?;
    let (lo, hi) = bounds.map_or((DVec3::ZERO, DVec3::ZERO), |b| instance.bounds(b));
    let n_triangles = scene.shared_meshes[mesh_ix].triangles.len();
    scene.meshes.push(super::MeshInfo { file: raw.file.get_ref().clone(), n_triangles, lo, hi });
    scene.instances.push(instance);
    Ok(())
}

/// Drops what places nothing: instances of a mesh without triangles (a glTF mesh of points and
/// lines, a mesh of degenerate faces), then every shared mesh no instance places
/// (`transforms = []`), renumbering the rest, so each stored mesh is walked through an instance.
pub(super) fn prune(scene: &mut Scene) {
    let meshes = &scene.shared_meshes;
    scene.instances.retain(|i| !meshes[i.mesh_ix].triangles.is_empty());
    let mut used = vec![false; scene.shared_meshes.len()];
    for i in &scene.instances {
        used[i.mesh_ix] = true;
    }
    let mut renumber = vec![0; used.len()];
    let mut next = 0;
    for (ix, u) in used.iter().enumerate() {
        renumber[ix] = next;
        next += usize::from(*u);
    }
    let mut keep = used.iter();
    scene.shared_meshes.retain(|_| *keep.next().unwrap_or(&false));
    for i in &mut scene.instances {
        i.mesh_ix = renumber[i.mesh_ix];
    }
}
