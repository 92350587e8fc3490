//! SPIR-V modules compiled from `shaders/*.wgsl` by build.rs (naga), embedded in the binary.
#![allow(unsafe_code)] // the Vulkan zone (DESIGN §2): this file calls the FFI
#![deny(clippy::undocumented_unsafe_blocks)]

use super::context::{GpuContext, Shared};
use super::{GpuError, VkResultExt};
use ash::vk;
use std::sync::Arc;

/// The embedded SPIR-V of `shaders/<name>.wgsl`.
pub fn spirv(name: &str) -> Option<&'static [u8]> {
    Some(match name {
        "scene" => include_bytes!(concat!(env!("OUT_DIR"), "/scene.spv")),
        "hand" => include_bytes!(concat!(env!("OUT_DIR"), "/hand.spv")),
        "overlay" => include_bytes!(concat!(env!("OUT_DIR"), "/overlay.spv")),
        "shadow" => include_bytes!(concat!(env!("OUT_DIR"), "/shadow.spv")),
        "anaglyph" => include_bytes!(concat!(env!("OUT_DIR"), "/anaglyph.spv")),
        "environment" => include_bytes!(concat!(env!("OUT_DIR"), "/environment.spv")),
        _ => return None,
    })
}

pub struct ShaderModule {
    shared: Arc<Shared>,
    pub(crate) module: vk::ShaderModule,
}

impl ShaderModule {
    /// The module of an embedded shader by name (`scene`, `hand`, `overlay`, `shadow`).
    pub fn embedded(ctx: &GpuContext, name: &str) -> Result<Self, GpuError> {
        let bytes = spirv(name).ok_or_else(|| GpuError::Invalid(format!("no shader {name}")))?;
        Self::from_bytes(ctx, bytes)
    }

    pub fn from_bytes(ctx: &GpuContext, bytes: &[u8]) -> Result<Self, GpuError> {
        // read_spv copies into u32 words (include_bytes! data is only byte-aligned).
        let words = ash::util::read_spv(&mut std::io::Cursor::new(bytes))
            .map_err(|e| GpuError::Invalid(format!("SPIR-V: {e}")))?;
        let info = vk::ShaderModuleCreateInfo::default().code(&words);
        // SAFETY: words is SPIR-V that naga validated at build time.
        let module = unsafe { ctx.shared.device.create_shader_module(&info, None) }
            .call("vkCreateShaderModule")?;
        Ok(Self {
            shared: ctx.shared.clone(),
            module,
        })
    }
}

impl Drop for ShaderModule {
    fn drop(&mut self) {
        // SAFETY: modules are only needed during pipeline creation.
        unsafe { self.shared.device.destroy_shader_module(self.module, None) };
    }
}
