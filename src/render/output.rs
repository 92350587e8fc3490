//! Frames to files: layers side by side (left eye left) and PNG encoding.

use super::RenderError;
use std::path::Path;

/// Lays `layers` images of `width × height` RGBA8 (one after another in `pixels`) side by
/// side into one `layers·width × height` image.
pub fn side_by_side(pixels: &[u8], width: u32, height: u32, layers: u32, out: &mut Vec<u8>) {
    let (w, h, n) = (width as usize, height as usize, layers as usize);
    out.clear();
    out.reserve(w * h * n * 4);
    for row in 0..h {
        for layer in 0..n {
            let start = (layer * w * h + row * w) * 4;
            out.extend_from_slice(&pixels[start..start + w * 4]);
        }
    }
}

/// Writes RGBA8 sRGB pixels as a PNG (sRGB chunk set, so viewers don't re-gamma it).
pub fn write_png(path: &Path, width: u32, height: u32, rgba: &[u8]) -> Result<(), RenderError> {
    let io = |e: &dyn std::fmt::Display| RenderError::Io {
        path: path.display().to_string(),
        why: e.to_string(),
    };
    // Written beside the target and renamed over it, so whoever waits for the file (a test,
    // a script watching `--capture`) never reads half a PNG.
    let mut part = path.as_os_str().to_owned();
    part.push(".part");
    let part = std::path::PathBuf::from(part);
    let file = std::fs::File::create(&part).map_err(|e| io(&e))?;
    let mut enc = png::Encoder::new(std::io::BufWriter::new(file), width, height);
    enc.set_color(png::ColorType::Rgba);
    enc.set_depth(png::BitDepth::Eight);
    enc.set_source_srgb(png::SrgbRenderingIntent::Perceptual);
    // Fast compression: frames are many and large; size matters less than time.
    enc.set_compression(png::Compression::Fast);
    let mut w = enc.write_header().map_err(|e| io(&e))?;
    w.write_image_data(rgba).map_err(|e| io(&e))?;
    w.finish().map_err(|e| io(&e))?;
    std::fs::rename(&part, path).map_err(|e| io(&e))
}

/// Reads an RGBA8 PNG (goldens in tests).
pub fn read_png(path: &Path) -> Result<(u32, u32, Vec<u8>), RenderError> {
    let bytes = std::fs::read(path).map_err(|e| RenderError::Io {
        path: path.display().to_string(),
        why: e.to_string(),
    })?;
    super::material::decode_png_rgba8(&bytes).map_err(|why| RenderError::Io {
        path: path.display().to_string(),
        why,
    })
}

#[cfg(test)]
mod tests {
    #[test]
    fn side_by_side_puts_layer_zero_left() {
        // Two 2x1 layers: layer 0 pixels value 1, layer 1 value 2.
        let px: Vec<u8> = [1u8; 8].iter().chain([2u8; 8].iter()).copied().collect();
        let mut out = Vec::new();
        super::side_by_side(&px, 2, 1, 2, &mut out);
        assert_eq!(out[..8], [1; 8]);
        assert_eq!(out[8..], [2; 8]);
    }
}
