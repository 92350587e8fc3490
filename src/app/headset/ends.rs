//! The headset's ends of the frame driver: the XR frame's actions and hand joints in (the
//! `xr-*` device's feed, buttons, controller vibration, the panel's aim ray or poke), the
//! eye swapchains and the panel quad out, ended through [`crate::xr::frame_end`].

use std::time::Instant;

use openxr as xr;

use super::pointer::PanelPointer;
use super::report::Observer;
use super::{FAR_M, HeadsetDevice, HeadsetError, NEAR_M, PANEL_PPP};
use crate::app::frame_driver::{FrameEnds, FrameError, PanelDrawing};
use crate::app::live::LiveSession;
use crate::device::xr::{XrFeed, XrSample};
use crate::gpu::commands::Frame;
use crate::gpu::{GpuContext, vk};
use crate::math::Pose;
use crate::render::{FrameDesc, Renderer, SceneBinding};
use crate::ui::UiAction;
use crate::xr::frame_end::{self, FrameLayers};
use crate::xr::input::{InputFrame, XrInput};
use crate::xr::panel_quad::PanelQuad;
use crate::xr::swapchains::{Chain, EyeChains};
use crate::xr::views::{pose_from_xr, render_view};
use crate::xr::{Lifecycle, XrError};

/// The session's Vulkan resources, dropped (GPU idle first) before the XR session.
pub(super) struct Gfx {
    pub egui_renderer: crate::app::panel_gpu::PanelRenderer,
    pub eyes: EyeChains,
    pub quad: Chain,
    pub renderer: Renderer,
    pub binding: SceneBinding,
    pub cmds: Frame,
    pub upload_pool: vk::CommandPool,
    pub ctx: GpuContext,
}

impl Drop for Gfx {
    fn drop(&mut self) {
        let _ = self.ctx.wait_idle();
        crate::gpu::commands::destroy_pool(&self.ctx, self.upload_pool);
    }
}

/// What the frame loop holds between set-up and teardown. Fields drop in order: graphics,
/// input, space and frame stream before the session they belong to, and the Vulkan device
/// ([`Self::_device_owner`]) after the session (the runtime's swapchains live on it).
pub(super) struct XrEnds {
    pub gfx: Gfx,
    pub input: XrInput,
    pub stage: xr::Space,
    pub stream: xr::FrameStream<xr::Vulkan>,
    pub waiter: xr::FrameWaiter,
    pub session: xr::Session<xr::Vulkan>,
    pub lifecycle: Lifecycle,
    pub device: HeadsetDevice,
    /// The `xr-hands`/`xr-controllers` device's input (absent for a haptic arm).
    pub feed: Option<XrFeed>,
    pub panel: PanelQuad,
    pub pointer: PanelPointer,
    pub panel_visible: bool,
    pub world_from_stage: Pose,
    pub observer: Observer,
    /// Frames begun (and ended), counted like the runtime counts xrEndFrame.
    pub frames: u64,
    pub start: Instant,
    /// This frame, from xrWaitFrame.
    pub frame_state: xr::FrameState,
    pub frame_in: InputFrame,
    /// This frame's located eyes (set when the frame is drawn).
    pub views: [xr::View; 2],
    /// Keeps the Vulkan device alive until the XR session is gone: declared last, dropped
    /// last.
    pub _device_owner: GpuContext,
}

impl FrameEnds for XrEnds {
    type Error = HeadsetError;

    fn input(&mut self, session: &mut LiveSession, _dt: f64) -> Result<(), HeadsetError> {
        let time = self.frame_state.predicted_display_time;
        self.frame_in =
            self.input
                .read(&self.session, &self.stage, time, self.lifecycle.focused())?;
        if let Some(f) = &mut self.feed {
            f.publish(sample_for(self.device, &self.frame_in));
            // Contact force → vibration, for two frames so it does not gap between them.
            let period = xr::Duration::from_nanos(
                self.frame_state
                    .predicted_display_period
                    .as_nanos()
                    .max(5_000_000)
                    * 2,
            );
            for (i, v) in f.vibration().iter().enumerate() {
                let amp = if v.stop { 0.0 } else { v.amplitude };
                self.input.vibrate(&self.session, i, amp, period)?;
                if amp > 0.0 {
                    self.observer.vibration.mark(self.frames);
                }
            }
        }
        buttons(&self.frame_in, session, &mut self.panel_visible);
        Ok(())
    }

    fn observe(&mut self, session: &LiveSession) {
        let latest = session.latest();
        let out = &latest.output;
        if out.contacts[..out.n].iter().any(Option::is_some) {
            self.observer.contact.mark(self.frames);
        }
        self.observer.heights(latest.objects());
        self.observer.study(session.model.study.as_ref());
    }

    fn panel_input(
        &mut self,
        _session: &LiveSession,
        dt: f64,
    ) -> Result<Option<egui::RawInput>, HeadsetError> {
        if !(self.frame_state.should_render && self.lifecycle.visible()) {
            return Ok(None);
        }
        let (flags, views) = self
            .session
            .locate_views(
                xr::ViewConfigurationType::PRIMARY_STEREO,
                self.frame_state.predicted_display_time,
                &self.stage,
            )
            .map_err(|e| XrError::Call {
                call: "xrLocateViews",
                result: e,
            })?;
        let ok = flags
            .contains(xr::ViewStateFlags::POSITION_VALID | xr::ViewStateFlags::ORIENTATION_VALID);
        let [left, right] = views.as_slice() else {
            return Ok(None);
        };
        if !ok {
            return Ok(None);
        }
        self.views = [*left, *right];
        let quad = &self.panel;
        let size = egui::vec2(
            quad.pixels[0] as f32 / PANEL_PPP,
            quad.pixels[1] as f32 / PANEL_PPP,
        );
        let mut raw = egui::RawInput {
            screen_rect: Some(egui::Rect::from_min_size(egui::Pos2::ZERO, size)),
            time: Some(self.start.elapsed().as_secs_f64()),
            ..Default::default()
        };
        raw.viewports
            .entry(egui::ViewportId::ROOT)
            .or_default()
            .native_pixels_per_point = Some(PANEL_PPP);
        raw.events = self
            .pointer
            .events(&self.frame_in, quad, self.panel_visible, PANEL_PPP, dt);
        Ok(Some(raw))
    }

    fn on_action(&mut self, action: &UiAction) {
        self.observer.actions.push(action.clone());
    }

    fn upload_panel_textures(
        &mut self,
        delta: &mut egui::TexturesDelta,
    ) -> Result<Vec<egui::TextureId>, FrameError> {
        let g = &mut self.gfx;
        crate::app::panel_gpu::upload_textures(&mut g.egui_renderer, &g.ctx, g.upload_pool, delta)
            .map_err(FrameError::PanelTextures)
    }

    fn binding(&self) -> &SceneBinding {
        &self.gfx.binding
    }

    fn output(
        &mut self,
        _session: &mut LiveSession,
        frame: &FrameDesc,
        panel: PanelDrawing,
    ) -> Result<(), HeadsetError> {
        self.render(frame, panel)?;
        frame_end::end_frame(
            &mut self.stream,
            self.frame_state.predicted_display_time,
            &FrameLayers {
                stage: &self.stage,
                views: &self.views,
                eyes: &self.gfx.eyes,
                panel: self.panel_visible.then_some((&self.gfx.quad, &self.panel)),
                near_far_m: (NEAR_M, FAR_M),
            },
        )?;
        self.observer.eyes = Some(self.views);
        self.observer.rendered_frames += 1;
        Ok(())
    }
}

impl XrEnds {
    /// Renders both eyes (one multiview pass, depth resolved into the depth swapchain) and
    /// the panel into the acquired swapchain images, submits, and releases them.
    fn render(&mut self, frame: &FrameDesc, panel: PanelDrawing) -> Result<(), HeadsetError> {
        let gfx = &mut self.gfx;
        let world_from_stage = self.world_from_stage;
        let eye_views = self.views.map(|v| {
            render_view(
                &pose_from_xr(&v.pose),
                &v.fov,
                &world_from_stage,
                NEAR_M,
                FAR_M,
            )
        });
        gfx.cmds.wait()?;
        gfx.renderer.prepare(frame, &eye_views)?;
        let (colour, depth) = gfx.eyes.acquire()?;
        let cmd = gfx.cmds.begin()?;
        gfx.renderer
            .record_with_depth(cmd, frame, &colour, depth.as_ref())?;
        let quad_view = gfx.quad.acquire()?.view();
        let extent = gfx.quad.extent;
        crate::app::panel_gpu::record_panel(
            &mut gfx.egui_renderer,
            &gfx.ctx,
            cmd,
            quad_view,
            extent,
            crate::app::panel_gpu::QUAD_CLEAR,
            panel.pixels_per_point,
            &panel.primitives,
        )
        .map_err(HeadsetError::Ui)?;
        gfx.cmds.end()?;
        gfx.cmds.submit_recorded(&gfx.ctx)?;
        gfx.eyes.release()?;
        gfx.quad.release()?;
        if !panel.to_free.is_empty() {
            gfx.cmds.wait()?;
            for id in &panel.to_free {
                gfx.egui_renderer
                    .free_texture(*id)
                    .map_err(|e| HeadsetError::Ui(e.to_string()))?;
            }
        }
        Ok(())
    }
}

/// The device's sample from this frame's input (stage frame; the right hand).
fn sample_for(device: HeadsetDevice, input: &InputFrame) -> XrSample {
    let now = crate::device::xr::monotonic_s();
    let right = &input.hands[1];
    match device {
        HeadsetDevice::Hands => match (right.thumb_tip, right.index_tip) {
            (Some(thumb_tip), Some(index_tip)) => XrSample {
                time_s: now,
                tracked: true,
                thumb_tip,
                index_tip,
                grip: right.grip.unwrap_or(Pose::IDENTITY),
                trigger: right.trigger,
            },
            _ => XrSample::untracked(now),
        },
        _ => match right.grip {
            Some(grip) => XrSample {
                time_s: now,
                tracked: true,
                thumb_tip: Pose::IDENTITY,
                index_tip: Pose::IDENTITY,
                grip,
                trigger: right.trigger,
            },
            None => XrSample::untracked(now),
        },
    }
}

/// Controller buttons: record toggles a take, add-sample records one on the selected object,
/// menu shows or hides the panel.
fn buttons(input: &InputFrame, live: &mut LiveSession, panel_visible: &mut bool) {
    let mut actions = Vec::new();
    for h in &input.hands {
        if h.record {
            actions.push(if live.model.recording {
                UiAction::StopRecording
            } else {
                UiAction::StartRecording
            });
        }
        if h.add_sample {
            actions.push(UiAction::AddSample {
                object: live.model.selected_object,
            });
        }
        if h.menu {
            *panel_visible = !*panel_visible;
        }
    }
    if !actions.is_empty() {
        live.apply(actions);
    }
}
