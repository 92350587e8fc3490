//! The headset mode: the live session shown in an OpenXR headset, colocated with the
//! animator's fingers, the panel on a quad layer, review of takes in place.
//!
//! Frame (one thread, the XR frame loop): poll events through the [`Lifecycle`]; wait for
//! the frame; read actions and hand joints at the predicted display time and hand them to
//! the loop's `xr-hands`/`xr-controllers` device (its [`XrFeed`]); turn contact force into
//! controller vibration; pump the live session; run the panel with the aim ray (or a poke of
//! the tracked index tip) as its pointer; render both eyes with the multiview pass into the
//! runtime's 2-layer colour array, resolving depth into its depth array; draw the panel into
//! its quad swapchain; end the frame with a projection layer (depth chained) and the quad.
//! The real-time loop stays on its own thread: this side only reads snapshots and sends
//! commands ([`LiveSession`]), as the desktop window does.
//!
//! Haptic arms (the scripted operator now, Phantom later) keep working here: their device
//! drives the hand and the headset shows it, placed by the colocation calibration.

use std::path::PathBuf;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::Instant;

use openxr as xr;

mod pointer;
mod report;

use pointer::PanelPointer;
use report::pose_array;
pub use report::{EyeReport, HeadsetReport};

use crate::app::live::{LiveOptions, LiveSession};
use crate::app::render_take::{apply_gltf_materials, scene_binding};
use crate::device::HapticDevice;
use crate::device::xr::{XrFeed, XrFingertipDevice, XrGeometry, XrHand, XrSample, XrSource};
use crate::gpu::commands::Frame;
use crate::gpu::recorder::Recorder;
use crate::gpu::{ContextOptions, GpuContext, vk};
use crate::math::Pose;
use crate::render::{FrameDesc, Renderer, RendererOptions, SceneBinding};
use crate::ui::{UiAction, panel};
use crate::xr::input::{InputFrame, XrInput};
use crate::xr::lifecycle::ExitReason;
use crate::xr::panel_quad::PanelQuad;
use crate::xr::swapchains::{Chain, EyeChains, quad_chain};
use crate::xr::views::{pose_from_xr, render_view};
use crate::xr::{Lifecycle, Phase, Step, XrError, XrSystem, XrSystemOptions};

/// Near and far planes of the eyes (also told to the compositor with the depth layer).
const NEAR_M: f32 = 0.02;
const FAR_M: f32 = 10.0;
/// Pixels per egui point on the panel quad (2: crisp text at arm's length).
const PANEL_PPP: f32 = 2.0;

/// Where the fingertips come from in the headset.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum HeadsetDevice {
    /// XR_EXT_hand_tracking: thumb and index tips of the right hand.
    Hands,
    /// The right controller: grip pose, trigger = aperture.
    Controllers,
    /// A haptic arm: the scripted operator (Phantom/HID gimbal later), calibrated.
    Arm,
}

#[derive(Clone, Debug)]
pub struct HeadsetOptions {
    pub live: LiveOptions,
    pub device: HeadsetDevice,
    /// Where the scene's world sits in the stage: world = world_from_stage · stage.
    pub world_from_stage: Pose,
    pub panel: PanelQuad,
    /// Per-eye pixels (default: the runtime's recommendation).
    pub eye_size: Option<(u32, u32)>,
    /// Leave after this many frames (tests, recordings).
    pub exit_after_frames: Option<u64>,
    /// JSON report at exit.
    pub report: Option<PathBuf>,
    /// OpenXR API layers to enable (the loader also reads XR_ENABLE_API_LAYERS).
    pub api_layers: Vec<String>,
}

#[derive(Debug, thiserror::Error)]
pub enum HeadsetError {
    #[error(transparent)]
    Xr(#[from] XrError),
    #[error(transparent)]
    Gpu(#[from] crate::gpu::GpuError),
    #[error(transparent)]
    Render(#[from] crate::render::RenderError),
    #[error(transparent)]
    Demo(#[from] crate::app::demo::DemoError),
    #[error(transparent)]
    Sim(#[from] crate::sim::SimError),
    #[error("panel renderer: {0}")]
    Ui(String),
    #[error("{path}: {why}")]
    Io { path: String, why: String },
}

/// The session's Vulkan resources, dropped (GPU idle first) before the XR session.
struct Gfx {
    egui_renderer: crate::app::panel_gpu::PanelRenderer,
    eyes: EyeChains,
    quad: Chain,
    renderer: Renderer,
    binding: SceneBinding,
    cmds: Frame,
    upload_pool: vk::CommandPool,
    ctx: GpuContext,
}

impl Drop for Gfx {
    fn drop(&mut self) {
        let _ = self.ctx.wait_idle();
        crate::gpu::commands::destroy_pool(&self.ctx, self.upload_pool);
    }
}

/// Opens the headset: instance and system. Separate from [`run`] so `graspxr run` can try
/// it and fall back to the desktop window with the reason.
pub fn probe(api_layers: &[String]) -> Result<XrSystem, XrError> {
    XrSystem::open(&XrSystemOptions {
        layers: api_layers.to_vec(),
    })
}

/// Runs the headset mode until the runtime or the user ends it.
pub fn run(system: XrSystem, opts: HeadsetOptions) -> Result<HeadsetReport, HeadsetError> {
    let start = Instant::now();
    let stop = Arc::new(AtomicBool::new(false));
    {
        let stop = stop.clone();
        // Only one handler per process; a second run in the same process keeps the first.
        let _ = ctrlc::set_handler(move || stop.store(true, Ordering::SeqCst));
    }
    let ctx = crate::xr::vulkan::context(
        &system.instance,
        system.system,
        &ContextOptions::with_user_cache(),
    )?;
    let (session, mut waiter, mut stream) = system.create_session(&ctx)?;
    let spaces = session
        .enumerate_reference_spaces()
        .map_err(|e| XrError::Call {
            call: "xrEnumerateReferenceSpaces",
            result: e,
        })?;
    let space_type = if spaces.contains(&xr::ReferenceSpaceType::STAGE) {
        xr::ReferenceSpaceType::STAGE
    } else {
        log::warn!(
            "the runtime has no STAGE space; using LOCAL (the table then follows the head's start)"
        );
        xr::ReferenceSpaceType::LOCAL
    };
    let stage = session
        .create_reference_space(space_type, xr::Posef::IDENTITY)
        .map_err(|e| XrError::Call {
            call: "xrCreateReferenceSpace",
            result: e,
        })?;
    let mut input = XrInput::new(&system.instance, &session, system.hand_tracking)?;

    // The device and the live session.
    let stage_to_world = opts.world_from_stage;
    let mut feed: Option<XrFeed> = None;
    let mut session_live = match opts.device {
        HeadsetDevice::Arm => LiveSession::start(&opts.live)?,
        HeadsetDevice::Hands | HeadsetDevice::Controllers => {
            if opts.device == HeadsetDevice::Hands && !input.hand_tracking() {
                return Err(XrError::Missing(
                    "XR_EXT_hand_tracking (for --device xr-hands; use xr-controllers)",
                )
                .into());
            }
            let (source, name) = if opts.device == HeadsetDevice::Hands {
                (XrSource::Hands, "xr-hands")
            } else {
                (
                    XrSource::Controllers {
                        hand: XrHand::Right,
                    },
                    "xr-controllers",
                )
            };
            let (device, f) = XrFingertipDevice::new(source, stage_to_world, XrGeometry::default());
            feed = Some(f);
            LiveSession::start_colocated(
                &opts.live,
                Box::new(device) as Box<dyn HapticDevice>,
                name,
            )?
        }
    };
    let mut audio = session_live.contact_audio();

    // Graphics.
    let (w, h) = opts
        .eye_size
        .unwrap_or((system.recommended[0], system.recommended[1]));
    let eye_extent = vk::Extent2D {
        width: w.max(16),
        height: h.max(16),
    };
    let eyes = EyeChains::new(&session, &ctx, eye_extent, system.depth_layer)?;
    let panel = opts.panel;
    let quad = quad_chain(
        &session,
        &ctx,
        vk::Extent2D {
            width: panel.pixels[0],
            height: panel.pixels[1],
        },
    )?;
    let mut renderer = Renderer::new(&ctx, RendererOptions::default())?;
    let world = crate::sim::World::new(&session_live.scene)?;
    let mut binding = scene_binding(&mut renderer, &world, Some(session_live.rig.clone()))?;
    apply_gltf_materials(&mut renderer, &mut binding, &session_live.scene);
    let start_heights: Vec<f64> = (0..world.objects().len())
        .map(|i| world.pose(i).translation.y)
        .collect();
    drop(world);
    let egui_renderer =
        crate::app::panel_gpu::panel_renderer(&ctx, quad.format).map_err(HeadsetError::Ui)?;
    let upload_pool = crate::gpu::commands::create_pool(&ctx)?;
    let cmds = Frame::new(&ctx)?;
    let mut gfx = Gfx {
        egui_renderer,
        eyes,
        quad,
        renderer,
        binding,
        cmds,
        upload_pool,
        ctx: ctx.clone(),
    };

    let mut report = HeadsetReport {
        runtime: system.runtime_name.clone(),
        system: system.system_name.clone(),
        gpu: ctx.info().name.clone(),
        device: session_live.model.status.device.to_string(),
        eye_px: [eye_extent.width, eye_extent.height],
        depth_layer: gfx.eyes.depth.is_some(),
        hand_tracking: input.hand_tracking(),
        panel_px: panel.pixels,
        world_from_stage: pose_array(&stage_to_world),
        object_rise_m: session_live
            .scene
            .objects
            .iter()
            .map(|o| (o.name.clone(), 0.0))
            .collect(),
        ..HeadsetReport::default()
    };
    let mut loop_state = FrameLoop {
        lifecycle: Lifecycle::new(),
        egui: egui::Context::default(),
        frame: FrameDesc::default(),
        pointer: PanelPointer::default(),
        panel_visible: true,
        last: Instant::now(),
        frames: 0,
        start,
        pending: None,
    };
    let mut events = xr::EventDataBuffer::new();
    let result: Result<(), HeadsetError> = (|| {
        loop {
            // Events and the state machine.
            while let Some(event) =
                system
                    .instance
                    .poll_event(&mut events)
                    .map_err(|e| XrError::Call {
                        call: "xrPollEvent",
                        result: e,
                    })?
            {
                use xr::Event;
                let step = match event {
                    Event::SessionStateChanged(e) => {
                        let phase = Phase::from_xr(e.state());
                        report.states.push(phase.name().to_string());
                        log::info!("OpenXR session: {}", phase.name());
                        loop_state.lifecycle.on_state(phase)
                    }
                    Event::InstanceLossPending(_) => loop_state.lifecycle.instance_lost(),
                    Event::InteractionProfileChanged(_) => {
                        report.profiles = input.profiles(&system.instance, &session);
                        Step::Nothing
                    }
                    _ => Step::Nothing,
                };
                match step {
                    Step::Begin => {
                        session
                            .begin(xr::ViewConfigurationType::PRIMARY_STEREO)
                            .map_err(|e| XrError::Call {
                                call: "xrBeginSession",
                                result: e,
                            })?;
                    }
                    Step::End => {
                        session.end().map_err(|e| XrError::Call {
                            call: "xrEndSession",
                            result: e,
                        })?;
                    }
                    Step::RequestExit => {
                        session.request_exit().map_err(|e| XrError::Call {
                            call: "xrRequestExitSession",
                            result: e,
                        })?;
                    }
                    Step::Exit | Step::Nothing => {}
                }
            }
            let limit = opts
                .exit_after_frames
                .is_some_and(|n| loop_state.frames >= n);
            if (stop.load(Ordering::SeqCst) || limit)
                && loop_state.lifecycle.request_exit(ExitReason::App) == Step::RequestExit
            {
                session.request_exit().map_err(|e| XrError::Call {
                    call: "xrRequestExitSession",
                    result: e,
                })?;
            }
            if loop_state.lifecycle.finished().is_some() {
                return Ok(());
            }
            if !loop_state.lifecycle.running() {
                std::thread::sleep(std::time::Duration::from_millis(5));
                continue;
            }

            // One frame.
            let state = waiter.wait().map_err(|e| XrError::Call {
                call: "xrWaitFrame",
                result: e,
            })?;
            stream.begin().map_err(|e| XrError::Call {
                call: "xrBeginFrame",
                result: e,
            })?;
            let time = state.predicted_display_time;
            let now = Instant::now();
            let dt = (now - loop_state.last).as_secs_f64().min(0.1);
            loop_state.last = now;
            let frame_in = input.read(&session, &stage, time, loop_state.lifecycle.focused())?;
            if let Some(f) = &mut feed {
                f.publish(sample_for(opts.device, &frame_in));
                let vib = f.vibration();
                let period = xr::Duration::from_nanos(
                    state.predicted_display_period.as_nanos().max(5_000_000) * 2,
                );
                for (i, v) in vib.iter().enumerate() {
                    let amp = if v.stop { 0.0 } else { v.amplitude };
                    input.vibrate(&session, i, amp, period)?;
                    if amp > 0.0 && report.vibration_frames.last() != Some(&loop_state.frames) {
                        report.vibration_frames.push(loop_state.frames);
                    }
                }
            }
            buttons(&frame_in, &mut session_live, &mut loop_state);
            session_live.pump(dt);
            let shown = *session_live.display_record();
            audio.update(&shown);
            let latest = *session_live.latest();
            let out = &latest.output;
            if out.contacts[..out.n].iter().any(|c| c.is_some()) {
                report.contact_frames.push(loop_state.frames);
            }
            for (i, p) in latest.objects().iter().enumerate() {
                if let (Some(r), Some(h0)) = (report.object_rise_m.get_mut(i), start_heights.get(i))
                {
                    r.1 = r.1.max(p.translation.y - h0);
                }
            }

            let mut layers_done = false;
            if state.should_render && loop_state.lifecycle.visible() {
                let (flags, views) = session
                    .locate_views(xr::ViewConfigurationType::PRIMARY_STEREO, time, &stage)
                    .map_err(|e| XrError::Call {
                        call: "xrLocateViews",
                        result: e,
                    })?;
                let ok = flags.contains(
                    xr::ViewStateFlags::POSITION_VALID | xr::ViewStateFlags::ORIENTATION_VALID,
                );
                if ok && views.len() == 2 {
                    let actions =
                        loop_state.panel(dt, &frame_in, &panel, &mut session_live, &mut gfx)?;
                    for a in &actions {
                        report.ui_actions.push(format!("{a:?}"));
                    }
                    session_live.apply(actions);
                    report.widgets = session_live
                        .model
                        .widget_rects
                        .iter()
                        .map(|(l, r)| (l.clone(), r.map(|v| v * PANEL_PPP)))
                        .collect();
                    loop_state.render(&mut gfx, &mut session_live, &views, stage_to_world)?;
                    crate::xr::frame_end::end_frame(
                        &session,
                        &stage,
                        time,
                        &views,
                        &gfx.eyes,
                        (loop_state.panel_visible).then_some((&gfx.quad, &panel)),
                        (NEAR_M, FAR_M),
                    )?;
                    report.eyes = views
                        .iter()
                        .map(|v| EyeReport {
                            position: [v.pose.position.x, v.pose.position.y, v.pose.position.z],
                            orientation: [
                                v.pose.orientation.x,
                                v.pose.orientation.y,
                                v.pose.orientation.z,
                                v.pose.orientation.w,
                            ],
                            fov: [
                                v.fov.angle_left,
                                v.fov.angle_right,
                                v.fov.angle_up,
                                v.fov.angle_down,
                            ],
                        })
                        .collect();
                    report.rendered_frames += 1;
                    layers_done = true;
                }
            }
            if !layers_done {
                stream
                    .end(time, xr::EnvironmentBlendMode::OPAQUE, &[])
                    .map_err(|e| XrError::Call {
                        call: "xrEndFrame",
                        result: e,
                    })?;
            }
            loop_state.frames += 1;
        }
    })();
    // A lost session (headset unplugged) is an ending, not a failure: calls may return
    // XR_ERROR_SESSION_LOST before LOSS_PENDING is polled (spec §9.3); pick it up.
    let result = match result {
        Err(HeadsetError::Xr(XrError::Call { result: r, .. }))
            if r == xr::sys::Result::ERROR_SESSION_LOST =>
        {
            while let Ok(Some(event)) = system.instance.poll_event(&mut events) {
                if let xr::Event::SessionStateChanged(e) = event {
                    let phase = Phase::from_xr(e.state());
                    report.states.push(phase.name().to_string());
                    loop_state.lifecycle.on_state(phase);
                }
            }
            if loop_state.lifecycle.finished().is_none() {
                report.states.push(Phase::LossPending.name().to_string());
                loop_state.lifecycle.on_state(Phase::LossPending);
            }
            Ok(())
        }
        other => other,
    };
    if let Err(e) = &result {
        log::error!("headset: {e}");
        // An error is an ending too: ask the runtime to stop and walk the session down
        // (empty frames keep it advancing), so the headset returns to its home cleanly.
        if loop_state.lifecycle.request_exit(ExitReason::Error) == Step::RequestExit
            && session.request_exit().is_ok()
        {
            wind_down(
                &system,
                &session,
                &mut waiter,
                &mut stream,
                &mut loop_state.lifecycle,
            );
        }
    }
    // Stop any vibration before leaving; the loop's device zeroes itself on drop.
    for i in 0..2 {
        let _ = input.vibrate(&session, i, 0.0, xr::Duration::MIN_HAPTIC);
    }
    let r = *session_live.latest();
    report.frames = loop_state.frames;
    report.exit = match (loop_state.lifecycle.finished(), &result) {
        (_, Err(e)) => format!("error: {e}"),
        (Some(ExitReason::App), _) => "app".into(),
        (Some(ExitReason::Runtime), _) => "runtime".into(),
        (Some(ExitReason::Lost), _) => "lost".into(),
        (Some(ExitReason::Error), _) => "error".into(),
        (None, _) => "unknown".into(),
    };
    report.validation = Some(ctx.validation_counts());
    report.vibrations_applied = input.vibrations_applied;
    report.vibrations_stopped = input.vibrations_stopped;
    report.thumb_m = r.input.thumb.to_array();
    report.index_m = r.input.index.to_array();
    report.compliant_m = r.output.compliant[..r.output.n]
        .iter()
        .map(|p| p.translation.to_array())
        .collect();
    report.theta_sigma = r.output.theta.fingers[..r.output.n]
        .iter()
        .map(|f| f.sigma)
        .collect();
    report.recording = session_live.model.recording;
    report.loop_rate_hz = session_live.model.status.rate_hz;
    report.last_error = session_live.last_error.clone();
    report.seconds = start.elapsed().as_secs_f64();
    drop(gfx);
    drop(input);
    drop(stage);
    drop(stream);
    drop(waiter);
    drop(session);
    report.xr_messages = system.messages();
    drop(system);
    session_live.stop()?;
    if let Some(path) = &opts.report {
        let json = serde_json::to_string_pretty(&report).unwrap_or_default();
        std::fs::write(path, json).map_err(|e| HeadsetError::Io {
            path: path.display().to_string(),
            why: e.to_string(),
        })?;
    }
    result.map(|_| report)
}

/// Runs empty frames and follows the state machine until the session has ended (bounded:
/// a runtime that never answers must not hang the app).
fn wind_down(
    system: &XrSystem,
    session: &xr::Session<xr::Vulkan>,
    waiter: &mut xr::FrameWaiter,
    stream: &mut xr::FrameStream<xr::Vulkan>,
    lifecycle: &mut Lifecycle,
) {
    let mut events = xr::EventDataBuffer::new();
    let deadline = Instant::now() + std::time::Duration::from_secs(3);
    while lifecycle.finished().is_none() && Instant::now() < deadline {
        while let Ok(Some(event)) = system.instance.poll_event(&mut events) {
            if let xr::Event::SessionStateChanged(e) = event
                && lifecycle.on_state(Phase::from_xr(e.state())) == Step::End
            {
                let _ = session.end();
            }
        }
        if lifecycle.running() {
            if let Ok(state) = waiter.wait()
                && stream.begin().is_ok()
            {
                let _ = stream.end(
                    state.predicted_display_time,
                    xr::EnvironmentBlendMode::OPAQUE,
                    &[],
                );
            }
        } else {
            std::thread::sleep(std::time::Duration::from_millis(5));
        }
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
fn buttons(input: &InputFrame, live: &mut LiveSession, state: &mut FrameLoop) {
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
            state.panel_visible = !state.panel_visible;
        }
    }
    if !actions.is_empty() {
        live.apply(actions);
    }
}

struct FrameLoop {
    lifecycle: Lifecycle,
    egui: egui::Context,
    frame: FrameDesc,
    pointer: PanelPointer,
    panel_visible: bool,
    last: Instant,
    frames: u64,
    start: Instant,
    /// The panel's tessellated drawing and the textures to free after it, from
    /// [`Self::panel`] to [`Self::render`].
    pending: Option<(Vec<egui::ClippedPrimitive>, Vec<egui::TextureId>)>,
}

impl FrameLoop {
    /// Runs the panel for this frame with the aim ray or the index tip as its pointer, and
    /// records its drawing into the quad (submitted with the eyes in [`Self::render`]).
    fn panel(
        &mut self,
        dt: f64,
        input: &InputFrame,
        quad: &PanelQuad,
        live: &mut LiveSession,
        gfx: &mut Gfx,
    ) -> Result<Vec<UiAction>, HeadsetError> {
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
            .events(input, quad, self.panel_visible, PANEL_PPP, dt);
        let mut actions = Vec::new();
        let mut output = self.egui.run_ui(raw, |root| {
            egui::CentralPanel::default().show(root, |ui| {
                egui::ScrollArea::vertical().show(ui, |ui| {
                    actions = panel(ui, &mut live.model);
                    if let Some(e) = &live.last_error {
                        ui.colored_label(egui::Color32::from_rgb(240, 110, 90), e);
                    }
                });
            });
        });
        let primitives = self
            .egui
            .tessellate(std::mem::take(&mut output.shapes), PANEL_PPP);
        let to_free = crate::app::panel_gpu::upload_textures(
            &mut gfx.egui_renderer,
            &gfx.ctx,
            gfx.upload_pool,
            &mut output.textures_delta,
        )
        .map_err(HeadsetError::Ui)?;
        self.pending = Some((primitives, to_free));
        Ok(actions)
    }

    /// Renders both eyes and the panel into the acquired swapchain images and submits.
    fn render(
        &mut self,
        gfx: &mut Gfx,
        live: &mut LiveSession,
        views: &[xr::View],
        world_from_stage: Pose,
    ) -> Result<(), HeadsetError> {
        // Live, or a reviewed take with its ghost reference hand, or takes A and B side
        // by side: whatever the panel shows, built the same way as on the desktop.
        let layers = live.layers();
        self.frame.environment = Some(crate::render::Environment::stage(world_from_stage));
        live.build_frame(&mut self.frame, &gfx.binding, &layers);
        let eye_views: Vec<_> = views
            .iter()
            .map(|v| {
                render_view(
                    &pose_from_xr(&v.pose),
                    &v.fov,
                    &world_from_stage,
                    NEAR_M,
                    FAR_M,
                )
            })
            .collect();
        gfx.cmds.wait()?;
        gfx.renderer.prepare(&self.frame, &eye_views)?;
        let (colour, depth) = gfx.eyes.acquire()?;
        let cmd = gfx.cmds.begin()?;
        gfx.renderer
            .record_with_depth(cmd, &self.frame, &colour, depth.as_ref())?;
        let quad_view = gfx.quad.acquire()?.view();
        let extent = gfx.quad.extent;
        let (primitives, to_free) = self.pending.take().unwrap_or_default();
        {
            let mut rec = Recorder::new(&gfx.ctx, cmd);
            rec.begin_rendering_cleared(extent, quad_view, [0.08, 0.08, 0.09, 0.92]);
        }
        gfx.egui_renderer
            .cmd_draw(cmd, extent, PANEL_PPP, &primitives)
            .map_err(|e| HeadsetError::Ui(e.to_string()))?;
        Recorder::new(&gfx.ctx, cmd).end_rendering();
        gfx.cmds.end()?;
        gfx.cmds.submit_recorded(&gfx.ctx)?;
        gfx.eyes.release()?;
        gfx.quad.release()?;
        if !to_free.is_empty() {
            gfx.cmds.wait()?;
            for id in &to_free {
                gfx.egui_renderer
                    .free_texture(*id)
                    .map_err(|e| HeadsetError::Ui(e.to_string()))?;
            }
        }
        Ok(())
    }
}
