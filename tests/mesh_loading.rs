//! Loading OBJ / glTF / GLB files written by the test itself, plus malformed files that
//! must produce errors naming the file rather than panics.

use base64::Engine as _;
use graspxr::geom::load::load_mesh;
use serde_json::{Value, json};
use std::path::{Path, PathBuf};

/// A fresh per-test directory under the system temp dir (no tempfile crate needed).
fn temp_dir(test: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!(
        "graspxr-mesh-loading-{}-{test}",
        std::process::id()
    ));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

fn write(dir: &Path, name: &str, bytes: impl AsRef<[u8]>) -> PathBuf {
    let path = dir.join(name);
    std::fs::write(&path, bytes).unwrap();
    path
}

/// Unit cube [0,1]³ as OBJ: 8 positions, 6 outward CCW quads, per-face UVs and normals
/// (so a per-corner index would split it at every edge), in two groups.
const CUBE_OBJ: &str = "\
v 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\nv 0 0 1\nv 1 0 1\nv 1 1 1\nv 0 1 1
vt 0 0\nvt 1 0\nvt 1 1\nvt 0 1
vn 0 0 -1\nvn 0 0 1\nvn 0 -1 0\nvn 0 1 0\nvn -1 0 0\nvn 1 0 0
g first
f 1/1/1 4/2/1 3/3/1 2/4/1
f 5/1/2 6/2/2 7/3/2 8/4/2
f 1/1/3 2/2/3 6/3/3 5/4/3
g second
f 4/1/4 8/2/4 7/3/4 3/4/4
f 1/1/5 5/2/5 8/3/5 4/4/5
f 2/1/6 3/2/6 7/3/6 6/4/6
";

/// The same cube as glTF data: 24 corners (4 per face, as exporters write them) and
/// 36 u16 indices. Returns (buffer bytes, position count).
fn cube_buffer() -> (Vec<u8>, usize) {
    let corners = [
        [0, 3, 2, 1],
        [4, 5, 6, 7],
        [0, 1, 5, 4],
        [3, 7, 6, 2],
        [0, 4, 7, 3],
        [1, 2, 6, 5],
    ];
    let p = |i: usize| [(i & 1) as f32, ((i >> 1) & 1) as f32, ((i >> 2) & 1) as f32];
    // OBJ numbering above → bit layout x|y<<1|z<<2.
    let obj_to_bits = [0usize, 1, 3, 2, 4, 5, 7, 6];
    let mut bytes = Vec::new();
    for face in corners {
        for c in face {
            for x in p(obj_to_bits[c]) {
                bytes.extend_from_slice(&x.to_le_bytes());
            }
        }
    }
    for f in 0..6u16 {
        for k in [0, 1, 2, 0, 2, 3] {
            bytes.extend_from_slice(&(f * 4 + k).to_le_bytes());
        }
    }
    (bytes, 24)
}

/// glTF JSON for [`cube_buffer`], with `uri` (None = GLB chunk) and one node transform.
fn cube_json(uri: Option<String>, node: Value) -> Value {
    let (bytes, n) = cube_buffer();
    let mut buffer = json!({ "byteLength": bytes.len() });
    if let Some(uri) = uri {
        buffer["uri"] = json!(uri);
    }
    let mut node = node;
    node["mesh"] = json!(0);
    json!({
        "asset": { "version": "2.0" },
        "scene": 0,
        "scenes": [{ "nodes": [0] }],
        "nodes": [node],
        "meshes": [{ "primitives": [{ "attributes": { "POSITION": 0 }, "indices": 1, "mode": 4 }] }],
        "buffers": [buffer],
        "bufferViews": [
            { "buffer": 0, "byteOffset": 0, "byteLength": n * 12 },
            { "buffer": 0, "byteOffset": n * 12, "byteLength": 72 }
        ],
        "accessors": [
            { "bufferView": 0, "componentType": 5126, "count": n, "type": "VEC3",
              "min": [0.0, 0.0, 0.0], "max": [1.0, 1.0, 1.0] },
            { "bufferView": 1, "componentType": 5123, "count": 36, "type": "SCALAR" }
        ]
    })
}

/// Packs a GLB by hand (header, JSON chunk padded with spaces, BIN chunk padded with 0).
fn glb(json: &Value, bin: &[u8]) -> Vec<u8> {
    let mut j = serde_json::to_vec(json).unwrap();
    while !j.len().is_multiple_of(4) {
        j.push(b' ');
    }
    let mut b = bin.to_vec();
    while !b.len().is_multiple_of(4) {
        b.push(0);
    }
    let total = 12 + 8 + j.len() + 8 + b.len();
    let mut out = Vec::with_capacity(total);
    out.extend_from_slice(b"glTF");
    out.extend_from_slice(&2u32.to_le_bytes());
    out.extend_from_slice(&(total as u32).to_le_bytes());
    out.extend_from_slice(&(j.len() as u32).to_le_bytes());
    out.extend_from_slice(b"JSON");
    out.extend_from_slice(&j);
    out.extend_from_slice(&(b.len() as u32).to_le_bytes());
    out.extend_from_slice(b"BIN\0");
    out.extend_from_slice(&b);
    out
}

fn assert_unit_cube(path: &Path, scale: f64, offset: [f64; 3]) {
    let m = load_mesh(path).unwrap_or_else(|e| panic!("{e}"));
    assert_eq!(m.vertices.len(), 8, "exact duplicates are welded");
    assert_eq!(m.triangles.len(), 12);
    assert!(
        m.is_closed(),
        "{}: {} boundary edges",
        m.source_name,
        m.boundary_edges
    );
    assert!(
        (m.signed_volume() - scale.powi(3)).abs() < 1e-9,
        "{}",
        m.signed_volume()
    );
    let (lo, hi) = m.bounds();
    for k in 0..3 {
        assert!(
            (lo[k] - offset[k]).abs() < 1e-6 && (hi[k] - offset[k] - scale).abs() < 1e-6,
            "{lo} {hi}"
        );
    }
    assert!(
        m.source_name
            .ends_with(path.file_name().unwrap().to_str().unwrap())
    );
}

#[test]
fn obj_cube_with_seams_and_groups_loads_closed() {
    let dir = temp_dir("obj");
    assert_unit_cube(&write(&dir, "cube.OBJ", CUBE_OBJ), 1.0, [0.0; 3]);
}

#[test]
fn glb_cube_applies_node_transform() {
    let dir = temp_dir("glb");
    let (bin, _) = cube_buffer();
    let node = json!({ "translation": [1.0, 2.0, 3.0], "scale": [0.5, 0.5, 0.5] });
    let path = write(&dir, "cube.glb", glb(&cube_json(None, node), &bin));
    assert_unit_cube(&path, 0.5, [1.0, 2.0, 3.0]);
}

#[test]
fn glb_mirroring_transform_keeps_outward_winding() {
    let dir = temp_dir("mirror");
    let (bin, _) = cube_buffer();
    let node =
        json!({ "matrix": [-1.0,0.0,0.0,0.0, 0.0,1.0,0.0,0.0, 0.0,0.0,1.0,0.0, 0.0,0.0,0.0,1.0] });
    let path = write(&dir, "mirror.glb", glb(&cube_json(None, node), &bin));
    assert_unit_cube(&path, 1.0, [-1.0, 0.0, 0.0]);
}

#[test]
fn gltf_with_data_uri_and_with_external_bin() {
    let dir = temp_dir("gltf");
    let (bin, _) = cube_buffer();
    let uri = format!(
        "data:application/octet-stream;base64,{}",
        base64::engine::general_purpose::STANDARD.encode(&bin)
    );
    let embedded = serde_json::to_vec(&cube_json(Some(uri), json!({}))).unwrap();
    assert_unit_cube(&write(&dir, "embedded.gltf", embedded), 1.0, [0.0; 3]);

    write(&dir, "cube data.bin", &bin);
    let external =
        serde_json::to_vec(&cube_json(Some("cube%20data.bin".into()), json!({}))).unwrap();
    assert_unit_cube(&write(&dir, "external.gltf", external), 1.0, [0.0; 3]);
}

#[test]
fn gltf_children_inherit_parent_transform_and_non_indexed_primitives_load() {
    let dir = temp_dir("tree");
    let tri: Vec<u8> = [[0f32, 0.0, 0.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0]]
        .iter()
        .flatten()
        .flat_map(|x| x.to_le_bytes())
        .collect();
    let doc = json!({
        "asset": { "version": "2.0" },
        "scenes": [{ "nodes": [0] }],
        "nodes": [{ "translation": [0.0, 0.0, 5.0], "children": [1] }, { "translation": [2.0, 0.0, 0.0], "mesh": 0 }],
        "meshes": [{ "primitives": [{ "attributes": { "POSITION": 0 } }] }],
        "buffers": [{ "byteLength": 36 }],
        "bufferViews": [{ "buffer": 0, "byteLength": 36 }],
        "accessors": [{ "bufferView": 0, "componentType": 5126, "count": 3, "type": "VEC3",
                        "min": [0.0, 0.0, 0.0], "max": [1.0, 1.0, 0.0] }]
    });
    let m = load_mesh(&write(&dir, "tri.glb", glb(&doc, &tri))).unwrap();
    assert_eq!(
        (m.vertices.len(), m.triangles.len(), m.boundary_edges),
        (3, 1, 3)
    );
    assert_eq!(m.vertices[1], glam::DVec3::new(3.0, 0.0, 5.0));
}

/// Loads `bytes` as `name` and checks the error names the file and contains `want`.
fn assert_refused(dir: &Path, name: &str, bytes: impl AsRef<[u8]>, want: &str) {
    let path = write(dir, name, bytes);
    let err = load_mesh(&path).expect_err(name).to_string();
    println!("{err}");
    assert!(err.contains(name), "error does not name {name}: {err}");
    assert!(
        err.to_lowercase().contains(&want.to_lowercase()),
        "{name}: expected {want:?} in {err}"
    );
    assert!(!err.contains('\n'), "one-line message expected: {err}");
}

#[test]
fn malformed_files_give_errors_naming_the_file() {
    let dir = temp_dir("bad");
    let (bin, _) = cube_buffer();
    let good = glb(&cube_json(None, json!({})), &bin);
    assert_refused(&dir, "truncated.glb", &good[..good.len() / 2], "truncated");
    assert_refused(&dir, "tiny.glb", b"glTF", "glTF 2.0");
    let mut short_len = good.clone();
    short_len[8..12].copy_from_slice(&4u32.to_le_bytes());
    assert_refused(&dir, "short_length.glb", &short_len, "truncated");
    assert_refused(&dir, "garbage.glb", [0x13u8; 64], "glTF 2.0");
    assert_refused(&dir, "garbage.gltf", "{ not json", "glTF 2.0");

    assert_refused(
        &dir,
        "nan.obj",
        "v 0 0 0\nv 1 0 0\nv nan 1 0\nf 1 2 3\n",
        "not finite",
    );
    assert_refused(
        &dir,
        "range.obj",
        "v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 9\n",
        "out of bounds",
    );
    assert_refused(&dir, "empty.obj", "", "no triangles");
    assert_refused(
        &dir,
        "points.obj",
        "v 0 0 0\nv 1 0 0\np 1 2\n",
        "no triangles",
    );
    assert_refused(
        &dir,
        "flat.obj",
        "v 0 0 0\nv 1 0 0\nv 2 0 0\nf 1 2 3\n",
        "degenerate",
    );
    assert_refused(&dir, "mesh.stl", "solid x", "unsupported file type");
    assert_refused(&dir, "noextension", "v 0 0 0", "unsupported file type");

    // glTF-specific corruption.
    let mut doc = cube_json(None, json!({}));
    doc["meshes"][0]["primitives"][0]["mode"] = json!(0);
    assert_refused(&dir, "points.glb", glb(&doc, &bin), "triangle lists");
    let mut doc = cube_json(None, json!({}));
    doc["accessors"][0]["count"] = json!(1000);
    assert_refused(&dir, "overrun.glb", glb(&doc, &bin), "past the end");
    let mut doc = cube_json(None, json!({}));
    doc["buffers"][0]["byteLength"] = json!(4096);
    assert_refused(&dir, "short_bin.glb", glb(&doc, &bin), "truncated");
    let mut bad_index = bin.clone();
    bad_index[24 * 12..24 * 12 + 2].copy_from_slice(&500u16.to_le_bytes());
    assert_refused(
        &dir,
        "index.glb",
        glb(&cube_json(None, json!({})), &bad_index),
        "vertex 500",
    );
    let missing_bin =
        serde_json::to_vec(&cube_json(Some("nowhere.bin".into()), json!({}))).unwrap();
    assert_refused(&dir, "missing_bin.gltf", missing_bin, "nowhere.bin");
    let mut doc = cube_json(None, json!({}));
    doc["accessors"][0]["componentType"] = json!(5123);
    assert_refused(&dir, "u16_positions.glb", glb(&doc, &bin), "POSITION");
    let doc = json!({ "asset": { "version": "2.0" }, "scenes": [{ "nodes": [] }], "scene": 0 });
    assert_refused(&dir, "empty_scene.glb", glb(&doc, &[]), "no triangles");
}

#[test]
fn missing_files_give_errors_naming_the_file() {
    let dir = temp_dir("missing");
    for name in ["absent.obj", "absent.glb", "absent.gltf"] {
        let err = load_mesh(&dir.join(name)).unwrap_err().to_string();
        assert!(err.contains(name), "{err}");
    }
}

#[test]
fn shared_assets_load_when_present() {
    let root = Path::new("/work/shared/assets/objects");
    if !root.is_dir() {
        println!(
            "SKIP shared_assets_load_when_present: {} is absent (only on the project's machines)",
            root.display()
        );
        return;
    }
    for (file, tris) in [
        ("chess/classic_pawn.glb", 636usize),
        ("pybullet_cube/cube.obj", 12),
    ] {
        let m = load_mesh(&root.join(file)).unwrap_or_else(|e| panic!("{e}"));
        println!(
            "{file}: {} vertices, {} triangles, {} boundary edges, volume {}",
            m.vertices.len(),
            m.triangles.len(),
            m.boundary_edges,
            m.signed_volume()
        );
        assert_eq!(m.triangles.len(), tris, "{file}");
        assert!(m.signed_volume() > 0.0, "{file}");
    }
    let cube = load_mesh(&root.join("pybullet_cube/cube.obj")).unwrap();
    assert!(cube.is_closed());
    assert!((cube.signed_volume() - 1.0).abs() < 1e-9);
}

/// A scanned object's handful of slivers (issue 9: a YCB model was refused for 6 zero-area
/// triangles out of 16k) is dropped on load, leaving the closed surface it was; a file that
/// is nothing but slivers is still refused, and so is strict loading.
#[test]
fn degenerate_triangles_are_dropped_and_the_surface_kept() {
    let dir = temp_dir("slivers");
    // The cube plus a repeated-vertex triangle, a collinear one (on an edge) and a
    // zero-area one whose corners are all distinct corners of one face diagonal.
    let slivers =
        format!("{CUBE_OBJ}f 1 1 2\nf 1 2 2\nv 0.5 0 0\nf 1 9 2\nf 2 2 3\nf 7 7 7\nf 3 4 4\n");
    let path = write(&dir, "scanned.obj", slivers);
    let (mesh, dropped) = graspxr::geom::load::load_mesh_with(&path, true).unwrap();
    assert_eq!(dropped, 6);
    assert_eq!(
        mesh.triangles.len(),
        12,
        "the cube's own 12 triangles remain"
    );
    assert!(
        mesh.is_closed(),
        "dropping slivers leaves the surface closed"
    );
    let plain = load_mesh(&path).unwrap_or_else(|e| panic!("{e}"));
    assert_eq!(plain.triangles.len(), 12);
    let strict = graspxr::geom::load::load_mesh_with(&path, false)
        .unwrap_err()
        .to_string();
    assert!(
        strict.contains("scanned.obj") && strict.contains("6 of 18 triangles are degenerate"),
        "{strict}"
    );
}

/// The YCB scans (../shared/assets) load although some carry zero-area slivers; what is
/// dropped is a tiny share of the surface's triangles.
#[test]
fn ycb_scans_load_with_their_slivers_dropped() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("../shared/assets/objects");
    if !root.is_dir() {
        println!(
            "SKIP ycb_scans_load_with_their_slivers_dropped: {} is absent",
            root.display()
        );
        return;
    }
    let mut total_dropped = 0;
    for name in [
        "ycb_006_mustard_bottle",
        "ycb_025_mug",
        "ycb_036_wood_block",
        "ycb_048_hammer",
    ] {
        let path = root.join(name).join("textured.obj");
        let (m, dropped) =
            graspxr::geom::load::load_mesh_with(&path, true).unwrap_or_else(|e| panic!("{e}"));
        println!(
            "{name}: {} triangles kept, {dropped} dropped",
            m.triangles.len()
        );
        assert!(m.triangles.len() > 1000, "{name}");
        assert!(
            dropped * 1000 < m.triangles.len(),
            "{name}: {dropped} dropped"
        );
        total_dropped += dropped;
    }
    println!("{total_dropped} slivers dropped in all");
}
