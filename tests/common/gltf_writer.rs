//! A small glTF 2.0 writer for the tests: accessors over one buffer, meshes, nodes and materials, saved as `.gltf` (the buffer a data URI) or `.glb`.
#![allow(dead_code)]

use base64::Engine as _;
use serde_json::{json, Map, Value};
use std::path::Path;

/// A document under construction: its JSON arrays by name, and the buffer's bytes.
#[derive(Default)]
pub struct Doc {
    pub arrays: Map<String, Value>,
    pub bin: Vec<u8>,
    /// Top-level keys beside the arrays (`scene`, `extensionsRequired`, ...).
    pub extra: Map<String, Value>,
}

impl Doc {
    /// Appends `value` to the array `name`; its index.
    pub fn push(&mut self, name: &str, value: Value) -> usize {
        let list = self.arrays.entry(name).or_insert_with(|| Value::Array(Vec::new()));
        let Value::Array(items) = list else { unreachable!() };
        items.push(value);
        items.len() - 1
    }

    /// A buffer view over `bytes` (4-byte aligned), its index.
    pub fn view(&mut self, bytes: &[u8]) -> usize {
        while self.bin.len() % 4 != 0 {
            self.bin.push(0);
        }
        let offset = self.bin.len();
        self.bin.extend_from_slice(bytes);
        self.push("bufferViews", json!({"buffer": 0, "byteOffset": offset, "byteLength": bytes.len()}))
    }

    /// A float accessor of `kind` ("VEC3", "VEC2", ...) over `data`.
    pub fn floats(&mut self, data: &[f32], kind: &str) -> usize {
        let width = match kind {
            "SCALAR" => 1,
            "VEC2" => 2,
            "VEC3" => 3,
            _ => 4,
        };
        let bytes: Vec<u8> = data.iter().flat_map(|f| f.to_le_bytes()).collect();
        let view = self.view(&bytes);
        let mut a = json!({"bufferView": view, "componentType": 5126, "count": data.len() / width, "type": kind});
        if kind == "VEC3" {
            let (lo, hi) = (0..3).fold(([f32::MAX; 3], [f32::MIN; 3]), |(mut lo, mut hi), k| {
                for c in data.chunks(3) {
                    lo[k] = lo[k].min(c[k]);
                    hi[k] = hi[k].max(c[k]);
                }
                (lo, hi)
            });
            a["min"] = json!(lo);
            a["max"] = json!(hi);
        }
        self.push("accessors", a)
    }

    /// An unsigned 32-bit index accessor.
    pub fn indices(&mut self, data: &[u32]) -> usize {
        let bytes: Vec<u8> = data.iter().flat_map(|i| i.to_le_bytes()).collect();
        let view = self.view(&bytes);
        self.push("accessors", json!({"bufferView": view, "componentType": 5125, "count": data.len(), "type": "SCALAR"}))
    }

    /// The document as JSON, its buffer `uri` (None: the GLB's binary chunk).
    pub fn json(&self, uri: Option<String>) -> Value {
        let mut root = Map::new();
        root.insert("asset".into(), json!({"version": "2.0"}));
        for (k, v) in self.arrays.iter().chain(&self.extra) {
            root.insert(k.clone(), v.clone());
        }
        let mut buffer = json!({"byteLength": self.bin.len()});
        if let Some(u) = uri {
            buffer["uri"] = json!(u);
        }
        if !self.bin.is_empty() {
            root.insert("buffers".into(), json!([buffer]));
        }
        Value::Object(root)
    }

    /// `.gltf` with the buffer inline as a data URI.
    pub fn write_gltf(&self, path: &Path) {
        let uri = format!("data:application/octet-stream;base64,{}", base64::engine::general_purpose::STANDARD.encode(&self.bin));
        std::fs::write(path, serde_json::to_vec(&self.json(Some(uri))).unwrap()).unwrap();
    }

    /// `.glb`: the JSON chunk and the binary chunk, each padded to 4 bytes.
    pub fn write_glb(&self, path: &Path) {
        let mut json = serde_json::to_vec(&self.json(None)).unwrap();
        while json.len() % 4 != 0 {
            json.push(b' ');
        }
        let mut bin = self.bin.clone();
        while bin.len() % 4 != 0 {
            bin.push(0);
        }
        let total = 12 + 8 + json.len() + if bin.is_empty() { 0 } else { 8 + bin.len() };
        let mut out = Vec::with_capacity(total);
        out.extend_from_slice(b"glTF");
        out.extend_from_slice(&2u32.to_le_bytes());
        out.extend_from_slice(&(total as u32).to_le_bytes());
        out.extend_from_slice(&(json.len() as u32).to_le_bytes());
        out.extend_from_slice(b"JSON");
        out.extend_from_slice(&json);
        if !bin.is_empty() {
            out.extend_from_slice(&(bin.len() as u32).to_le_bytes());
            out.extend_from_slice(b"BIN\0");
            out.extend_from_slice(&bin);
        }
        std::fs::write(path, out).unwrap();
    }
}

/// A mesh of one primitive with these accessors (None leaves an attribute out).
pub fn primitive(position: usize, indices: Option<usize>, uv: Option<usize>, material: Option<usize>, mode: u32) -> Value {
    let mut attributes = json!({"POSITION": position});
    if let Some(t) = uv {
        attributes["TEXCOORD_0"] = json!(t);
    }
    let mut p = json!({"attributes": attributes, "mode": mode});
    if let Some(i) = indices {
        p["indices"] = json!(i);
    }
    if let Some(m) = material {
        p["material"] = json!(m);
    }
    p
}
