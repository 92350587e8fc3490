//! Reads triangle meshes from OBJ and glTF 2.0 (`.gltf` / `.glb`) files.
//!
//! Files come from users, so nothing here trusts them: every failure is a
//! [`MeshError::Load`] naming the file and the fix, and sizes and offsets in glTF are
//! checked before the `gltf` crate's reader slices buffers (its debug assertions and
//! subtractions would otherwise panic on hostile files).
//!
//! Positions that are bit-identical are welded into one vertex. Exporters split vertices
//! wherever UVs or normals change and glTF stores each primitive separately, which would
//! make a closed object look open to the proxies; exact welding restores the topology the
//! artist modelled without moving any point.

use super::{MeshError, TriMesh};
use glam::{DMat4, DVec3};
use std::collections::HashMap;
use std::path::Path;

/// Loads a mesh, choosing the format from the extension (case-insensitive), welds exact
/// duplicate positions, drops zero-area / repeated-vertex triangles with a one-line warning
/// and validates the result with [`TriMesh::new`]. Units are whatever the file uses (glTF is
/// metres by specification); callers rescale with [`TriMesh::fit_to_size`] if needed.
///
/// Slivers are dropped rather than refused because scanned objects (the YCB set the grasping
/// community shares) carry a handful of them among thousands of triangles: they have no area,
/// so removing them changes neither the surface the proxies touch nor its inside/outside.
/// What does change the geometry's meaning (non-finite vertices, indices out of range, no
/// triangles at all, or only degenerate ones) is still refused.
pub fn load_mesh(path: &Path) -> Result<TriMesh, MeshError> {
    load_mesh_with(path, true).map(|(mesh, _)| mesh)
}

/// Like [`load_mesh`], returning how many degenerate triangles were dropped; with
/// `drop_degenerate = false` any degenerate triangle refuses the file (for checking that a
/// generated or cleaned asset has none).
pub fn load_mesh_with(path: &Path, drop_degenerate: bool) -> Result<(TriMesh, usize), MeshError> {
    let ext = path
        .extension()
        .and_then(|e| e.to_str())
        .map(str::to_ascii_lowercase);
    let (vertices, triangles) = match ext.as_deref() {
        Some("obj") => read_obj(path)?,
        Some("gltf" | "glb") => read_gltf(path)?,
        _ => {
            return Err(load_error(
                path,
                "unsupported file type; convert the mesh to .obj, .gltf or .glb",
            ));
        }
    };
    if triangles.is_empty() {
        return Err(load_error(
            path,
            "the file contains no triangles; export the object's mesh (not only points, lines or an empty scene)",
        ));
    }
    let (vertices, triangles) = weld_exact(vertices, triangles);
    let name = path.display().to_string();
    let (triangles, dropped) = if drop_degenerate {
        drop_slivers(&vertices, triangles)
    } else {
        (triangles, 0)
    };
    if dropped > 0 {
        log::warn!(
            "{name}: dropped {dropped} degenerate (zero-area or repeated-vertex) triangles of {}; the surface is unchanged",
            triangles.len() + dropped
        );
    }
    let mut mesh = TriMesh::new(vertices, triangles, name)?;
    mesh.orient_components_outward();
    Ok((mesh, dropped))
}

/// Removes degenerate triangles unless that would leave none (then the soup is returned as
/// it was, so validation refuses it with the count and the first offender), and only once
/// the indices and vertices are known good (so those errors keep the file's own numbers).
fn drop_slivers(vertices: &[DVec3], triangles: Vec<[u32; 3]>) -> (Vec<[u32; 3]>, usize) {
    let valid = vertices.iter().all(|v| v.is_finite())
        && triangles
            .iter()
            .flatten()
            .all(|&i| (i as usize) < vertices.len());
    if !valid {
        return (triangles, 0);
    }
    let mut kept = triangles.clone();
    let dropped = super::mesh::remove_degenerate(vertices, &mut kept);
    if kept.is_empty() {
        (triangles, 0)
    } else {
        (kept, dropped)
    }
}

fn load_error(path: &Path, message: impl Into<String>) -> MeshError {
    MeshError::Load {
        path: path.display().to_string(),
        message: message.into(),
    }
}

type Soup = (Vec<DVec3>, Vec<[u32; 3]>);

/// Merges vertices with bit-identical positions (−0.0 = +0.0) and drops unreferenced
/// ones. Skipped when a position is not finite, so that validation reports the file's own
/// vertex number.
fn weld_exact(vertices: Vec<DVec3>, triangles: Vec<[u32; 3]>) -> Soup {
    let in_range = triangles
        .iter()
        .flatten()
        .all(|&i| (i as usize) < vertices.len());
    if !in_range || vertices.iter().any(|v| !v.is_finite()) {
        return (vertices, triangles);
    }
    let key = |v: DVec3| [v.x, v.y, v.z].map(|c| (c + 0.0).to_bits());
    let mut ids: HashMap<[u64; 3], u32> = HashMap::with_capacity(vertices.len());
    let mut remap = vec![u32::MAX; vertices.len()];
    let mut welded = Vec::with_capacity(vertices.len());
    let mut id_of = |i: u32| -> u32 {
        let slot = &mut remap[i as usize];
        if *slot == u32::MAX {
            let v = vertices[i as usize];
            *slot = *ids.entry(key(v)).or_insert_with(|| {
                welded.push(v);
                (welded.len() - 1) as u32
            });
        }
        *slot
    };
    let triangles: Vec<[u32; 3]> = triangles.iter().map(|t| t.map(&mut id_of)).collect();
    (welded, triangles)
}

fn read_obj(path: &Path) -> Result<Soup, MeshError> {
    #[allow(
        clippy::needless_update,
        reason = "tobj's `merging`/`reordering` features add fields"
    )]
    let options = tobj::LoadOptions {
        triangulate: true,
        // Position indices, not one index per (position, uv, normal) tuple: the latter
        // would split the surface along texture seams.
        single_index: false,
        ignore_points: true,
        ignore_lines: true,
        ..Default::default()
    };
    // A missing .mtl only loses materials, which geometry does not need.
    let (models, _materials) = tobj::load_obj(path, &options).map_err(|e| match e {
        tobj::LoadError::OpenFileFailed | tobj::LoadError::ReadError => load_error(
            path,
            format!("cannot read OBJ ({e}); check the path and permissions"),
        ),
        _ => load_error(
            path,
            format!("invalid OBJ ({e}); the file is corrupt, re-export it"),
        ),
    })?;
    let mut vertices = Vec::new();
    let mut triangles = Vec::new();
    for model in &models {
        let mesh = &model.mesh;
        let base = u32::try_from(vertices.len())
            .map_err(|_| load_error(path, "more than 2³² vertices; split the model"))?;
        vertices.extend(
            mesh.positions
                .chunks_exact(3)
                .map(|p| DVec3::new(f64::from(p[0]), f64::from(p[1]), f64::from(p[2]))),
        );
        for t in mesh.indices.chunks_exact(3) {
            triangles.push([t[0], t[1], t[2]].map(|i| base.saturating_add(i)));
        }
    }
    Ok((vertices, triangles))
}

fn read_gltf(path: &Path) -> Result<Soup, MeshError> {
    let bytes = std::fs::read(path).map_err(|e| {
        load_error(
            path,
            format!("cannot read file ({e}); check the path and permissions"),
        )
    })?;
    check_glb_header(path, &bytes)?;
    let gltf = gltf::Gltf::from_slice(&bytes).map_err(|e| {
        load_error(
            path,
            format!("not a valid glTF 2.0 file ({e}); re-export it as glTF 2.0 (.glb or .gltf)"),
        )
    })?;
    let buffers = load_buffers(path, &gltf)?;
    let mut soup = (Vec::new(), Vec::new());
    let mut skipped_modes = 0usize;
    for (mesh, world) in mesh_instances(path, &gltf.document)? {
        for primitive in mesh.primitives() {
            if primitive.mode() != gltf::mesh::Mode::Triangles {
                skipped_modes += 1;
                continue;
            }
            append_primitive(path, &primitive, &buffers, world, &mut soup)?;
        }
    }
    if soup.1.is_empty() && skipped_modes > 0 {
        return Err(load_error(
            path,
            format!(
                "{skipped_modes} primitives are points, lines or strips/fans, none are triangle lists; re-export with triangulated faces"
            ),
        ));
    }
    if skipped_modes > 0 {
        log::warn!(
            "{}: skipped {skipped_modes} non-triangle-list primitives",
            path.display()
        );
    }
    Ok(soup)
}

/// A glTF file's triangles as drawn rather than as simulated: vertices unwelded (texture
/// seams stay split) with their texture coordinates, in the file's world frame.
#[derive(Clone, Debug, Default)]
pub struct TexturedSoup {
    pub positions: Vec<DVec3>,
    /// TEXCOORD_0 per vertex ([0, 0] where a primitive has none).
    pub uvs: Vec<[f32; 2]>,
    pub triangles: Vec<[u32; 3]>,
}

/// Reads the triangle primitives of a .gltf/.glb with TEXCOORD_0 (the renderer's view of a
/// textured object; the simulation keeps [`load_mesh`]'s welded, validated mesh).
pub fn read_gltf_textured(path: &Path) -> Result<TexturedSoup, MeshError> {
    let bytes = std::fs::read(path).map_err(|e| {
        load_error(
            path,
            format!("cannot read file ({e}); check the path and permissions"),
        )
    })?;
    check_glb_header(path, &bytes)?;
    let gltf = gltf::Gltf::from_slice(&bytes)
        .map_err(|e| load_error(path, format!("not a valid glTF 2.0 file ({e})")))?;
    let buffers = load_buffers(path, &gltf)?;
    let mut out = TexturedSoup::default();
    for (mesh, world) in mesh_instances(path, &gltf.document)? {
        for primitive in mesh.primitives() {
            if primitive.mode() != gltf::mesh::Mode::Triangles {
                continue;
            }
            let mut soup = (
                std::mem::take(&mut out.positions),
                std::mem::take(&mut out.triangles),
            );
            let base = soup.0.len();
            append_primitive(path, &primitive, &buffers, world, &mut soup)?;
            (out.positions, out.triangles) = soup;
            let count = out.positions.len() - base;
            let reader = primitive.reader(|b| buffers.get(b.index()).map(Vec::as_slice));
            let uvs: Vec<[f32; 2]> = match primitive.get(&gltf::Semantic::TexCoords(0)) {
                Some(a) if a.count() == count && a.view().is_some() => reader
                    .read_tex_coords(0)
                    .map(|t| t.into_f32().collect())
                    .unwrap_or_default(),
                _ => Vec::new(),
            };
            if uvs.len() == count {
                out.uvs.extend(uvs);
            } else {
                out.uvs.extend(std::iter::repeat_n([0.0, 0.0], count));
            }
        }
    }
    Ok(out)
}

/// The `gltf` crate computes `length − 12` unchecked; refuse such headers first.
fn check_glb_header(path: &Path, bytes: &[u8]) -> Result<(), MeshError> {
    if bytes.len() >= 12 && bytes.starts_with(b"glTF") {
        let length = u32::from_le_bytes([bytes[8], bytes[9], bytes[10], bytes[11]]) as usize;
        if length < 20 || length > bytes.len() {
            return Err(load_error(
                path,
                format!(
                    "GLB header says {length} bytes but the file has {}; the file is truncated or corrupt, re-export or re-download it",
                    bytes.len()
                ),
            ));
        }
    }
    Ok(())
}

/// Buffer bytes by index: the GLB blob, a base64 data URI, or a file next to the asset.
fn load_buffers(path: &Path, gltf: &gltf::Gltf) -> Result<Vec<Vec<u8>>, MeshError> {
    let mut out = Vec::new();
    for buffer in gltf.document.buffers() {
        let data = match buffer.source() {
            gltf::buffer::Source::Bin => gltf.blob.clone().ok_or_else(|| {
                load_error(path, format!("buffer {} refers to the GLB binary chunk, which is missing; re-export as .glb", buffer.index()))
            })?,
            gltf::buffer::Source::Uri(uri) => read_uri(path, uri)?,
        };
        if data.len() < buffer.length() {
            return Err(load_error(
                path,
                format!(
                    "buffer {} has {} bytes but declares {}; the file or its .bin is truncated",
                    buffer.index(),
                    data.len(),
                    buffer.length()
                ),
            ));
        }
        out.push(data);
    }
    Ok(out)
}

fn read_uri(path: &Path, uri: &str) -> Result<Vec<u8>, MeshError> {
    use base64::Engine as _;
    if let Some(rest) = uri.strip_prefix("data:") {
        let (header, payload) = rest.split_once(',').unwrap_or((rest, ""));
        if !header.ends_with(";base64") {
            return Err(load_error(
                path,
                "a buffer data URI is not base64-encoded; re-export with embedded base64 or a .bin file",
            ));
        }
        return base64::engine::general_purpose::STANDARD
            .decode(payload.trim())
            .map_err(|e| {
                load_error(
                    path,
                    format!("a buffer data URI is not valid base64 ({e}); re-export the file"),
                )
            });
    }
    if uri.contains("://") {
        return Err(load_error(
            path,
            format!(
                "buffer URI {uri:?} is remote; download it and reference it as a relative file"
            ),
        ));
    }
    let file = path
        .parent()
        .unwrap_or(Path::new("."))
        .join(percent_decode(uri));
    std::fs::read(&file).map_err(|e| {
        load_error(
            path,
            format!(
                "cannot read buffer file {} ({e}); keep the .bin next to the .gltf",
                file.display()
            ),
        )
    })
}

/// URIs in glTF are percent-encoded (`my%20mesh.bin`); invalid escapes are kept verbatim.
fn percent_decode(uri: &str) -> String {
    let bytes = uri.as_bytes();
    let mut out = Vec::with_capacity(bytes.len());
    let mut i = 0;
    while i < bytes.len() {
        let hex = |b: u8| (b as char).to_digit(16);
        if bytes[i] == b'%'
            && i + 2 < bytes.len()
            && let (Some(h), Some(l)) = (hex(bytes[i + 1]), hex(bytes[i + 2]))
        {
            out.push((h * 16 + l) as u8);
            i += 3;
            continue;
        }
        out.push(bytes[i]);
        i += 1;
    }
    String::from_utf8_lossy(&out).into_owned()
}

/// Every mesh reachable from the default (else first) scene, with its world transform.
/// Documents without scenes are read as if each mesh were placed once at the origin.
fn mesh_instances<'a>(
    path: &Path,
    doc: &'a gltf::Document,
) -> Result<Vec<(gltf::Mesh<'a>, DMat4)>, MeshError> {
    let Some(scene) = doc.default_scene().or_else(|| doc.scenes().next()) else {
        return Ok(doc.meshes().map(|m| (m, DMat4::IDENTITY)).collect());
    };
    let node_count = doc.nodes().len();
    let mut out = Vec::new();
    let mut stack: Vec<(gltf::Node<'a>, DMat4, usize)> =
        scene.nodes().map(|n| (n, DMat4::IDENTITY, 0)).collect();
    while let Some((node, parent, depth)) = stack.pop() {
        // A path longer than the node count must revisit a node: the hierarchy is cyclic.
        if depth > node_count {
            return Err(load_error(
                path,
                "the node hierarchy contains a cycle; fix the scene graph in the exporter",
            ));
        }
        let local = node.transform().matrix().map(|col| col.map(f64::from));
        let world = parent * DMat4::from_cols_array_2d(&local);
        if let Some(mesh) = node.mesh() {
            out.push((mesh, world));
        }
        stack.extend(node.children().map(|c| (c, world, depth + 1)));
    }
    Ok(out)
}

/// Appends one triangle-list primitive, transformed to world space. A mirroring transform
/// (negative determinant) reverses the winding, as the glTF spec requires.
fn append_primitive(
    path: &Path,
    primitive: &gltf::Primitive<'_>,
    buffers: &[Vec<u8>],
    world: DMat4,
    (vertices, triangles): &mut Soup,
) -> Result<(), MeshError> {
    let position = primitive.get(&gltf::Semantic::Positions).ok_or_else(|| {
        load_error(
            path,
            "a triangle primitive has no POSITION attribute; re-export with geometry",
        )
    })?;
    check_accessor(path, &position, buffers, AccessorKind::Positions)?;
    let index_accessor = primitive.indices();
    if let Some(a) = &index_accessor {
        check_accessor(path, a, buffers, AccessorKind::Indices)?;
    }
    let reader = primitive.reader(|b| buffers.get(b.index()).map(Vec::as_slice));
    let corrupt = || {
        load_error(
            path,
            "accessor data could not be read; the file is corrupt, re-export it",
        )
    };
    let base = vertices.len();
    let positions = reader.read_positions().ok_or_else(corrupt)?;
    vertices.extend(positions.map(|p| {
        world.transform_point3(DVec3::new(
            f64::from(p[0]),
            f64::from(p[1]),
            f64::from(p[2]),
        ))
    }));
    let count = vertices.len() - base;
    let indices: Vec<u32> = match index_accessor {
        Some(_) => reader
            .read_indices()
            .ok_or_else(corrupt)?
            .into_u32()
            .collect(),
        None => (0..count as u32).collect(),
    };
    if !indices.len().is_multiple_of(3) {
        return Err(load_error(
            path,
            format!(
                "a triangle primitive has {} indices, not a multiple of 3; the file is corrupt",
                indices.len()
            ),
        ));
    }
    let base = u32::try_from(base)
        .map_err(|_| load_error(path, "more than 2³² vertices; split the model"))?;
    let mirrored = world.determinant() < 0.0;
    if let Some(&i) = indices.iter().find(|&&i| i as usize >= count) {
        return Err(load_error(
            path,
            format!(
                "a triangle primitive uses vertex {i} but has only {count}; the file is corrupt or truncated"
            ),
        ));
    }
    for t in indices.chunks_exact(3) {
        let tri = [t[0], t[1], t[2]].map(|i| base + i);
        triangles.push(if mirrored {
            [tri[0], tri[2], tri[1]]
        } else {
            tri
        });
    }
    Ok(())
}

#[derive(Clone, Copy, PartialEq)]
enum AccessorKind {
    Positions,
    Indices,
}

/// Verifies type, count and byte range of an accessor so that the `gltf` reader cannot
/// slice out of bounds, underflow on `count − 1`, or hit its type assertions.
fn check_accessor(
    path: &Path,
    accessor: &gltf::Accessor<'_>,
    buffers: &[Vec<u8>],
    kind: AccessorKind,
) -> Result<(), MeshError> {
    use gltf::accessor::{DataType, Dimensions};
    let what = match kind {
        AccessorKind::Positions => "POSITION",
        AccessorKind::Indices => "index",
    };
    let bad = |why: String| {
        load_error(
            path,
            format!(
                "{what} accessor {}: {why}; re-export the file",
                accessor.index()
            ),
        )
    };
    let type_ok = match kind {
        AccessorKind::Positions => {
            accessor.data_type() == DataType::F32 && accessor.dimensions() == Dimensions::Vec3
        }
        AccessorKind::Indices => {
            matches!(
                accessor.data_type(),
                DataType::U8 | DataType::U16 | DataType::U32
            ) && accessor.dimensions() == Dimensions::Scalar
        }
    };
    if !type_ok {
        return Err(bad(format!(
            "unsupported type {:?} {:?}",
            accessor.dimensions(),
            accessor.data_type()
        )));
    }
    if accessor.sparse().is_some() {
        return Err(bad("sparse accessors are not supported".into()));
    }
    let view = accessor
        .view()
        .ok_or_else(|| bad("has no buffer view".into()))?;
    let count = accessor.count();
    if count == 0 {
        return Err(bad("is empty".into()));
    }
    let size = accessor.size();
    let stride = view.stride().unwrap_or(size);
    let needed = stride
        .checked_mul(count - 1)
        .and_then(|n| n.checked_add(size))
        .and_then(|n| n.checked_add(accessor.offset()));
    if stride < size || needed.is_none_or(|n| n > view.length()) {
        return Err(bad("reaches past the end of its buffer view".into()));
    }
    let view_end = view.offset().checked_add(view.length());
    let buffer_len = buffers.get(view.buffer().index()).map_or(0, Vec::len);
    if view_end.is_none_or(|end| end > buffer_len) {
        return Err(bad(
            "its buffer view reaches past the end of the buffer".into()
        ));
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn percent_decoding() {
        assert_eq!(percent_decode("my%20mesh.bin"), "my mesh.bin");
        assert_eq!(percent_decode("a%2"), "a%2");
        assert_eq!(percent_decode("%zz%41"), "%zzA");
    }

    #[test]
    fn welding_merges_exact_duplicates_only() {
        let v = vec![
            DVec3::ZERO,
            DVec3::X,
            DVec3::Y,
            DVec3::new(-0.0, 0.0, 0.0),
            DVec3::new(1.0 + f64::EPSILON, 0.0, 0.0),
            DVec3::Z,
        ];
        let (w, t) = weld_exact(v, vec![[0, 1, 2], [3, 4, 2]]);
        assert_eq!(w.len(), 4);
        assert_eq!(t, vec![[0, 1, 2], [0, 3, 2]]);
    }
}
