//! The headset mode: the live session shown in an OpenXR headset, colocated with the
//! animator's fingers, the panel on a quad layer, review of takes in place.
//!
//! A run is set-up ([`Headset::open`]: session, spaces, input, the device and the live
//! session, swapchains and renderer), the frame loop ([`Headset::frames`]) and teardown
//! ([`Headset::close`]: the session walked down on every way out, vibration stopped, the
//! report written).
//!
//! Frame (one thread, the XR frame loop): poll events through the [`Lifecycle`]; wait for
//! the frame; then the [`FrameDriver`] runs the same steps as for the desktop window with
//! the headset's ends ([`ends::XrEnds`]): read actions and hand joints at the predicted
//! display time and hand them to the loop's `xr-hands`/`xr-controllers` device (its
//! [`XrFeed`]), turn contact force into controller vibration; pump the live session; run
//! the panel with the aim ray (or a poke of the tracked index tip) as its pointer; render
//! both eyes with the multiview pass into the runtime's 2-layer colour array, resolving
//! depth into its depth array; draw the panel into its quad swapchain; end the frame with a
//! projection layer (depth chained) and the quad. The real-time loop stays on its own
//! thread: this side only reads snapshots and sends commands ([`LiveSession`]).
//!
//! Haptic arms (the scripted operator now, Phantom later) keep working here: their device
//! drives the hand and the headset shows it, placed by the colocation calibration.

use std::path::PathBuf;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::Instant;

use openxr as xr;

mod ends;
mod pointer;
mod report;

use ends::{Gfx, XrEnds};
use pointer::PanelPointer;
pub use report::{ACTION_CAP, EyeReport, HeadsetReport, LIST_CAP};
use report::{Observer, pose_array};

use crate::app::device_choice::start_session;
use crate::app::frame_driver::{FrameDriver, FrameError, PanelLayout};
use crate::app::live::{LiveOptions, LiveSession};
use crate::app::render_take::{apply_gltf_materials, bind_scene};
use crate::device::xr::XrFeed;
use crate::gpu::commands::Frame;
use crate::gpu::{ContextOptions, vk};
use crate::math::Pose;
use crate::render::{Renderer, RendererOptions};
use crate::xr::input::{InputFrame, XrInput};
use crate::xr::lifecycle::ExitReason;
use crate::xr::panel_quad::PanelQuad;
use crate::xr::swapchains::{EyeChains, quad_chain};
use crate::xr::{
    Lifecycle, Phase, Step, XrError, XrResultExt, XrSystem, XrSystemOptions, frame_end,
};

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
    /// The fingertip device when it is more than `device` says (a real haptic arm).
    pub fingertips: Option<crate::app::device_choice::Fingertips>,
    /// The arms' configuration, for a real haptic arm.
    pub arms: Option<crate::app::arms::ArmSettings>,
    /// `--record`: a take records from the session's first tick, before the headset shows
    /// anything (the record button stops it).
    pub record: bool,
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

impl From<FrameError> for HeadsetError {
    fn from(e: FrameError) -> Self {
        HeadsetError::Ui(e.to_string())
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
    let mut headset = Headset::open(system, &opts)?;
    let result = headset.frames(opts.exit_after_frames);
    headset.close(result, opts.report.as_deref())
}

/// A running headset session: what set-up made, for the frame loop and teardown.
struct Headset {
    driver: FrameDriver,
    ends: XrEnds,
    system: XrSystem,
    events: xr::EventDataBuffer,
    /// Ctrl-C asks to leave.
    stop: Arc<AtomicBool>,
    /// What is known at set-up; the rest is filled at teardown.
    report: HeadsetReport,
}

impl Headset {
    /// Session, stage space, input, the device and the live session, swapchains, renderer.
    fn open(system: XrSystem, opts: &HeadsetOptions) -> Result<Self, HeadsetError> {
        let start = Instant::now();
        let stop = Arc::new(AtomicBool::new(false));
        // Ctrl-C / SIGTERM: the process's one handler (it zeroes haptic arms first).
        crate::app::interrupt::subscribe(stop.clone());
        let ctx = crate::xr::vulkan::context(
            &system.instance,
            system.system,
            &ContextOptions::with_user_cache(),
        )?;
        let (session, waiter, stream) = system.create_session(&ctx)?;
        let spaces = session
            .enumerate_reference_spaces()
            .call("xrEnumerateReferenceSpaces")?;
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
            .call("xrCreateReferenceSpace")?;
        let input = XrInput::new(&system.instance, &session, system.hand_tracking)?;
        if opts.device == HeadsetDevice::Hands && !input.hand_tracking() {
            return Err(XrError::Missing(
                "XR_EXT_hand_tracking (for --device xr-hands; use xr-controllers)",
            )
            .into());
        }

        // The device and the live session.
        let (mut live, feed): (LiveSession, Option<XrFeed>) = start_session(
            &opts.live,
            opts.fingertips.unwrap_or(opts.device.into()),
            opts.world_from_stage,
            opts.arms.as_ref(),
        )?;
        if opts.record {
            live.apply(vec![crate::ui::UiAction::StartRecording]);
        }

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
        let rig = Some(live.rig.clone());
        let mut binding = bind_scene(
            &mut renderer,
            &live.scene,
            &live.assets,
            live.proxy_radius,
            rig,
        )?;
        apply_gltf_materials(&mut renderer, &mut binding, &live.scene);
        let start_heights: Vec<f64> = (live.scene.objects.iter())
            .map(|o| o.pose.translation.y)
            .collect();
        let egui_renderer =
            crate::app::panel_gpu::panel_renderer(&ctx, quad.format).map_err(HeadsetError::Ui)?;
        let upload_pool = crate::gpu::commands::create_pool(&ctx)?;
        let cmds = Frame::new(&ctx)?;
        let gfx = Gfx {
            egui_renderer,
            eyes,
            quad,
            renderer,
            binding,
            cmds,
            upload_pool,
            ctx: ctx.clone(),
        };

        let report = HeadsetReport {
            runtime: system.runtime_name.clone(),
            system: system.system_name.clone(),
            gpu: ctx.info().name.clone(),
            device: live.model.status.device.to_string(),
            eye_px: [eye_extent.width, eye_extent.height],
            depth_layer: gfx.eyes.depth.is_some(),
            hand_tracking: input.hand_tracking(),
            panel_px: panel.pixels,
            world_from_stage: pose_array(&opts.world_from_stage),
            ..HeadsetReport::default()
        };
        let ends = XrEnds {
            gfx,
            input,
            stage,
            stream,
            waiter,
            session,
            lifecycle: Lifecycle::new(),
            device: opts.device,
            feed,
            panel,
            pointer: PanelPointer::default(),
            panel_visible: true,
            world_from_stage: opts.world_from_stage,
            observer: Observer::new(start_heights),
            frames: 0,
            start,
            frame_state: xr::FrameState {
                predicted_display_time: xr::Time::from_nanos(0),
                predicted_display_period: xr::Duration::from_nanos(0),
                should_render: false,
            },
            frame_in: InputFrame::default(),
            views: [xr::View::default(); 2],
            _device_owner: ctx,
        };
        // The headset gives the scene a place: a table of real size on the stage floor, in a
        // room (render::environment), so the user has scale and presence.
        let mut driver = FrameDriver::new(live, PanelLayout::Full);
        driver.set_environment(Some(crate::render::Environment::stage(
            opts.world_from_stage,
        )));
        Ok(Self {
            driver,
            ends,
            system,
            events: xr::EventDataBuffer::new(),
            stop,
            report,
        })
    }

    /// The frame loop: events and the state machine, then one frame while the session runs,
    /// until the session has ended.
    fn frames(&mut self, exit_after_frames: Option<u64>) -> Result<(), HeadsetError> {
        loop {
            self.poll_events()?;
            let ends = &mut self.ends;
            let limit = exit_after_frames.is_some_and(|n| ends.frames >= n);
            if (self.stop.load(Ordering::SeqCst) || limit)
                && ends.lifecycle.request_exit(ExitReason::App) == Step::RequestExit
            {
                ends.session.request_exit().call("xrRequestExitSession")?;
            }
            if ends.lifecycle.finished().is_some() {
                return Ok(());
            }
            if !ends.lifecycle.running() {
                std::thread::sleep(std::time::Duration::from_millis(5));
                continue;
            }
            self.frame()?;
        }
    }

    /// Session state changes (and what each asks of the app), loss, profile changes.
    fn poll_events(&mut self) -> Result<(), HeadsetError> {
        let ends = &mut self.ends;
        while let Some(event) = self
            .system
            .instance
            .poll_event(&mut self.events)
            .call("xrPollEvent")?
        {
            use xr::Event;
            let step = match event {
                Event::SessionStateChanged(e) => {
                    let phase = Phase::from_xr(e.state());
                    ends.observer.states.push(phase);
                    log::info!("OpenXR session: {}", phase.name());
                    ends.lifecycle.on_state(phase)
                }
                Event::InstanceLossPending(_) => ends.lifecycle.instance_lost(),
                Event::InteractionProfileChanged(_) => {
                    self.report.profiles =
                        ends.input.profiles(&self.system.instance, &ends.session);
                    Step::Nothing
                }
                _ => Step::Nothing,
            };
            match step {
                Step::Begin => {
                    ends.session
                        .begin(xr::ViewConfigurationType::PRIMARY_STEREO)
                        .call("xrBeginSession")?;
                }
                Step::End => {
                    ends.session.end().call("xrEndSession")?;
                }
                Step::RequestExit => {
                    ends.session.request_exit().call("xrRequestExitSession")?;
                }
                Step::Exit | Step::Nothing => {}
            }
        }
        Ok(())
    }

    /// One frame: wait, begin, the driver's steps through the headset's ends (which end a
    /// drawn frame with its layers), or an empty end when nothing is shown.
    fn frame(&mut self) -> Result<(), HeadsetError> {
        let ends = &mut self.ends;
        ends.frame_state = ends.waiter.wait().call("xrWaitFrame")?;
        ends.stream.begin().call("xrBeginFrame")?;
        if !self.driver.frame(ends)? {
            frame_end::end_empty(&mut ends.stream, ends.frame_state.predicted_display_time)?;
        }
        ends.frames += 1;
        Ok(())
    }

    /// Every way out ends here: a lost session is an ending, an error walks the session
    /// down first; vibration stops, the report is completed and written, the live session
    /// stops after the XR objects are gone.
    fn close(
        self,
        result: Result<(), HeadsetError>,
        report_path: Option<&std::path::Path>,
    ) -> Result<HeadsetReport, HeadsetError> {
        let Headset {
            driver,
            mut ends,
            system,
            mut events,
            mut report,
            ..
        } = self;
        // A lost session (headset unplugged) is an ending, not a failure: calls may return
        // XR_ERROR_SESSION_LOST before LOSS_PENDING is polled (spec §9.3); pick it up.
        let result = match result {
            Err(HeadsetError::Xr(XrError::Call { result: r, .. }))
                if r == xr::sys::Result::ERROR_SESSION_LOST =>
            {
                while let Ok(Some(event)) = system.instance.poll_event(&mut events) {
                    if let xr::Event::SessionStateChanged(e) = event {
                        let phase = Phase::from_xr(e.state());
                        ends.observer.states.push(phase);
                        ends.lifecycle.on_state(phase);
                    }
                }
                if ends.lifecycle.finished().is_none() {
                    ends.observer.states.push(Phase::LossPending);
                    ends.lifecycle.on_state(Phase::LossPending);
                }
                Ok(())
            }
            other => other,
        };
        if let Err(e) = &result {
            log::error!("headset: {e}");
            // An error is an ending too: ask the runtime to stop and walk the session down
            // (empty frames keep it advancing), so the headset returns to its home cleanly.
            if ends.lifecycle.request_exit(ExitReason::Error) == Step::RequestExit
                && ends.session.request_exit().is_ok()
            {
                wind_down(&system, &mut ends);
            }
        }
        // Stop any vibration before leaving; the loop's device zeroes itself on drop.
        for i in 0..2 {
            let _ = ends
                .input
                .vibrate(&ends.session, i, 0.0, xr::Duration::MIN_HAPTIC);
        }
        let live = &driver.session;
        let r = live.latest();
        report.frames = ends.frames;
        report.exit = match (ends.lifecycle.finished(), &result) {
            (_, Err(e)) => format!("error: {e}"),
            (Some(ExitReason::App), _) => "app".into(),
            (Some(ExitReason::Runtime), _) => "runtime".into(),
            (Some(ExitReason::Lost), _) => "lost".into(),
            (Some(ExitReason::Error), _) => "error".into(),
            (None, _) => "unknown".into(),
        };
        report.validation = Some(ends.gfx.ctx.validation_counts());
        report.vibrations_applied = ends.input.vibrations_applied;
        report.vibrations_stopped = ends.input.vibrations_stopped;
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
        report.recording = live.model.recording;
        report.loop_rate_hz = live.model.status.rate_hz;
        report.last_error = live.last_error.clone();
        report.arm_faults = live.arm_faults.clone();
        report.widgets = live
            .model
            .widget_rects
            .iter()
            .map(|(l, r)| (l.clone(), r.map(|v| v * PANEL_PPP)))
            .collect();
        let names: Vec<String> = live.scene.objects.iter().map(|o| o.name.clone()).collect();
        ends.observer.fill(&mut report, &names);
        report.seconds = ends.start.elapsed().as_secs_f64();
        // Graphics, input, space, stream and session, then the instance.
        drop(ends);
        report.xr_messages = system.messages();
        drop(system);
        driver.session.stop()?;
        if let Some(path) = report_path {
            let json = serde_json::to_string_pretty(&report).unwrap_or_default();
            std::fs::write(path, json).map_err(|e| HeadsetError::Io {
                path: path.display().to_string(),
                why: e.to_string(),
            })?;
        }
        result.map(|_| report)
    }
}

/// Runs empty frames and follows the state machine until the session has ended (bounded:
/// a runtime that never answers must not hang the app).
fn wind_down(system: &XrSystem, ends: &mut XrEnds) {
    let mut events = xr::EventDataBuffer::new();
    let deadline = Instant::now() + std::time::Duration::from_secs(3);
    while ends.lifecycle.finished().is_none() && Instant::now() < deadline {
        while let Ok(Some(event)) = system.instance.poll_event(&mut events) {
            if let xr::Event::SessionStateChanged(e) = event
                && ends.lifecycle.on_state(Phase::from_xr(e.state())) == Step::End
            {
                let _ = ends.session.end();
            }
        }
        if ends.lifecycle.running() {
            if let Ok(state) = ends.waiter.wait()
                && ends.stream.begin().is_ok()
            {
                let _ = frame_end::end_empty(&mut ends.stream, state.predicted_display_time);
            }
        } else {
            std::thread::sleep(std::time::Duration::from_millis(5));
        }
    }
}
