//! Materials: glTF 2.0 metallic-roughness (base colour factor × base colour texture,
//! metallic, roughness). Procedural scene objects get their scene colour as the factor and
//! no texture (a 1×1 white one is bound), so one shader serves both.

/// Which uploaded texture a material samples; [`TextureId::WHITE`] is always there.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
pub struct TextureId(pub(crate) usize);

impl TextureId {
    pub const WHITE: TextureId = TextureId(0);
}

#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Material {
    /// Linear RGBA (glTF `baseColorFactor`).
    pub base_colour: [f32; 4],
    pub metallic: f32,
    pub roughness: f32,
    pub texture: TextureId,
}

impl Default for Material {
    fn default() -> Self {
        Self {
            base_colour: [0.8, 0.8, 0.8, 1.0],
            metallic: 0.0,
            roughness: 0.6,
            texture: TextureId::WHITE,
        }
    }
}

impl Material {
    /// A dielectric of linear colour `rgb` (scene files give linear RGB).
    pub fn plastic(rgb: [f32; 3], roughness: f32) -> Self {
        Self {
            base_colour: [rgb[0], rgb[1], rgb[2], 1.0],
            roughness,
            ..Self::default()
        }
    }

    /// The default palette, for objects that come without a colour: distinct hues of
    /// similar brightness so neighbouring objects stay apart.
    pub fn palette(i: usize) -> Self {
        const P: [[f32; 3]; 6] = [
            [0.70, 0.45, 0.20],
            [0.20, 0.50, 0.35],
            [0.45, 0.30, 0.65],
            [0.70, 0.65, 0.20],
            [0.25, 0.45, 0.70],
            [0.65, 0.30, 0.40],
        ];
        Self::plastic(P[i % P.len()], 0.55)
    }

    /// The skin of the animated hand (linear RGB of a light skin tone).
    pub fn skin() -> Self {
        Self::plastic([0.70, 0.47, 0.37], 0.5)
    }
}

/// A glTF material read from a file: factors plus the base colour texture decoded to
/// RGBA8 (PNG images only; the build has no JPEG decoder).
#[derive(Clone, Debug)]
pub struct GltfMaterial {
    pub base_colour: [f32; 4],
    pub metallic: f32,
    pub roughness: f32,
    /// (width, height, RGBA8 sRGB texels)
    pub texture: Option<(u32, u32, Vec<u8>)>,
}

/// Why a glTF material could not be read.
#[derive(Debug, thiserror::Error)]
#[error("{path}: {why}")]
pub struct MaterialError {
    pub path: String,
    pub why: String,
}

/// The material of the first primitive of the first mesh of a .gltf/.glb file.
pub fn load_gltf_material(path: &std::path::Path) -> Result<Option<GltfMaterial>, MaterialError> {
    let err = |why: String| MaterialError {
        path: path.display().to_string(),
        why,
    };
    let gltf = gltf::Gltf::open(path).map_err(|e| err(e.to_string()))?;
    let Some(prim) = gltf.meshes().next().and_then(|m| m.primitives().next()) else {
        return Ok(None);
    };
    let m = prim.material();
    let pbr = m.pbr_metallic_roughness();
    let mut out = GltfMaterial {
        base_colour: pbr.base_color_factor(),
        metallic: pbr.metallic_factor(),
        roughness: pbr.roughness_factor(),
        texture: None,
    };
    if let Some(info) = pbr.base_color_texture() {
        let image = info.texture().source();
        let bytes: Vec<u8> = match image.source() {
            gltf::image::Source::View { view, .. } => {
                let blob = gltf
                    .blob
                    .as_deref()
                    .ok_or_else(|| err("texture in a missing binary chunk".into()))?;
                let s = view.offset();
                blob.get(s..s + view.length())
                    .ok_or_else(|| err("texture view out of range".into()))?
                    .to_vec()
            }
            gltf::image::Source::Uri { uri, .. } => {
                let file = path.parent().unwrap_or(std::path::Path::new(".")).join(uri);
                std::fs::read(&file).map_err(|e| err(format!("{}: {e}", file.display())))?
            }
        };
        out.texture = Some(decode_png_rgba8(&bytes).map_err(err)?);
    }
    Ok(Some(out))
}

/// Decodes a PNG to RGBA8 (expanding grey, RGB, palettes and 16-bit samples).
pub fn decode_png_rgba8(bytes: &[u8]) -> Result<(u32, u32, Vec<u8>), String> {
    let mut decoder = png::Decoder::new(std::io::Cursor::new(bytes));
    decoder.set_transformations(png::Transformations::EXPAND | png::Transformations::STRIP_16);
    let mut reader = decoder
        .read_info()
        .map_err(|e| format!("not a PNG texture ({e}); only PNG textures are supported"))?;
    let mut buf = vec![0; reader.output_buffer_size().unwrap_or(0)];
    let info = reader.next_frame(&mut buf).map_err(|e| e.to_string())?;
    let (w, h) = (info.width, info.height);
    let px = (w * h) as usize;
    let rgba = match info.color_type {
        png::ColorType::Rgba => buf[..px * 4].to_vec(),
        png::ColorType::Rgb => buf[..px * 3]
            .chunks(3)
            .flat_map(|c| [c[0], c[1], c[2], 255])
            .collect(),
        png::ColorType::GrayscaleAlpha => buf[..px * 2]
            .chunks(2)
            .flat_map(|c| [c[0], c[0], c[0], c[1]])
            .collect(),
        png::ColorType::Grayscale => buf[..px].iter().flat_map(|&g| [g, g, g, 255]).collect(),
        png::ColorType::Indexed => return Err("palette PNG was not expanded".into()),
    };
    Ok((w, h, rgba))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn png_textures_decode_to_rgba8() {
        let path = std::env::temp_dir().join(format!("graspxr-tex-{}.png", std::process::id()));
        let texels = [10u8, 20, 30, 255, 200, 100, 50, 128];
        crate::render::output::write_png(&path, 2, 1, &texels).unwrap();
        let (w, h, rgba) = decode_png_rgba8(&std::fs::read(&path).unwrap()).unwrap();
        assert_eq!((w, h), (2, 1));
        assert_eq!(rgba, texels);
        let _ = std::fs::remove_file(&path);
        assert!(decode_png_rgba8(b"not a png").unwrap_err().contains("PNG"));
    }

    #[test]
    fn gltf_material_factors_are_read() {
        let glb = std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
            .join("../shared/assets/hands/generic-hand-right.glb");
        if !glb.exists() {
            eprintln!("skipped: {} absent", glb.display());
            return;
        }
        let m = load_gltf_material(&glb).unwrap().expect("a primitive");
        assert!(
            m.base_colour.iter().all(|c| (0.0..=1.0).contains(c)),
            "{m:?}"
        );
        assert!((0.0..=1.0).contains(&m.metallic) && (0.0..=1.0).contains(&m.roughness));
        let e = load_gltf_material(std::path::Path::new("/nonexistent.glb")).unwrap_err();
        assert!(e.to_string().starts_with("/nonexistent.glb"), "{e}");
    }
}
