//! Compiles `shaders/*.wgsl` to SPIR-V in OUT_DIR through naga, so neither a shader tool nor
//! a shader compiler is needed at run time (issue 4). `shaders/common.wgsl` (frame uniforms,
//! bindings, lighting) is prepended to every other file: WGSL has no `#include`.
//!
//! Options follow ../shared/notes/platform-facts.md: SPIR-V 1.3, the MULTIVIEW capability
//! (`@builtin(view_index)`), and no `ADJUST_COORDINATE_SPACE` (that flag flips Y for wgpu;
//! our projection matrices already target Vulkan's clip space).

use std::path::Path;

fn main() {
    let out = std::env::var("OUT_DIR").expect("cargo sets OUT_DIR");
    let dir = Path::new("shaders");
    println!("cargo:rerun-if-changed=shaders");
    let common = std::fs::read_to_string(dir.join("common.wgsl")).expect("shaders/common.wgsl");
    let mut names: Vec<_> = std::fs::read_dir(dir)
        .expect("shaders/")
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| p.extension().is_some_and(|e| e == "wgsl") && !p.ends_with("common.wgsl"))
        .collect();
    names.sort();
    for path in names {
        println!("cargo:rerun-if-changed={}", path.display());
        let body = std::fs::read_to_string(&path).expect("shader source");
        let source = format!("{common}\n{body}");
        let module = naga::front::wgsl::parse_str(&source).unwrap_or_else(|e| {
            panic!("{}: {}", path.display(), e.emit_to_string(&source));
        });
        let caps = naga::valid::Capabilities::MULTIVIEW | naga::valid::Capabilities::IMMEDIATES;
        let info = naga::valid::Validator::new(naga::valid::ValidationFlags::all(), caps)
            .validate(&module)
            .unwrap_or_else(|e| panic!("{}: {}", path.display(), e.emit_to_string(&source)));
        let mut options = naga::back::spv::Options {
            lang_version: (1, 3),
            ..Default::default()
        };
        options
            .flags
            .remove(naga::back::spv::WriterFlags::ADJUST_COORDINATE_SPACE);
        let words = naga::back::spv::write_vec(&module, &info, &options, None)
            .unwrap_or_else(|e| panic!("{}: SPIR-V: {e}", path.display()));
        let stem = path.file_stem().unwrap().to_string_lossy();
        let bytes: Vec<u8> = words.iter().flat_map(|w| w.to_le_bytes()).collect();
        std::fs::write(Path::new(&out).join(format!("{stem}.spv")), bytes).expect("write spv");
    }
}
