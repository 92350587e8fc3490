//! The egui panel on the GPU, shared by the desktop window (drawn over the swapchain image)
//! and the headset (drawn into the quad layer's swapchain): one renderer configuration and
//! one way to upload the frame's texture changes.

use crate::gpu::{GpuContext, vk};

/// The headset quad's background behind the panel: dark, nearly opaque.
pub const QUAD_CLEAR: [f32; 4] = [0.08, 0.08, 0.09, 0.92];

pub type PanelRenderer =
    egui_ash_renderer::Renderer<egui_ash_renderer::allocator::DefaultAllocator>;

/// A panel renderer drawing with dynamic rendering into `format` images, one frame in
/// flight (the callers wait for the previous frame), sRGB-aware.
pub fn panel_renderer(ctx: &GpuContext, format: vk::Format) -> Result<PanelRenderer, String> {
    egui_ash_renderer::Renderer::with_default_allocator(
        ctx.instance(),
        ctx.physical_device(),
        ctx.device().clone(),
        egui_ash_renderer::RenderMode::DynamicRendering(egui_ash_renderer::DynamicRendering {
            color_attachment_format: format,
            depth_attachment_format: None,
            stencil_attachment_format: None,
        }),
        egui_ash_renderer::Options {
            in_flight_frames: 1,
            srgb_framebuffer: matches!(
                format,
                vk::Format::R8G8B8A8_SRGB | vk::Format::B8G8R8A8_SRGB
            ),
            ..Default::default()
        },
    )
    .map_err(|e| e.to_string())
}

/// Uploads the frame's new and changed textures (on the calling thread's queue use) and
/// returns the ids to free once the frame drawing with them is done.
pub fn upload_textures(
    renderer: &mut PanelRenderer,
    ctx: &GpuContext,
    pool: vk::CommandPool,
    delta: &mut egui::TexturesDelta,
) -> Result<Vec<egui::TextureId>, String> {
    for (id, image) in delta.set.drain() {
        for d in &image {
            renderer
                .set_texture(ctx.queue_for_uploads(), pool, id, d)
                .map_err(|e| e.to_string())?;
        }
    }
    Ok(delta.free.drain().collect())
}

/// Records the panel's drawing into `view` (`extent`, in COLOR_ATTACHMENT_OPTIMAL), cleared
/// to `clear` first: the headset's quad layer, and the tests that read the panel back, so
/// what they check is what the headset shows.
#[allow(clippy::too_many_arguments)]
pub fn record_panel(
    renderer: &mut PanelRenderer,
    ctx: &GpuContext,
    cmd: vk::CommandBuffer,
    view: vk::ImageView,
    extent: vk::Extent2D,
    clear: [f32; 4],
    pixels_per_point: f32,
    primitives: &[egui::ClippedPrimitive],
) -> Result<(), String> {
    crate::gpu::recorder::Recorder::new(ctx, cmd).begin_rendering_cleared(extent, view, clear);
    let drawn = renderer
        .cmd_draw(cmd, extent, pixels_per_point, primitives)
        .map_err(|e| e.to_string());
    // Closed either way, so a failed draw leaves the command buffer consistent.
    crate::gpu::recorder::Recorder::new(ctx, cmd).end_rendering();
    drawn
}
