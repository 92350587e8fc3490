//! The desktop window: winit events → mouse device, camera and panel; the frame driver's
//! frame → renderer → swapchain image, with the egui panel drawn over it.
//!
//! The window is one pair of ends of the [`FrameDriver`] (which pumps the session, runs the
//! panel, applies its actions and builds the frame, as for the headset): held keys go to the
//! mouse device, the panel reads the window's pointer, and the frame is rendered (mono
//! straight into the swapchain image; side-by-side stereo as a multiview pass into a
//! 2-layer image blitted into the two halves), the panel drawn over it, and presented. The
//! window never touches the loop's internals: everything goes through [`LiveSession`].

use std::collections::HashSet;
use std::path::PathBuf;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};

use winit::application::ApplicationHandler;
use winit::dpi::PhysicalSize;
use winit::event::{ElementState, MouseButton, MouseScrollDelta, WindowEvent};
use winit::event_loop::{ActiveEventLoop, ControlFlow, EventLoop};
use winit::keyboard::{Key, ModifiersState, NamedKey};
use winit::raw_window_handle::{HasDisplayHandle, HasWindowHandle};
use winit::window::{Fullscreen, Window, WindowId};

use super::orbit::Orbit;
use crate::app::device_choice::start_session;
use crate::app::frame_driver::{FrameDriver, FrameEnds, FrameError, PanelDrawing, PanelLayout};
use crate::app::live::{LiveOptions, LiveSession};
use crate::app::render_take::{apply_gltf_materials, bind_scene};
use crate::device::mouse::{MouseKey, MouseMapper};
use crate::gpu::swapchain::WindowSurface;
use crate::gpu::{ContextOptions, GpuContext, OffscreenTarget, ValidationCounts, vk};
use crate::render::anaglyph_pass::AnaglyphPass;
use crate::render::{Camera, FrameDesc, Renderer, RendererOptions, SceneBinding};
use crate::ui::DisplayMode;

/// Width of the control panel, logical pixels.
pub const PANEL_WIDTH: f32 = 340.0;

#[derive(Clone, Debug)]
pub struct DesktopOptions {
    pub live: LiveOptions,
    pub display: DisplayMode,
    pub fullscreen: bool,
    pub size: (u32, u32),
    /// Write the window's frame number `capture_frame` to this PNG.
    pub capture: Option<PathBuf>,
    pub capture_frame: u64,
    /// Close after this many frames (tests, recordings of the window).
    pub exit_after_frames: Option<u64>,
    /// Write a JSON report at exit (frames, validation counts, final hand state), and
    /// rewrite it every 0.2 s while the window runs.
    pub report: Option<PathBuf>,
    /// The fingertip device when it is more than `live.device` says (a real haptic arm).
    pub fingertips: Option<crate::app::device_choice::Fingertips>,
    /// The arms' configuration, for a real haptic arm.
    pub arms: Option<crate::app::arms::ArmSettings>,
    /// `--record`: a take records from the session's first tick (the panel's Record button
    /// stops it).
    pub record: bool,
}

/// What a desktop run did, for the report file and the exit line.
#[derive(Clone, Debug, Default, serde::Serialize)]
pub struct DesktopReport {
    pub frames: u64,
    pub device: String,
    pub validation: Option<ValidationCounts>,
    pub window_px: [u32; 2],
    pub panel_px: f32,
    pub grasper_m: [f64; 3],
    pub aperture_m: f64,
    pub theta_sigma: Vec<f64>,
    pub contacts: usize,
    pub loop_rate_hz: f64,
    pub seconds: f64,
    pub captured: Option<PathBuf>,
    pub last_error: Option<String>,
    /// Highest rise of each object above its start, metres (the lift tests).
    pub object_rise_m: Vec<(String, f64)>,
    /// Every haptic-arm fault line shown, in order.
    pub arm_faults: Vec<String>,
    /// Labelled panel controls and where they are, window pixels [min x, min y, max x, max y].
    pub widgets: Vec<(String, [f32; 4])>,
}

#[derive(Debug, thiserror::Error)]
pub enum DesktopError {
    #[error(
        "cannot open a window ({0}); set DISPLAY/WAYLAND_DISPLAY to a running display, or run headless (graspxr demo, graspxr render)"
    )]
    NoDisplay(String),
    #[error(transparent)]
    Gpu(#[from] crate::gpu::GpuError),
    #[error(transparent)]
    Render(#[from] crate::render::RenderError),
    #[error(transparent)]
    Demo(#[from] crate::app::demo::DemoError),
    #[error(transparent)]
    Sim(#[from] crate::sim::SimError),
    #[error("egui renderer: {0}")]
    Ui(String),
    #[error("{path}: {why}")]
    Io { path: String, why: String },
}

/// Everything that exists once the window does.
struct Gfx {
    // Drop order: surface and egui renderer before the context's last users.
    egui_renderer: crate::app::panel_gpu::PanelRenderer,
    surface: WindowSurface,
    stereo_target: Option<OffscreenTarget>,
    anaglyph: Option<AnaglyphPass>,
    renderer: Renderer,
    binding: SceneBinding,
    egui: egui_winit::State,
    upload_pool: vk::CommandPool,
    ctx: GpuContext,
    window: Window,
}

/// The window's ends of the [`FrameDriver`]: held keys in, swapchain image out. Made when
/// the window is.
struct WindowEnds {
    gfx: Gfx,
    orbit: Orbit,
    held: HashSet<MouseKey>,
    capture: Option<(PathBuf, u64)>,
    report_path: Option<PathBuf>,
    /// Frames presented.
    frames: u64,
    window_px: [u32; 2],
    panel_px: f32,
    captured: Option<PathBuf>,
    start: Instant,
    /// When the report file was last rewritten (it is refreshed while the window runs).
    report_written: Option<Instant>,
    /// Each object's start height and highest rise above it (the lift tests).
    start_heights: Option<Vec<f64>>,
    rise_m: Vec<f64>,
}

/// How often the report file is refreshed while the window runs, so a driver (a test, a
/// script) can follow the hand and the panel without waiting for the exit.
const REPORT_REFRESH: Duration = Duration::from_millis(200);

struct App {
    opts: DesktopOptions,
    driver: FrameDriver,
    ends: Option<WindowEnds>,
    cursor: Option<(f64, f64)>,
    buttons: HashSet<MouseButton>,
    modifiers: ModifiersState,
    error: Option<DesktopError>,
    start: Instant,
    /// Raised by SIGINT/SIGTERM: close like the close button.
    interrupted: Arc<AtomicBool>,
    /// A real haptic arm's clutch, held with the space bar.
    clutch: Option<crate::device::arm::ClutchKey>,
}

/// Runs the desktop mode until the window closes (or `exit_after_frames`).
pub fn run(opts: DesktopOptions) -> Result<DesktopReport, DesktopError> {
    let event_loop = EventLoop::new().map_err(|e| DesktopError::NoDisplay(e.to_string()))?;
    event_loop.set_control_flow(ControlFlow::Poll);
    let (mut session, _) = start_session(
        &opts.live,
        opts.fingertips.unwrap_or(opts.live.device.into()),
        crate::app::calibrate::default_stage_to_world(),
        opts.arms.as_ref(),
    )?;
    // Ctrl-C / SIGTERM close the window like its close button (arms zeroed first).
    let interrupted = Arc::new(AtomicBool::new(false));
    crate::app::interrupt::subscribe(interrupted.clone());
    session.model.display = opts.display;
    if opts.record {
        session.apply(vec![crate::ui::UiAction::StartRecording]);
    }
    let clutch = session.clutch_key();
    let driver = FrameDriver::new(
        session,
        PanelLayout::RightColumn {
            width: PANEL_WIDTH,
            help: MouseMapper::HELP,
        },
    );
    let mut app = App {
        opts,
        driver,
        ends: None,
        cursor: None,
        buttons: HashSet::new(),
        modifiers: ModifiersState::empty(),
        error: None,
        start: Instant::now(),
        interrupted,
        clutch,
    };
    event_loop
        .run_app(&mut app)
        .map_err(|e| DesktopError::NoDisplay(e.to_string()))?;
    if let Some(e) = app.error.take() {
        return Err(e);
    }
    let App { driver, ends, .. } = app;
    let report = match &ends {
        Some(w) => w.report(&driver.session),
        None => DesktopReport::default(),
    };
    if let Some(path) = &report_path(&ends) {
        write_json(path, &report).map_err(|why| DesktopError::Io {
            path: path.display().to_string(),
            why,
        })?;
    }
    drop(ends);
    driver.session.stop()?;
    Ok(report)
}

fn report_path(ends: &Option<WindowEnds>) -> Option<PathBuf> {
    ends.as_ref().and_then(|w| w.report_path.clone())
}

/// Writes `value` as pretty JSON through a temporary file, so a reader never sees half.
fn write_json(path: &std::path::Path, value: &impl serde::Serialize) -> Result<(), String> {
    let json = serde_json::to_string_pretty(value).map_err(|e| e.to_string())?;
    let tmp = path.with_extension("tmp");
    std::fs::write(&tmp, json)
        .and_then(|_| std::fs::rename(&tmp, path))
        .map_err(|e| e.to_string())
}

impl WindowEnds {
    /// The report as of now.
    fn report(&self, session: &LiveSession) -> DesktopReport {
        let r = session.latest();
        let ppp = self.gfx.egui.egui_ctx().pixels_per_point();
        DesktopReport {
            frames: self.frames,
            device: self.gfx.ctx.info().name.clone(),
            validation: Some(self.gfx.ctx.validation_counts()),
            window_px: self.window_px,
            panel_px: self.panel_px,
            grasper_m: r.output.grasper.pose.translation.to_array(),
            aperture_m: r.output.grasper.aperture,
            theta_sigma: r.output.theta.fingers[..r.output.n]
                .iter()
                .map(|f| f.sigma)
                .collect(),
            contacts: r.output.contacts[..r.output.n].iter().flatten().count(),
            loop_rate_hz: session.model.status.rate_hz,
            seconds: self.start.elapsed().as_secs_f64(),
            captured: self.captured.clone(),
            last_error: session.last_error.clone(),
            object_rise_m: session
                .scene
                .objects
                .iter()
                .map(|o| o.name.clone())
                .zip(self.rise_m.iter().copied().chain(std::iter::repeat(0.0)))
                .collect(),
            arm_faults: session.arm_faults.clone(),
            widgets: session
                .model
                .widget_rects
                .iter()
                .map(|(l, r)| (l.clone(), r.map(|v| v * ppp)))
                .collect(),
        }
    }

    /// Rewrites the report file (when one was asked for); a failure shows on the panel.
    fn write_report(&mut self, session: &mut LiveSession) {
        let Some(path) = self.report_path.clone() else {
            return;
        };
        self.report_written = Some(Instant::now());
        if let Err(e) = write_json(&path, &self.report(session)) {
            session.last_error = Some(format!("{}: {e}", path.display()));
        }
    }

    fn recreate_surface(&mut self) -> Result<(), DesktopError> {
        let size = self.gfx.window.inner_size();
        self.gfx.surface.recreate(vk::Extent2D {
            width: size.width,
            height: size.height,
        })?;
        Ok(())
    }

    /// Frees the panel textures egui dropped, once the GPU is done with the frame.
    fn free_textures(&mut self, to_free: &[egui::TextureId]) -> Result<(), DesktopError> {
        if to_free.is_empty() {
            return Ok(());
        }
        self.gfx.surface.wait()?;
        for id in to_free {
            self.gfx
                .egui_renderer
                .free_texture(*id)
                .map_err(|e| DesktopError::Ui(e.to_string()))?;
        }
        Ok(())
    }
}

impl FrameEnds for WindowEnds {
    type Error = DesktopError;

    fn input(&mut self, session: &mut LiveSession, dt: f64) -> Result<(), DesktopError> {
        let r = session.latest();
        let poses = &r.objects[..r.object_count];
        let h0 = self
            .start_heights
            .get_or_insert_with(|| poses.iter().map(|p| p.translation.y).collect());
        self.rise_m.resize(h0.len(), 0.0);
        for ((rise, h), p) in self.rise_m.iter_mut().zip(h0.iter()).zip(poses) {
            *rise = rise.max(p.translation.y - h);
        }
        if let Some(m) = session.mouse() {
            for &k in &self.held {
                m.key(k, dt);
            }
        }
        session.send_mouse();
        Ok(())
    }

    fn panel_input(
        &mut self,
        _session: &LiveSession,
        _dt: f64,
    ) -> Result<Option<egui::RawInput>, DesktopError> {
        Ok(Some(self.gfx.egui.take_egui_input(&self.gfx.window)))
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
        session: &mut LiveSession,
        frame: &FrameDesc,
        panel: PanelDrawing,
    ) -> Result<(), DesktopError> {
        let PanelDrawing {
            primitives,
            to_free,
            pixels_per_point: ppp,
            platform_output,
        } = panel;
        let g = &mut self.gfx;
        g.egui.handle_platform_output(&g.window, platform_output);
        let (eye, target, up) = self.orbit.look_at();
        let camera = Camera {
            eye,
            target,
            up,
            fov_y_deg: self.orbit.fov_y_deg as f32,
            ..Camera::default()
        };

        let Some((cmd, acquired)) = g.surface.begin_frame()? else {
            self.recreate_surface()?;
            return self.free_textures(&to_free);
        };
        let extent = acquired.target.extent;
        // The 3D view spans the window left of the panel.
        let panel_px = (PANEL_WIDTH * ppp).round() as u32;
        let view_w = extent.width.saturating_sub(panel_px).max(1);
        let display = session.model.display;
        match display {
            DisplayMode::SideBySide | DisplayMode::Anaglyph => {
                let eye_extent = vk::Extent2D {
                    width: if display == DisplayMode::SideBySide {
                        (view_w / 2).max(1)
                    } else {
                        view_w
                    },
                    height: extent.height,
                };
                let fits = g
                    .stereo_target
                    .as_ref()
                    .is_some_and(|t| t.extent() == eye_extent);
                if !fits {
                    g.stereo_target = Some(OffscreenTarget::new(
                        &g.ctx,
                        eye_extent.width,
                        eye_extent.height,
                        2,
                    )?);
                }
                let st = g.stereo_target.as_ref().expect("made above");
                let views = Renderer::views_for(&camera, eye_extent, true);
                g.renderer.prepare(frame, &views)?;
                let mut dst = acquired;
                dst.target.extent.width = view_w;
                if display == DisplayMode::SideBySide {
                    g.renderer.record(cmd, frame, &st.target())?;
                    g.surface.record_side_by_side(cmd, &st.target(), &dst);
                } else {
                    // Full-width eyes for the composite (the pair is overlaid, not tiled).
                    let mut eyes = st.target();
                    eyes.final_layout = vk::ImageLayout::SHADER_READ_ONLY_OPTIMAL;
                    g.renderer.record(cmd, frame, &eyes)?;
                    if g.anaglyph.is_none() {
                        g.anaglyph = Some(AnaglyphPass::new(&g.ctx, g.surface.format())?);
                    }
                    let pass = g.anaglyph.as_mut().expect("made above");
                    pass.record(&g.ctx, cmd, &eyes, &dst.target);
                }
            }
            DisplayMode::Mono => {
                let mut target = acquired.target;
                target.extent.width = view_w;
                let views = Renderer::views_for(&camera, target.extent, false);
                g.renderer.prepare(frame, &views)?;
                g.renderer.record(cmd, frame, &target)?;
            }
        }
        g.surface.begin_overlay(cmd, &acquired);
        g.egui_renderer
            .cmd_draw(cmd, extent, ppp, &primitives)
            .map_err(|e| DesktopError::Ui(e.to_string()))?;
        g.surface.end_overlay(cmd);
        let capture_now = self
            .capture
            .as_ref()
            .is_some_and(|(_, n)| self.frames == *n);
        if capture_now {
            g.surface.capture_next();
        }
        if !g.surface.finish_frame(&g.ctx, cmd)? {
            self.recreate_surface()?;
        }
        self.free_textures(&to_free)?;
        self.window_px = [extent.width, extent.height];
        self.panel_px = panel_px as f32;
        if capture_now
            && let Some((path, _)) = self.capture.clone()
            && let Some((w, h, px)) = self.gfx.surface.take_capture()?
        {
            crate::render::output::write_png(&path, w, h, &px).map_err(|e| DesktopError::Io {
                path: path.display().to_string(),
                why: e.to_string(),
            })?;
            self.captured = Some(path);
            // A report as of the capture, so a driver (test, script) can aim at the panel
            // while the window keeps running; the final one replaces it at exit.
            self.write_report(session);
        } else if self
            .report_written
            .is_none_or(|t| t.elapsed() >= REPORT_REFRESH)
        {
            self.write_report(session);
        }
        self.frames += 1;
        Ok(())
    }
}

impl App {
    fn create_gfx(&mut self, event_loop: &ActiveEventLoop) -> Result<Gfx, DesktopError> {
        let (w, h) = self.opts.size;
        let mut attrs = Window::default_attributes()
            .with_title("graspxr")
            .with_inner_size(PhysicalSize::new(w, h));
        if self.opts.fullscreen {
            attrs = attrs.with_fullscreen(Some(Fullscreen::Borderless(None)));
        }
        let window = event_loop
            .create_window(attrs)
            .map_err(|e| DesktopError::NoDisplay(e.to_string()))?;
        let display = window
            .display_handle()
            .map_err(|e| DesktopError::NoDisplay(e.to_string()))?
            .as_raw();
        let handle = window
            .window_handle()
            .map_err(|e| DesktopError::NoDisplay(e.to_string()))?
            .as_raw();
        let ctx = GpuContext::new(&ContextOptions {
            window_display: Some(display),
            ..ContextOptions::with_user_cache()
        })?;
        let size = window.inner_size();
        let surface = WindowSurface::new(
            &ctx,
            display,
            handle,
            vk::Extent2D {
                width: size.width.max(1),
                height: size.height.max(1),
            },
        )?;
        let mut renderer = Renderer::new(&ctx, RendererOptions::default())?;
        let s = &self.driver.session;
        let rig = Some(s.rig.clone());
        let mut binding = bind_scene(&mut renderer, &s.scene, &s.assets, s.proxy_radius, rig)?;
        apply_gltf_materials(&mut renderer, &mut binding, &s.scene);
        let egui_renderer = crate::app::panel_gpu::panel_renderer(&ctx, surface.format())
            .map_err(DesktopError::Ui)?;
        let upload_pool = crate::gpu::commands::create_pool(&ctx)?;
        let egui = egui_winit::State::new(
            self.driver.egui().clone(),
            egui::ViewportId::ROOT,
            &window,
            Some(window.scale_factor() as f32),
            None,
            None,
        );
        Ok(Gfx {
            egui_renderer,
            surface,
            stereo_target: None,
            anaglyph: None,
            renderer,
            binding,
            egui,
            upload_pool,
            ctx,
            window,
        })
    }

    /// Pixel height of the 3D view (the mouse mapping's scale).
    fn view_height(&self) -> f64 {
        self.ends
            .as_ref()
            .map_or(600.0, |w| w.gfx.window.inner_size().height.max(1) as f64)
    }

    fn over_panel(&self, x: f64) -> bool {
        let Some(w) = &self.ends else {
            return false;
        };
        let scale = w.gfx.window.scale_factor();
        let width = w.gfx.window.inner_size().width as f64;
        x > width - PANEL_WIDTH as f64 * scale
    }

    fn key(&mut self, key: &Key, pressed: bool) {
        // Space holds a haptic arm's clutch (indexing): the arms move freely at zero force.
        if let (Key::Named(NamedKey::Space), Some(c)) = (key, &self.clutch) {
            c.set(pressed);
        }
        let k = match key {
            Key::Character(c) => match c.as_str() {
                "a" | "A" => Some(MouseKey::Open),
                "z" | "Z" => Some(MouseKey::Close),
                "q" | "Q" => Some(MouseKey::RollLeft),
                "e" | "E" => Some(MouseKey::RollRight),
                _ => None,
            },
            _ => None,
        };
        if let (Some(k), Some(w)) = (k, &mut self.ends) {
            if pressed {
                w.held.insert(k);
            } else {
                w.held.remove(&k);
            }
        }
    }
}

impl ApplicationHandler for App {
    fn resumed(&mut self, event_loop: &ActiveEventLoop) {
        if self.ends.is_some() {
            return;
        }
        match self.create_gfx(event_loop) {
            Ok(gfx) => {
                self.ends = Some(WindowEnds {
                    gfx,
                    orbit: Orbit::default(),
                    held: HashSet::new(),
                    capture: self
                        .opts
                        .capture
                        .clone()
                        .map(|p| (p, self.opts.capture_frame)),
                    report_path: self.opts.report.clone(),
                    frames: 0,
                    window_px: [0, 0],
                    panel_px: 0.0,
                    captured: None,
                    start: self.start,
                    report_written: None,
                    start_heights: None,
                    rise_m: Vec::new(),
                })
            }
            Err(e) => {
                self.error = Some(e);
                event_loop.exit();
            }
        }
    }

    fn window_event(&mut self, event_loop: &ActiveEventLoop, _id: WindowId, event: WindowEvent) {
        if !matches!(event, WindowEvent::RedrawRequested) {
            log::trace!("window event {event:?}");
        }
        let consumed = match &mut self.ends {
            Some(w) => w.gfx.egui.on_window_event(&w.gfx.window, &event).consumed,
            None => false,
        };
        match event {
            WindowEvent::CloseRequested => event_loop.exit(),
            WindowEvent::Resized(size) => {
                if let Some(w) = &mut self.ends
                    && let Err(e) = w.gfx.surface.recreate(vk::Extent2D {
                        width: size.width,
                        height: size.height,
                    })
                {
                    self.error = Some(e.into());
                    event_loop.exit();
                }
            }
            WindowEvent::ModifiersChanged(m) => self.modifiers = m.state(),
            WindowEvent::KeyboardInput { event, .. } if !consumed => {
                let pressed = event.state == ElementState::Pressed;
                if pressed && event.logical_key == Key::Named(NamedKey::Escape) {
                    event_loop.exit();
                }
                if pressed
                    && event.logical_key == Key::Named(NamedKey::F11)
                    && let Some(w) = &self.ends
                {
                    let full = w.gfx.window.fullscreen().is_some();
                    w.gfx
                        .window
                        .set_fullscreen((!full).then_some(Fullscreen::Borderless(None)));
                }
                self.key(&event.logical_key, pressed);
            }
            WindowEvent::MouseInput { state, button, .. } => {
                let over = self.cursor.is_some_and(|(x, _)| self.over_panel(x));
                if state == ElementState::Pressed && !consumed && !over {
                    self.buttons.insert(button);
                } else if state == ElementState::Released {
                    self.buttons.remove(&button);
                }
            }
            WindowEvent::CursorMoved { position, .. } => {
                let (x, y) = (position.x, position.y);
                if let Some((px, py)) = self.cursor {
                    let (dx, dy) = (x - px, y - py);
                    let h = self.view_height();
                    if let Some(w) = &mut self.ends {
                        if self.buttons.contains(&MouseButton::Left) {
                            let basis = w.orbit.view_basis(h);
                            if let Some(m) = self.driver.session.mouse() {
                                m.drag(&basis, dx, dy);
                            }
                        } else if self.buttons.contains(&MouseButton::Right) {
                            w.orbit.orbit(dx, dy);
                        } else if self.buttons.contains(&MouseButton::Middle) {
                            w.orbit.pan(dx, dy, h);
                        }
                    }
                }
                self.cursor = Some((x, y));
            }
            WindowEvent::MouseWheel { delta, .. } if !consumed => {
                let lines = match delta {
                    MouseScrollDelta::LineDelta(_, y) => y as f64,
                    MouseScrollDelta::PixelDelta(p) => p.y / 40.0,
                };
                let h = self.view_height();
                if let Some(w) = &mut self.ends {
                    if self.modifiers.control_key() {
                        w.orbit.zoom(lines);
                    } else {
                        let basis = w.orbit.view_basis(h);
                        if let Some(m) = self.driver.session.mouse() {
                            m.wheel(&basis, lines);
                        }
                    }
                }
            }
            WindowEvent::RedrawRequested => {
                let Some(w) = &mut self.ends else {
                    return;
                };
                if let Err(e) = self.driver.frame(w) {
                    self.error = Some(e);
                    event_loop.exit();
                }
                if self.opts.exit_after_frames.is_some_and(|n| w.frames >= n) {
                    event_loop.exit();
                }
            }
            _ => {}
        }
    }

    fn about_to_wait(&mut self, event_loop: &ActiveEventLoop) {
        if self.interrupted.load(Ordering::SeqCst) {
            event_loop.exit();
            return;
        }
        if let Some(w) = &self.ends {
            w.gfx.window.request_redraw();
        }
    }
}

impl Drop for Gfx {
    fn drop(&mut self) {
        let _ = self.ctx.wait_idle();
        crate::gpu::commands::destroy_pool(&self.ctx, self.upload_pool);
    }
}

impl From<FrameError> for DesktopError {
    fn from(e: FrameError) -> Self {
        DesktopError::Ui(e.to_string())
    }
}
