//! Captures: what the app submitted in one frame, written to `GRASPXR_XR_OUT` as PNGs
//! (each projection view, each view's depth, each quad) plus `frame-NNNNN.json` with
//! the layers' STAGE poses, FOVs, rects and depth ranges.
//!
//! Images are copied on the app's queue inside xrEndFrame: barrier from the resting
//! layout to TRANSFER_SRC_OPTIMAL (source stage ALL_COMMANDS, so the app's earlier
//! submissions on the queue are ordered before the copy), copy to a host-visible buffer,
//! barrier back, fence wait. This is a test tool: the frame is slower when captured.

use crate::frame::{Layer, SubImage};
use crate::pose::Pose;
use crate::spaces::space_in_stage;
use crate::state::Runtime;
use crate::swapchain::{SwapchainData, aspect, is_depth, rest_layout};
use crate::vulkan::SessionVk;
use ash::vk;
use serde_json::json;
use std::path::Path;

/// Texels of one rect of one array layer (mip 0), tightly packed, as stored.
fn read_rect(vkd: &SessionVk, c: &SwapchainData, sub: &SubImage) -> Result<(Vec<u8>, u32), String> {
    if c.samples > 1 {
        return Err("multisampled swapchain images are not captured".into());
    }
    let bpp: u32 = if c.format == vk::Format::D16_UNORM {
        2
    } else {
        4
    };
    let (w, h) = (sub.rect.extent.width as u32, sub.rect.extent.height as u32);
    let size = (w * h * bpp) as u64;
    let d = &vkd.device;
    let img = c.images[sub.image as usize].0;
    let copy_aspect = if is_depth(c.format) {
        vk::ImageAspectFlags::DEPTH
    } else {
        vk::ImageAspectFlags::COLOR
    };
    // SAFETY: our own buffer/memory on the app's device; the copy is fenced before reading,
    // and the barriers return the image to the layout the app expects.
    unsafe {
        let buf = d
            .create_buffer(
                &vk::BufferCreateInfo::default()
                    .size(size)
                    .usage(vk::BufferUsageFlags::TRANSFER_DST)
                    .sharing_mode(vk::SharingMode::EXCLUSIVE),
                None,
            )
            .map_err(|e| format!("vkCreateBuffer: {e}"))?;
        let req = d.get_buffer_memory_requirements(buf);
        let Some(ty) = vkd.memory_type(
            req.memory_type_bits,
            vk::MemoryPropertyFlags::HOST_VISIBLE | vk::MemoryPropertyFlags::HOST_COHERENT,
            true,
        ) else {
            d.destroy_buffer(buf, None);
            return Err("no host-visible coherent memory".into());
        };
        let mem = match d.allocate_memory(
            &vk::MemoryAllocateInfo::default()
                .allocation_size(req.size)
                .memory_type_index(ty),
            None,
        ) {
            Ok(m) => m,
            Err(e) => {
                d.destroy_buffer(buf, None);
                return Err(format!("vkAllocateMemory: {e}"));
            }
        };
        let result = (|| {
            d.bind_buffer_memory(buf, mem, 0)
                .map_err(|e| format!("vkBindBufferMemory: {e}"))?;
            let range = vk::ImageSubresourceRange {
                aspect_mask: aspect(c.format),
                base_mip_level: 0,
                level_count: 1,
                base_array_layer: sub.array_index,
                layer_count: 1,
            };
            let rest = rest_layout(c.format);
            let to_src = vk::ImageMemoryBarrier::default()
                .src_access_mask(vk::AccessFlags::MEMORY_WRITE)
                .dst_access_mask(vk::AccessFlags::TRANSFER_READ)
                .old_layout(rest)
                .new_layout(vk::ImageLayout::TRANSFER_SRC_OPTIMAL)
                .src_queue_family_index(vk::QUEUE_FAMILY_IGNORED)
                .dst_queue_family_index(vk::QUEUE_FAMILY_IGNORED)
                .image(img)
                .subresource_range(range);
            let back = vk::ImageMemoryBarrier::default()
                .src_access_mask(vk::AccessFlags::empty())
                .dst_access_mask(vk::AccessFlags::MEMORY_READ | vk::AccessFlags::MEMORY_WRITE)
                .old_layout(vk::ImageLayout::TRANSFER_SRC_OPTIMAL)
                .new_layout(rest)
                .src_queue_family_index(vk::QUEUE_FAMILY_IGNORED)
                .dst_queue_family_index(vk::QUEUE_FAMILY_IGNORED)
                .image(img)
                .subresource_range(range);
            let host = vk::BufferMemoryBarrier::default()
                .src_access_mask(vk::AccessFlags::TRANSFER_WRITE)
                .dst_access_mask(vk::AccessFlags::HOST_READ)
                .src_queue_family_index(vk::QUEUE_FAMILY_IGNORED)
                .dst_queue_family_index(vk::QUEUE_FAMILY_IGNORED)
                .buffer(buf)
                .offset(0)
                .size(vk::WHOLE_SIZE);
            let region = vk::BufferImageCopy {
                buffer_offset: 0,
                buffer_row_length: 0,
                buffer_image_height: 0,
                image_subresource: vk::ImageSubresourceLayers {
                    aspect_mask: copy_aspect,
                    mip_level: 0,
                    base_array_layer: sub.array_index,
                    layer_count: 1,
                },
                image_offset: vk::Offset3D {
                    x: sub.rect.offset.x,
                    y: sub.rect.offset.y,
                    z: 0,
                },
                image_extent: vk::Extent3D {
                    width: w,
                    height: h,
                    depth: 1,
                },
            };
            vkd.submit_and_wait(|d, cb| {
                d.cmd_pipeline_barrier(
                    cb,
                    vk::PipelineStageFlags::ALL_COMMANDS,
                    vk::PipelineStageFlags::TRANSFER,
                    vk::DependencyFlags::empty(),
                    &[],
                    &[],
                    &[to_src],
                );
                d.cmd_copy_image_to_buffer(
                    cb,
                    img,
                    vk::ImageLayout::TRANSFER_SRC_OPTIMAL,
                    buf,
                    &[region],
                );
                d.cmd_pipeline_barrier(
                    cb,
                    vk::PipelineStageFlags::TRANSFER,
                    vk::PipelineStageFlags::ALL_COMMANDS | vk::PipelineStageFlags::HOST,
                    vk::DependencyFlags::empty(),
                    &[],
                    &[host],
                    &[back],
                );
            })
            .map_err(|e| format!("capture submit: {e}"))?;
            let p = d
                .map_memory(mem, 0, size, vk::MemoryMapFlags::empty())
                .map_err(|e| format!("vkMapMemory: {e}"))?;
            let bytes = std::slice::from_raw_parts(p as *const u8, size as usize).to_vec();
            d.unmap_memory(mem);
            Ok(bytes)
        })();
        d.destroy_buffer(buf, None);
        d.free_memory(mem, None);
        result.map(|b| (b, bpp))
    }
}

fn write_png(
    path: &Path,
    w: u32,
    h: u32,
    color: png::ColorType,
    depth: png::BitDepth,
    data: &[u8],
) -> Result<(), String> {
    let f = std::fs::File::create(path).map_err(|e| format!("{}: {e}", path.display()))?;
    let mut enc = png::Encoder::new(std::io::BufWriter::new(f), w, h);
    enc.set_color(color);
    enc.set_depth(depth);
    let mut wr = enc
        .write_header()
        .map_err(|e| format!("{}: {e}", path.display()))?;
    wr.write_image_data(data)
        .map_err(|e| format!("{}: {e}", path.display()))
}

fn colour_png(path: &Path, c: &SwapchainData, sub: &SubImage, bytes: &[u8]) -> Result<(), String> {
    let mut rgba = bytes.to_vec();
    if matches!(
        c.format,
        vk::Format::B8G8R8A8_SRGB | vk::Format::B8G8R8A8_UNORM
    ) {
        for px in rgba.chunks_exact_mut(4) {
            px.swap(0, 2);
        }
    }
    write_png(
        path,
        sub.rect.extent.width as u32,
        sub.rect.extent.height as u32,
        png::ColorType::Rgba,
        png::BitDepth::Eight,
        &rgba,
    )
}

/// Depth as 16-bit grey: 0 = near … 65535 = far, whatever the app's depth convention
/// (minDepth↔nearZ; nearZ > farZ means reversed Z).
fn depth_png(
    path: &Path,
    c: &SwapchainData,
    sub: &SubImage,
    bytes: &[u8],
    bpp: u32,
    info: &crate::frame::DepthInfo,
) -> Result<(), String> {
    let span = (info.max_depth - info.min_depth).max(f32::MIN_POSITIVE);
    let reversed = info.near_z > info.far_z;
    let mut out = Vec::with_capacity(bytes.len() / bpp as usize * 2);
    for t in bytes.chunks_exact(bpp as usize) {
        let d = match c.format {
            vk::Format::D16_UNORM => u16::from_le_bytes([t[0], t[1]]) as f32 / 65535.0,
            vk::Format::D24_UNORM_S8_UINT => {
                (u32::from_le_bytes([t[0], t[1], t[2], t[3]]) & 0x00FF_FFFF) as f32 / 16_777_215.0
            }
            _ => f32::from_le_bytes([t[0], t[1], t[2], t[3]]),
        };
        let mut n = ((d - info.min_depth) / span).clamp(0.0, 1.0);
        if reversed {
            n = 1.0 - n;
        }
        out.extend_from_slice(&((n * 65535.0).round() as u16).to_be_bytes());
    }
    write_png(
        path,
        sub.rect.extent.width as u32,
        sub.rect.extent.height as u32,
        png::ColorType::Grayscale,
        png::BitDepth::Sixteen,
        &out,
    )
}

fn rect_json(r: &ash::vk::Rect2D) -> serde_json::Value {
    json!({"offset": [r.offset.x, r.offset.y], "extent": [r.extent.width, r.extent.height]})
}

fn sub_json(rt: &Runtime, sub: &SubImage) -> serde_json::Value {
    let fmt = rt
        .swapchains
        .get(&sub.swapchain)
        .map(|c| format!("{:?}", c.format))
        .unwrap_or_default();
    let r = vk::Rect2D {
        offset: vk::Offset2D {
            x: sub.rect.offset.x,
            y: sub.rect.offset.y,
        },
        extent: vk::Extent2D {
            width: sub.rect.extent.width as u32,
            height: sub.rect.extent.height as u32,
        },
    };
    json!({"image_rect": rect_json(&r), "array_index": sub.array_index, "format": fmt})
}

fn space_pose(rt: &Runtime, space: u64, time: i64) -> Option<Pose> {
    rt.spaces
        .get(&space)
        .and_then(|sp| space_in_stage(rt, sp, time))
}

fn merge(mut a: serde_json::Value, b: serde_json::Value) -> serde_json::Value {
    if let (Some(a), serde_json::Value::Object(b)) = (a.as_object_mut(), b) {
        a.extend(b);
    }
    a
}

pub(crate) fn capture(
    rt: &Runtime,
    session: u64,
    frame: u64,
    display_time: i64,
    layers: &[Layer],
    dir: &Path,
) -> Result<(), String> {
    let s = rt.sessions.get(&session).ok_or("session gone")?;
    std::fs::create_dir_all(dir).map_err(|e| format!("{}: {e}", dir.display()))?;
    let stem = format!("frame-{frame:05}");
    let mut quad_k = 0;
    let mut projection_done = false;
    let mut layer_json = Vec::new();
    let null_pose = serde_json::Value::Null;
    for layer in layers {
        match layer {
            Layer::Projection { space, views } => {
                let base = space_pose(rt, *space, display_time);
                let mut vj = Vec::new();
                for (i, v) in views.iter().enumerate() {
                    let c = &rt.swapchains[&v.sub.swapchain];
                    if !projection_done {
                        let (bytes, _) = read_rect(&s.vk, c, &v.sub)?;
                        colour_png(&dir.join(format!("{stem}-view{i}.png")), c, &v.sub, &bytes)?;
                    }
                    let mut one = merge(
                        json!({
                            "pose": base.map_or(null_pose.clone(), |b| b.mul(&v.pose).to_json()),
                            "submitted_pose": v.pose.to_json(),
                            "fov": {"angleLeft": v.fov.angle_left, "angleRight": v.fov.angle_right, "angleUp": v.fov.angle_up, "angleDown": v.fov.angle_down},
                        }),
                        sub_json(rt, &v.sub),
                    );
                    if let Some(dinfo) = &v.depth {
                        let dc = &rt.swapchains[&dinfo.sub.swapchain];
                        if !projection_done {
                            let (bytes, bpp) = read_rect(&s.vk, dc, &dinfo.sub)?;
                            depth_png(
                                &dir.join(format!("{stem}-depth-view{i}.png")),
                                dc,
                                &dinfo.sub,
                                &bytes,
                                bpp,
                                dinfo,
                            )?;
                        }
                        one["depth"] = merge(
                            json!({"nearZ": dinfo.near_z, "farZ": dinfo.far_z, "minDepth": dinfo.min_depth, "maxDepth": dinfo.max_depth}),
                            sub_json(rt, &dinfo.sub),
                        );
                    }
                    vj.push(one);
                }
                projection_done = true;
                layer_json.push(json!({
                    "type": "projection",
                    "space_pose": base.map_or(null_pose.clone(), |b| b.to_json()),
                    "views": vj,
                }));
            }
            Layer::Quad {
                space,
                pose,
                size,
                sub,
            } => {
                let c = &rt.swapchains[&sub.swapchain];
                let (bytes, _) = read_rect(&s.vk, c, sub)?;
                colour_png(
                    &dir.join(format!("{stem}-quad{quad_k}.png")),
                    c,
                    sub,
                    &bytes,
                )?;
                let base = space_pose(rt, *space, display_time);
                layer_json.push(merge(
                    json!({
                        "type": "quad",
                        "index": quad_k,
                        "pose": base.map_or(null_pose.clone(), |b| b.mul(pose).to_json()),
                        "submitted_pose": pose.to_json(),
                        "size_m": [size.width, size.height],
                    }),
                    sub_json(rt, sub),
                ));
                quad_k += 1;
            }
        }
    }
    let doc = json!({
        "frame": frame,
        "display_time_ns": display_time,
        "t_s": s.script_t(display_time),
        "layers": layer_json,
    });
    let path = dir.join(format!("{stem}.json"));
    std::fs::write(
        &path,
        serde_json::to_string_pretty(&doc).map_err(|e| e.to_string())?,
    )
    .map_err(|e| format!("{}: {e}", path.display()))
}
