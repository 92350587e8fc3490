//! The desktop window: winit events → mouse device, camera and panel; the live session's
//! snapshot → renderer → swapchain image, with the egui panel drawn over it.
//!
//! Frame: pump the session (newest snapshot, stats), run the panel and apply its actions,
//! build the frame with [`LiveSession::build_frame`] (IK for every hand drawn), render it
//! (mono straight into the swapchain image; side-by-side stereo as a multiview pass into a
//! 2-layer image blitted into the two halves), draw the panel, present. The window never
//! touches the loop's internals: everything goes through [`LiveSession`].

use std::collections::HashSet;
use std::path::PathBuf;
use std::time::Instant;

use winit::application::ApplicationHandler;
use winit::dpi::PhysicalSize;
use winit::event::{ElementState, MouseButton, MouseScrollDelta, WindowEvent};
use winit::event_loop::{ActiveEventLoop, ControlFlow, EventLoop};
use winit::keyboard::{Key, ModifiersState, NamedKey};
use winit::raw_window_handle::{HasDisplayHandle, HasWindowHandle};
use winit::window::{Fullscreen, Window, WindowId};

use super::orbit::Orbit;
use crate::app::live::{LiveOptions, LiveSession};
use crate::app::render_take::{apply_gltf_materials, scene_binding};
use crate::device::mouse::{MouseKey, MouseMapper};
use crate::gpu::swapchain::WindowSurface;
use crate::gpu::{ContextOptions, GpuContext, OffscreenTarget, ValidationCounts, vk};
use crate::render::anaglyph_pass::AnaglyphPass;
use crate::render::{Camera, FrameDesc, Renderer, RendererOptions, SceneBinding};
use crate::ui::{DisplayMode, panel};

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
    /// Write a JSON report at exit (frames, validation counts, final hand state).
    pub report: Option<PathBuf>,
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

struct App {
    opts: DesktopOptions,
    session: LiveSession,
    /// Contact clicks and friction per finger on the sound card (silent, after one warning,
    /// without one), fed the displayed record each frame.
    audio: crate::audio::ContactAudio,
    gfx: Option<Gfx>,
    orbit: Orbit,
    frame: FrameDesc,
    frames: u64,
    last: Instant,
    start: Instant,
    cursor: Option<(f64, f64)>,
    buttons: HashSet<MouseButton>,
    modifiers: ModifiersState,
    held: HashSet<MouseKey>,
    error: Option<DesktopError>,
    report: DesktopReport,
}

/// Runs the desktop mode until the window closes (or `exit_after_frames`).
pub fn run(opts: DesktopOptions) -> Result<DesktopReport, DesktopError> {
    let event_loop = EventLoop::new().map_err(|e| DesktopError::NoDisplay(e.to_string()))?;
    event_loop.set_control_flow(ControlFlow::Poll);
    let mut session = LiveSession::start(&opts.live)?;
    session.model.display = opts.display;
    let audio = session.contact_audio();
    let mut app = App {
        opts,
        session,
        audio,
        gfx: None,
        orbit: Orbit::default(),
        frame: FrameDesc::default(),
        frames: 0,
        last: Instant::now(),
        start: Instant::now(),
        cursor: None,
        buttons: HashSet::new(),
        modifiers: ModifiersState::empty(),
        held: HashSet::new(),
        error: None,
        report: DesktopReport::default(),
    };
    event_loop
        .run_app(&mut app)
        .map_err(|e| DesktopError::NoDisplay(e.to_string()))?;
    if let Some(e) = app.error.take() {
        return Err(e);
    }
    let mut report = app.finish();
    report.seconds = app.start.elapsed().as_secs_f64();
    if let Some(path) = &app.opts.report {
        let json = serde_json::to_string_pretty(&report).unwrap_or_default();
        std::fs::write(path, json).map_err(|e| DesktopError::Io {
            path: path.display().to_string(),
            why: e.to_string(),
        })?;
    }
    let App { session, gfx, .. } = app;
    drop(gfx);
    session.stop()?;
    Ok(report)
}

impl App {
    fn finish(&mut self) -> DesktopReport {
        let r = *self.session.latest();
        let mut report = std::mem::take(&mut self.report);
        report.frames = self.frames;
        report.device = self
            .gfx
            .as_ref()
            .map(|g| g.ctx.info().name.clone())
            .unwrap_or_default();
        report.validation = self.gfx.as_ref().map(|g| g.ctx.validation_counts());
        report.grasper_m = r.output.grasper.pose.translation.to_array();
        report.aperture_m = r.output.grasper.aperture;
        report.theta_sigma = r.output.theta.fingers[..r.output.n]
            .iter()
            .map(|f| f.sigma)
            .collect();
        report.contacts = r.output.contacts[..r.output.n].iter().flatten().count();
        report.loop_rate_hz = self.session.model.status.rate_hz;
        report.last_error = self.session.last_error.clone();
        let ppp = self
            .gfx
            .as_ref()
            .map_or(1.0, |g| g.egui.egui_ctx().pixels_per_point());
        report.widgets = self
            .session
            .model
            .widget_rects
            .iter()
            .map(|(l, r)| (l.clone(), r.map(|v| v * ppp)))
            .collect();
        report
    }

    fn write_report(&mut self) {
        let Some(path) = self.opts.report.clone() else {
            return;
        };
        let mut r = self.finish();
        self.report.captured = r.captured.clone();
        self.report.window_px = r.window_px;
        self.report.panel_px = r.panel_px;
        r.seconds = self.start.elapsed().as_secs_f64();
        let tmp = path.with_extension("tmp");
        let ok = std::fs::write(&tmp, serde_json::to_string_pretty(&r).unwrap_or_default())
            .and_then(|_| std::fs::rename(&tmp, &path));
        if let Err(e) = ok {
            self.session.last_error = Some(format!("{}: {e}", path.display()));
        }
    }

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
        let world = crate::sim::World::new(&self.session.scene)?;
        let mut binding = scene_binding(&mut renderer, &world, Some(self.session.rig.clone()))?;
        apply_gltf_materials(&mut renderer, &mut binding, &self.session.scene);
        let egui_renderer = crate::app::panel_gpu::panel_renderer(&ctx, surface.format())
            .map_err(DesktopError::Ui)?;
        let upload_pool = crate::gpu::commands::create_pool(&ctx)?;
        let egui_ctx = egui::Context::default();
        let egui = egui_winit::State::new(
            egui_ctx,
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
        self.gfx
            .as_ref()
            .map_or(600.0, |g| g.window.inner_size().height.max(1) as f64)
    }

    fn over_panel(&self, x: f64) -> bool {
        let Some(g) = &self.gfx else {
            return false;
        };
        let scale = g.window.scale_factor();
        let width = g.window.inner_size().width as f64;
        x > width - PANEL_WIDTH as f64 * scale
    }

    fn key(&mut self, key: &Key, pressed: bool) {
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
        if let Some(k) = k {
            if pressed {
                self.held.insert(k);
            } else {
                self.held.remove(&k);
            }
        }
    }

    fn redraw(&mut self) -> Result<(), DesktopError> {
        let now = Instant::now();
        let dt = (now - self.last).as_secs_f64().min(0.1);
        self.last = now;
        self.session.pump(dt);
        let shown = *self.session.display_record();
        self.audio.update(&shown);
        for &k in &self.held {
            if let Some(m) = self.session.mouse() {
                m.key(k, dt);
            }
        }
        self.session.send_mouse();
        let Some(g) = &mut self.gfx else {
            return Ok(());
        };

        // The panel.
        let raw = g.egui.take_egui_input(&g.window);
        let session = &mut self.session;
        let mut actions = Vec::new();
        let mut output = g.egui.egui_ctx().run_ui(raw, |root| {
            egui::Panel::right("graspxr-panel")
                .exact_size(PANEL_WIDTH)
                .resizable(false)
                .show(root, |ui| {
                    egui::ScrollArea::vertical().show(ui, |ui| {
                        actions = panel(ui, &mut session.model);
                        if let Some(e) = &session.last_error {
                            ui.colored_label(egui::Color32::from_rgb(240, 110, 90), e);
                        }
                    });
                });
            egui::Area::new(egui::Id::new("graspxr-help"))
                .anchor(egui::Align2::LEFT_BOTTOM, egui::vec2(8.0, -8.0))
                .show(root.ctx(), |ui| {
                    // Legible over any scene: body-size white text on a dark plate.
                    egui::Frame::new()
                        .fill(egui::Color32::from_black_alpha(200))
                        .corner_radius(4.0)
                        .inner_margin(8.0)
                        .show(ui, |ui| {
                            ui.label(
                                egui::RichText::new(MouseMapper::HELP)
                                    .size(14.0)
                                    .color(egui::Color32::WHITE),
                            );
                        });
                });
        });
        session.apply(actions);
        g.egui
            .handle_platform_output(&g.window, std::mem::take(&mut output.platform_output));
        let ppp = output.pixels_per_point;
        let primitives = g
            .egui
            .egui_ctx()
            .tessellate(std::mem::take(&mut output.shapes), ppp);
        // Applied here (set) and after the frame (free); drained so nothing is left behind.
        let to_free = crate::app::panel_gpu::upload_textures(
            &mut g.egui_renderer,
            &g.ctx,
            g.upload_pool,
            &mut output.textures_delta,
        )
        .map_err(DesktopError::Ui)?;

        // The scene: live, or the reviewed take with its ghost hand, or takes A and B.
        let layers = self.session.layers();
        self.session
            .build_frame(&mut self.frame, &g.binding, &layers);
        let (eye, target, up) = self.orbit.look_at();
        let camera = Camera {
            eye,
            target,
            up,
            fov_y_deg: self.orbit.fov_y_deg as f32,
            ..Camera::default()
        };

        let Some((cmd, acquired)) = g.surface.begin_frame()? else {
            let size = g.window.inner_size();
            g.surface.recreate(vk::Extent2D {
                width: size.width,
                height: size.height,
            })?;
            return Ok(());
        };
        let extent = acquired.target.extent;
        // The 3D view spans the window left of the panel.
        let panel_px = (PANEL_WIDTH * ppp).round() as u32;
        let view_w = extent.width.saturating_sub(panel_px).max(1);
        if self.session.model.display == DisplayMode::Anaglyph && self.session.last_error.is_none()
        {
            self.session.last_error = Some(
                "anaglyph needs a composite pass that is not written yet; showing side-by-side"
                    .into(),
            );
        }
        match self.session.model.display {
            DisplayMode::SideBySide | DisplayMode::Anaglyph => {
                let eye_extent = vk::Extent2D {
                    width: if self.session.model.display == DisplayMode::SideBySide {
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
                g.renderer.prepare(&self.frame, &views)?;
                let mut dst = acquired;
                dst.target.extent.width = view_w;
                if self.session.model.display == DisplayMode::SideBySide {
                    g.renderer.record(cmd, &self.frame, &st.target())?;
                    g.surface.record_side_by_side(cmd, &st.target(), &dst);
                } else {
                    // Full-width eyes for the composite (the pair is overlaid, not tiled).
                    let mut eyes = st.target();
                    eyes.final_layout = vk::ImageLayout::SHADER_READ_ONLY_OPTIMAL;
                    g.renderer.record(cmd, &self.frame, &eyes)?;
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
                g.renderer.prepare(&self.frame, &views)?;
                g.renderer.record(cmd, &self.frame, &target)?;
            }
        }
        g.surface.begin_overlay(cmd, &acquired);
        g.egui_renderer
            .cmd_draw(cmd, extent, ppp, &primitives)
            .map_err(|e| DesktopError::Ui(e.to_string()))?;
        g.surface.end_overlay(cmd);
        let capture_now = self.opts.capture.is_some() && self.frames == self.opts.capture_frame;
        if capture_now {
            g.surface.capture_next();
        }
        if !g.surface.finish_frame(&g.ctx, cmd)? {
            let size = g.window.inner_size();
            g.surface.recreate(vk::Extent2D {
                width: size.width,
                height: size.height,
            })?;
        }
        if !to_free.is_empty() {
            g.surface.wait()?;
            for id in &to_free {
                g.egui_renderer
                    .free_texture(*id)
                    .map_err(|e| DesktopError::Ui(e.to_string()))?;
            }
        }
        if capture_now
            && let Some(path) = self.opts.capture.clone()
            && let Some((w, h, px)) = g.surface.take_capture()?
        {
            crate::render::output::write_png(&path, w, h, &px).map_err(|e| DesktopError::Io {
                path: path.display().to_string(),
                why: e.to_string(),
            })?;
            self.report.captured = Some(path);
            // A report as of the capture, so a driver (test, script) can aim at the panel
            // while the window keeps running; the final one replaces it at exit.
            self.write_report();
        }
        self.report.window_px = [extent.width, extent.height];
        self.report.panel_px = panel_px as f32;
        self.frames += 1;
        Ok(())
    }
}

impl ApplicationHandler for App {
    fn resumed(&mut self, event_loop: &ActiveEventLoop) {
        if self.gfx.is_some() {
            return;
        }
        match self.create_gfx(event_loop) {
            Ok(g) => self.gfx = Some(g),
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
        let consumed = match &mut self.gfx {
            Some(g) => g.egui.on_window_event(&g.window, &event).consumed,
            None => false,
        };
        match event {
            WindowEvent::CloseRequested => event_loop.exit(),
            WindowEvent::Resized(size) => {
                if let Some(g) = &mut self.gfx
                    && let Err(e) = g.surface.recreate(vk::Extent2D {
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
                    && let Some(g) = &self.gfx
                {
                    let full = g.window.fullscreen().is_some();
                    g.window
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
                    if self.buttons.contains(&MouseButton::Left) {
                        let basis = self.orbit.view_basis(h);
                        if let Some(m) = self.session.mouse() {
                            m.drag(&basis, dx, dy);
                        }
                    } else if self.buttons.contains(&MouseButton::Right) {
                        self.orbit.orbit(dx, dy);
                    } else if self.buttons.contains(&MouseButton::Middle) {
                        self.orbit.pan(dx, dy, h);
                    }
                }
                self.cursor = Some((x, y));
            }
            WindowEvent::MouseWheel { delta, .. } if !consumed => {
                let lines = match delta {
                    MouseScrollDelta::LineDelta(_, y) => y as f64,
                    MouseScrollDelta::PixelDelta(p) => p.y / 40.0,
                };
                if self.modifiers.control_key() {
                    self.orbit.zoom(lines);
                } else {
                    let basis = self.orbit.view_basis(self.view_height());
                    if let Some(m) = self.session.mouse() {
                        m.wheel(&basis, lines);
                    }
                }
            }
            WindowEvent::RedrawRequested => {
                if let Err(e) = self.redraw() {
                    self.error = Some(e);
                    event_loop.exit();
                }
                if self
                    .opts
                    .exit_after_frames
                    .is_some_and(|n| self.frames >= n)
                {
                    event_loop.exit();
                }
            }
            _ => {}
        }
    }

    fn about_to_wait(&mut self, _event_loop: &ActiveEventLoop) {
        if let Some(g) = &self.gfx {
            g.window.request_redraw();
        }
    }
}

impl Drop for Gfx {
    fn drop(&mut self) {
        let _ = self.ctx.wait_idle();
        crate::gpu::commands::destroy_pool(&self.ctx, self.upload_pool);
    }
}
