//! Wavefront OBJ and MTL, read by hand so every problem names its file and line: v, vt, vn, f
//! (any polygon size, fan-triangulated; negative indices), o/g/s (ignored), mtllib, usemtl; the
//! statements of the format gpurt does not model (free-form geometry, lines, points, ...) are
//! skipped with one warning per kind.

use glam::{DVec2, DVec3};
use std::path::{Path, PathBuf};

/// A word of the file for a message: backquoted, control characters escaped, at most 32
/// characters (`mtllib /proc/self/environ` printed the environment in its error).
pub(crate) fn quote(word: &str) -> String {
    let head: String = word.chars().take(32).collect();
    let more = if word.chars().nth(32).is_some() { "…" } else { "" };
    format!("`{}{more}`", crate::console::escaped(&head))
}

/// A parsed OBJ file: vertex attributes and triangles referencing them.
#[derive(Debug, Clone, Default)]
pub struct ObjMesh {
    pub positions: Vec<DVec3>,
    /// The line of each `v`, for errors about a vertex.
    pub position_lines: Vec<u32>,
    pub uvs: Vec<DVec2>,
    pub normals: Vec<DVec3>,
    pub triangles: Vec<ObjTriangle>,
    /// Materials from the `mtllib` files, in the order first named by `usemtl`.
    pub materials: Vec<MtlMaterial>,
    /// The MTL files it named that exist (for watchers).
    pub mtl_files: Vec<PathBuf>,
    /// What was skipped or substituted, each naming the file and line.
    pub warnings: Vec<String>,
}

/// OBJ statements of the format gpurt has no counterpart for: skipped with a warning.
const UNMODELLED: &[&str] = &[
    "vp",
    "l",
    "p",
    "cstype",
    "deg",
    "bmat",
    "step",
    "curv",
    "curv2",
    "surf",
    "parm",
    "trim",
    "hole",
    "scrv",
    "sp",
    "end",
    "con",
    "mg",
    "bevel",
    "c_interp",
    "d_interp",
    "lod",
    "usemap",
    "maplib",
    "shadow_obj",
    "trace_obj",
    "ctech",
    "stech",
    "call",
    "csh",
    "res",
];

/// Indices into an [`ObjMesh`]'s attribute lists (uv and normal are optional per corner).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ObjTriangle {
    pub position: [usize; 3],
    pub uv: [Option<usize>; 3],
    pub normal: [Option<usize>; 3],
    /// Index into `materials`, from the last `usemtl`.
    pub material: Option<usize>,
}

/// An MTL material, as much of it as gpurt's model uses.
#[derive(Debug, Clone, PartialEq)]
pub struct MtlMaterial {
    pub name: String,
    pub kd: DVec3,
    pub ks: DVec3,
    pub ns: f64,
    /// Dissolve: 1 opaque (from `d`, or 1 − `Tr`).
    pub dissolve: f64,
    pub ni: f64,
    pub illum: u32,
    /// `map_Kd`, relative to the MTL file's folder.
    pub map_kd: Option<PathBuf>,
}

impl Default for MtlMaterial {
    fn default() -> Self {
        MtlMaterial {
            name: String::new(),
            kd: DVec3::splat(0.8),
            ks: DVec3::ZERO,
            ns: 32.0,
            dissolve: 1.0,
            ni: 1.5,
            illum: 2,
            map_kd: None,
        }
    }
}

/// A problem in an OBJ or MTL file; `line` is 0 when the whole file is at fault.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct ObjError {
    pub file: String,
    pub line: u32,
    pub message: String,
}

impl std::fmt::Display for ObjError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        if self.line == 0 {
            write!(f, "{}: {}", self.file, self.message)
        } else {
            write!(f, "{}:{}: {}", self.file, self.line, self.message)
        }
    }
}

fn numbers<const N: usize>(words: &[&str], err: &dyn Fn(String) -> ObjError, what: &str) -> Result<[f64; N], ObjError> {
    if words.len() < N {
        return Err(err(format!("`{what}` needs {N} numbers, got {}", words.len())));
    }
    let mut out = [0.0; N];
    for (o, w) in out.iter_mut().zip(words) {
        *o = w
            .parse::<f64>()
            .ok()
            .filter(|v| v.is_finite())
            .ok_or_else(|| err(format!("malformed number {} in `{what}`", quote(w))))?;
    }
    Ok(out)
}

/// Resolves a 1-based (or negative, relative) OBJ index against a list of `len` entries.
fn resolve(word: &str, len: usize, kind: &str, err: &dyn Fn(String) -> ObjError) -> Result<usize, ObjError> {
    let i: i64 = word.parse().map_err(|_| err(format!("bad {kind} index {}", quote(word))))?;
    let ix = if i > 0 { i - 1 } else { len as i64 + i };
    if i == 0 || ix < 0 || ix >= len as i64 {
        return Err(err(format!("{kind} index {i} out of range (the file has {len} so far)")));
    }
    Ok(ix as usize)
}

/// A file's text, its name as errors show it and its folder.
fn read_source(path: &Path, cap: u64) -> Result<(String, String, PathBuf), ObjError> {
    let shown = crate::console::shown(path);
    let text =
        crate::limits::read_text(path, cap).map_err(|e| ObjError { file: shown.clone(), line: 0, message: e.to_string() })?;
    // A UTF-8 byte-order mark, as some Windows tools write.
    let text = text.strip_prefix('\u{feff}').map(str::to_string).unwrap_or(text);
    Ok((text, shown, path.parent().map(Path::to_path_buf).unwrap_or_default()))
}

/// The statements of an OBJ or MTL text: (1-based line, keyword, arguments), comments and blank
/// lines skipped.
fn statements(text: &str) -> impl Iterator<Item = (u32, &str, Vec<&str>)> {
    text.lines().enumerate().filter_map(|(i, raw)| {
        let mut words = raw.split('#').next().unwrap_or("").split_whitespace();
        let tag = words.next()?;
        Some((i as u32 + 1, tag, words.collect()))
    })
}

/// Reads an OBJ file and the MTL files it names (a missing MTL is an error only if a `usemtl`
/// refers to a material that no MTL defines).
pub fn load_obj(path: &Path) -> Result<ObjMesh, ObjError> {
    let (text, shown, dir) = read_source(path, crate::limits::MAX_MESH_BYTES)?;
    let mut mesh = ObjMesh::default();
    let mut libs = Libraries::default();
    let mut current: Option<usize> = None;
    // Per skipped statement kind: its first line and how many there were.
    let mut skipped: Vec<(&str, u32, usize)> = Vec::new();
    for (line_no, tag, rest) in statements(&text) {
        let err = |message: String| ObjError { file: shown.clone(), line: line_no, message };
        match tag {
            "v" => {
                mesh.positions.push(DVec3::from_array(numbers::<3>(&rest, &err, "v")?));
                mesh.position_lines.push(line_no);
            }
            "vt" => {
                let uv = numbers::<1>(&rest, &err, "vt")?;
                let v = if rest.len() > 1 { numbers::<2>(&rest, &err, "vt")?[1] } else { 0.0 };
                mesh.uvs.push(DVec2::new(uv[0], v));
            }
            "vn" => mesh.normals.push(DVec3::from_array(numbers::<3>(&rest, &err, "vn")?)),
            "f" => face(&mut mesh, &rest, current, &err)?,
            "mtllib" => libs.read(&mut mesh, &rest, &dir, &err)?,
            "usemtl" => current = libs.select(&mut mesh, rest.join(" "), (&shown, line_no), &err)?,
            "o" | "g" | "s" => {}
            other => match UNMODELLED.iter().find(|k| **k == other) {
                Some(&kind) => match skipped.iter_mut().find(|s| s.0 == kind) {
                    Some(s) => s.2 += 1,
                    None => skipped.push((kind, line_no, 1)),
                },
                None => return Err(err(format!("unknown statement {}", quote(other)))),
            },
        }
    }
    for (kind, line, count) in skipped {
        mesh.warnings.push(format!("{shown}:{line}: `{kind}` statements are not modelled by gpurt: skipped {count}"));
    }
    if mesh.triangles.is_empty() {
        return Err(ObjError { file: shown, line: 0, message: "no faces".into() });
    }
    Ok(mesh)
}

/// An `f` statement: its corners (`v`, `v/vt`, `v//vn`, `v/vt/vn`, negative indices counting
/// back) fan-triangulated with the current material.
fn face(mesh: &mut ObjMesh, rest: &[&str], material: Option<usize>, err: &dyn Fn(String) -> ObjError) -> Result<(), ObjError> {
    if rest.len() < 3 {
        return Err(err(format!("a face needs at least 3 corners, got {}", rest.len())));
    }
    let mut corners = Vec::with_capacity(rest.len());
    for w in rest {
        let mut parts = w.split('/');
        let p = resolve(parts.next().unwrap_or(""), mesh.positions.len(), "vertex", err)?;
        let t = match parts.next() {
            Some("") | None => None,
            Some(s) => Some(resolve(s, mesh.uvs.len(), "texture coordinate", err)?),
        };
        let n = match parts.next() {
            Some("") | None => None,
            Some(s) => Some(resolve(s, mesh.normals.len(), "normal", err)?),
        };
        if parts.next().is_some() {
            return Err(err(format!("malformed face corner {}", quote(w))));
        }
        corners.push((p, t, n));
    }
    for k in 1..corners.len() - 1 {
        let c = [corners[0], corners[k], corners[k + 1]];
        mesh.triangles.push(ObjTriangle { position: c.map(|c| c.0), uv: c.map(|c| c.1), normal: c.map(|c| c.2), material });
    }
    Ok(())
}

/// The MTL libraries an OBJ has named so far, and what `usemtl` has made of them.
#[derive(Default)]
struct Libraries {
    library: Vec<MtlMaterial>,
    /// Name → index, so `usemtl` is a lookup, not a scan (100,000 materials took 50 s): the
    /// first library entry of a name wins, as a scan found it.
    library_ix: std::collections::HashMap<String, usize>,
    /// Name → index in the mesh's materials, for those used so far.
    used_ix: std::collections::HashMap<String, usize>,
    missing: Vec<String>,
    /// Undefined materials already warned of.
    defaulted: std::collections::HashSet<String>,
}

impl Libraries {
    /// An `mtllib` statement. Only a library that does not exist is tolerated; one that exists
    /// but is no regular file (a FIFO, /dev/zero), too large or malformed is an error.
    fn read(&mut self, mesh: &mut ObjMesh, names: &[&str], dir: &Path, err: &dyn Fn(String) -> ObjError) -> Result<(), ObjError> {
        for name in names {
            let lib = dir.join(name);
            if !lib.exists() {
                self.missing.push(format!("{} does not exist", crate::console::shown(&lib)));
                continue;
            }
            let mats = load_mtl(&lib).map_err(|e| if e.line == 0 { err(format!("mtllib: {e}")) } else { e })?;
            for m in mats {
                self.library_ix.entry(m.name.clone()).or_insert(self.library.len());
                self.library.push(m);
            }
            mesh.mtl_files.push(lib);
        }
        Ok(())
    }

    /// A `usemtl` statement: the material's index in the mesh (copied from its library at its
    /// first use), or None, with one warning per name, where its library is missing or none is
    /// named; a name no library that was read defines is an error.
    fn select(
        &mut self,
        mesh: &mut ObjMesh,
        name: String,
        (shown, line_no): (&str, u32),
        err: &dyn Fn(String) -> ObjError,
    ) -> Result<Option<usize>, ObjError> {
        if let Some(&ix) = self.used_ix.get(&name) {
            return Ok(Some(ix));
        }
        if let Some(m) = self.library_ix.get(&name).map(|&i| &self.library[i]) {
            mesh.materials.push(m.clone());
            self.used_ix.insert(name, mesh.materials.len() - 1);
            return Ok(Some(mesh.materials.len() - 1));
        }
        if self.missing.is_empty() && !self.library.is_empty() {
            return Err(err(format!("unknown material {} (not in the mtllib files)", quote(&name))));
        }
        if !self.defaulted.contains(&name) {
            let why = if self.missing.is_empty() {
                "no mtllib names a material library".to_string()
            } else {
                format!("its mtllib could not be read: {}", self.missing.join("; "))
            };
            mesh.warnings
                .push(format!("{shown}:{line_no}: material `{name}` is not defined ({why}); its faces use the default material"));
            self.defaulted.insert(name);
        }
        Ok(None)
    }
}

/// Reads an MTL file.
pub fn load_mtl(path: &Path) -> Result<Vec<MtlMaterial>, ObjError> {
    let (text, shown, dir) = read_source(path, crate::limits::MAX_MTL_BYTES)?;
    let mut mats: Vec<MtlMaterial> = Vec::new();
    for (line_no, tag, rest) in statements(&text) {
        let err = |message: String| ObjError { file: shown.clone(), line: line_no, message };
        if tag == "newmtl" {
            mats.push(MtlMaterial { name: rest.join(" "), ..MtlMaterial::default() });
            continue;
        }
        let Some(m) = mats.last_mut() else {
            return Err(err(format!("{} before any `newmtl`", quote(tag))));
        };
        match tag {
            "Kd" => m.kd = DVec3::from_array(numbers::<3>(&rest, &err, "Kd")?),
            "Ks" => m.ks = DVec3::from_array(numbers::<3>(&rest, &err, "Ks")?),
            "Ns" => m.ns = numbers::<1>(&rest, &err, "Ns")?[0],
            "d" => m.dissolve = numbers::<1>(&rest, &err, "d")?[0],
            "Tr" => m.dissolve = 1.0 - numbers::<1>(&rest, &err, "Tr")?[0],
            "Ni" => m.ni = numbers::<1>(&rest, &err, "Ni")?[0],
            "illum" => m.illum = numbers::<1>(&rest, &err, "illum")?[0] as u32,
            "map_Kd" => match rest.last() {
                Some(f) => m.map_kd = Some(dir.join(f)),
                None => return Err(err("`map_Kd` needs a file".into())),
            },
            // Other MTL statements have no counterpart in gpurt's model.
            _ => {}
        }
    }
    Ok(mats)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn quoted_words_are_short_and_escaped() {
        assert_eq!(quote("usemtl"), "`usemtl`");
        let env = format!("PATH=/bin\0HOME=/root\0{}", "X=1\0".repeat(20));
        let q = quote(&env);
        assert!(q.contains("\\0") && q.ends_with("…`") && !q.contains('\0'), "{q}");
        assert!(q.chars().count() < 80, "{q}");
    }

    fn write(dir: &Path, name: &str, text: &str) -> PathBuf {
        let p = dir.join(name);
        std::fs::write(&p, text).unwrap();
        p
    }

    #[test]
    fn quads_negative_indices_and_materials() {
        let dir = tempfile::tempdir().unwrap();
        write(dir.path(), "m.mtl", "newmtl red\nKd 1 0 0\nNs 10\nnewmtl glass\nd 0.2\nNi 1.4\n");
        let p = write(
            dir.path(),
            "q.obj",
            "mtllib m.mtl\nv 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\nvt 0 0\nvn 0 0 1\nusemtl red\nf 1/1/1 2/1/1 3/1/1 4/1/1\nusemtl glass\nf -4 -3 -2\n",
        );
        let m = load_obj(&p).unwrap();
        assert_eq!(m.triangles.len(), 3);
        assert_eq!(m.triangles[1].position, [0, 2, 3]);
        assert_eq!(m.triangles[2].position, [0, 1, 2]);
        assert_eq!(m.triangles[0].uv, [Some(0); 3]);
        assert_eq!(m.materials[0].kd, DVec3::X);
        assert_eq!(m.materials[1].dissolve, 0.2);
        assert_eq!(m.triangles[2].material, Some(1));
    }

    #[test]
    fn errors_name_file_and_line() {
        let dir = tempfile::tempdir().unwrap();
        let cases = [
            ("v 0 0 0\nv 1 0 x\n", 2, "malformed number `x`"),
            ("v 0 0 0\nv 1 0 0\nf 1 2 3\n", 3, "vertex index 3 out of range"),
            ("v 0 0 0\nf 1 2\n", 2, "at least 3 corners"),
            ("v 0 0 0\nv 1 0 0\nv 1 1 0\nf 1 2 a\n", 4, "bad vertex index `a`"),
            ("v 0 0 0\nv 1 0 0\nv 1 1 0\nf 1/5 2 3\n", 4, "texture coordinate index 5 out of range"),
            ("bogus 1\n", 1, "unknown statement `bogus`"),
        ];
        for (text, line, needle) in cases {
            let p = write(dir.path(), "bad.obj", text);
            let e = load_obj(&p).unwrap_err();
            assert_eq!(e.line, line, "{e}");
            assert!(e.message.contains(needle) && e.to_string().starts_with(&format!("{}:{line}:", p.display())), "{e}");
        }
        assert!(load_obj(&dir.path().join("none.obj")).unwrap_err().message.contains("cannot read"));
        write(dir.path(), "m.mtl", "newmtl a\nKd 1 1\n");
        let p = write(dir.path(), "u.obj", "mtllib m.mtl\nv 0 0 0\n");
        let e = load_obj(&p).unwrap_err();
        assert!(e.file.ends_with("m.mtl") && e.line == 2, "{e}");
        write(dir.path(), "ok.mtl", "newmtl a\n");
        let p = write(dir.path(), "u2.obj", "mtllib ok.mtl\nv 0 0 0\nv 1 0 0\nv 0 1 0\nusemtl b\nf 1 2 3\n");
        let e = load_obj(&p).unwrap_err();
        assert!(e.line == 5 && e.message.contains("unknown material `b`"), "{e}");
        // A missing mtllib is tolerated (real-world files name .mtl files they do not ship), with a
        // warning naming the line, the material and the missing file.
        let p = write(dir.path(), "m2.obj", "mtllib gone.mtl\nv 0 0 0\nv 1 0 0\nv 0 1 0\nusemtl x\nf 1 2 3\nusemtl x\n");
        let m = load_obj(&p).unwrap();
        assert_eq!(m.triangles[0].material, None);
        assert_eq!(m.warnings.len(), 1, "{:?}", m.warnings);
        let w = &m.warnings[0];
        assert!(w.starts_with(&format!("{}:5:", p.display())) && w.contains("`x`") && w.contains("gone.mtl"), "{w}");
    }

    #[test]
    fn real_world_files_byte_order_marks_and_unmodelled_statements() {
        let dir = tempfile::tempdir().unwrap();
        let text = "\u{feff}# exported\nv 0 0 0\nv 1 0 0\nv 0 1 0\nvp 0.5 0.5\nl 1 2\nf 1 2 3\nl 2 3\ncstype bspline\np 1\n";
        let p = write(dir.path(), "bom.obj", text);
        let m = load_obj(&p).unwrap();
        assert_eq!(m.triangles.len(), 1);
        let shown = p.display().to_string();
        assert_eq!(
            m.warnings,
            [
                format!("{shown}:5: `vp` statements are not modelled by gpurt: skipped 1"),
                format!("{shown}:6: `l` statements are not modelled by gpurt: skipped 2"),
                format!("{shown}:9: `cstype` statements are not modelled by gpurt: skipped 1"),
                format!("{shown}:10: `p` statements are not modelled by gpurt: skipped 1"),
            ]
        );
        let mtl = write(dir.path(), "bom.mtl", "\u{feff}newmtl a\nKd 1 0 0\n");
        assert_eq!(load_mtl(&mtl).unwrap()[0].kd, DVec3::X);
    }
}
