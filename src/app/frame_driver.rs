//! One displayed frame of the live scene, the same for the desktop window and the headset:
//! device input → pump the loop (newest snapshot, statistics, contact audio) → run the panel
//! → apply its actions → build the frame → hand it to the output.
//!
//! The two displays differ only at their ends, which [`FrameEnds`] names: where input comes
//! from (window events, or the XR frame's actions and hand joints), where the panel's pointer
//! comes from (the window's mouse, or the aim ray and the index tip on the quad), and where
//! the frame goes (the window's swapchain, or the eye swapchains and the quad layer). The
//! order of the steps, the panel's widgets and error line, and the way its actions reach the
//! loop live here once, so a new display (or a new device) does not copy them.

use std::time::Instant;

use crate::app::live::LiveSession;
use crate::audio::ContactAudio;
use crate::render::{FrameDesc, SceneBinding};
use crate::ui::{UiAction, panel};

/// Where the panel sits on its surface.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum PanelLayout {
    /// A fixed-width column at the window's right edge (logical pixels), with the control
    /// help at the bottom left of the 3D view.
    RightColumn { width: f32, help: &'static str },
    /// The whole surface: the headset's quad is the panel.
    Full,
}

/// The panel's drawing for this frame, for the output to record.
pub struct PanelDrawing {
    pub primitives: Vec<egui::ClippedPrimitive>,
    /// Textures egui dropped this frame: free them once the frame drawing with them is done.
    pub to_free: Vec<egui::TextureId>,
    pub pixels_per_point: f32,
    /// Cursor shape, clipboard, IME: the window hands it to winit; the headset has none.
    pub platform_output: egui::PlatformOutput,
}

/// What can fail in the shared steps (each end wraps it in its own error).
#[derive(Debug, thiserror::Error)]
pub enum FrameError {
    /// Uploading the panel's new textures to the GPU failed (egui-ash-renderer's message).
    #[error("{0}")]
    PanelTextures(String),
}

/// A display's input and output ends. The driver calls them in this order each frame:
/// [`input`](Self::input), (the pump), [`observe`](Self::observe),
/// [`panel_input`](Self::panel_input) — `None` ends the frame there, undrawn —,
/// [`on_action`](Self::on_action) per panel action (then applied),
/// [`upload_panel_textures`](Self::upload_panel_textures), [`binding`](Self::binding) (the
/// frame is built against it), [`output`](Self::output).
pub trait FrameEnds {
    type Error: From<FrameError>;

    /// Device input that is not the panel, before the loop is pumped: mouse keys into the
    /// mouse device; XR actions into the `xr-*` device, buttons, controller vibration.
    fn input(&mut self, session: &mut LiveSession, dt: f64) -> Result<(), Self::Error>;

    /// The newest snapshot after the pump (reports watch contact and object heights here).
    fn observe(&mut self, _session: &LiveSession) {}

    /// This frame's panel input, or `None` when nothing is drawn this frame (the headset is
    /// not visible, or its views are not located).
    fn panel_input(
        &mut self,
        session: &LiveSession,
        dt: f64,
    ) -> Result<Option<egui::RawInput>, Self::Error>;

    /// Each panel action, before it is applied (reports list them).
    fn on_action(&mut self, _action: &UiAction) {}

    /// Uploads the panel's new and changed textures; returns the ids to free after the frame.
    fn upload_panel_textures(
        &mut self,
        delta: &mut egui::TexturesDelta,
    ) -> Result<Vec<egui::TextureId>, FrameError>;

    /// The scene's meshes and materials on this display's renderer.
    fn binding(&self) -> &SceneBinding;

    /// Renders `frame` and the panel drawing and presents or submits them.
    fn output(
        &mut self,
        session: &mut LiveSession,
        frame: &FrameDesc,
        panel: PanelDrawing,
    ) -> Result<(), Self::Error>;
}

/// The live session and what every display keeps beside it between frames.
pub struct FrameDriver {
    pub session: LiveSession,
    /// Contact clicks and friction per finger on the sound card (silent, after one warning,
    /// without one), fed the displayed record each frame.
    audio: ContactAudio,
    egui: egui::Context,
    layout: PanelLayout,
    frame: FrameDesc,
    last: Instant,
}

impl FrameDriver {
    /// Draws `environment` (the headset's room and table) around the scene in every frame
    /// from now on; the window shows the scene alone.
    pub fn set_environment(&mut self, environment: Option<crate::render::Environment>) {
        self.frame.environment = environment;
    }

    pub fn new(session: LiveSession, layout: PanelLayout) -> Self {
        let audio = session.contact_audio();
        Self {
            session,
            audio,
            egui: egui::Context::default(),
            layout,
            frame: FrameDesc::default(),
            last: Instant::now(),
        }
    }

    /// The panel's egui context (the window's egui-winit state shares it).
    pub fn egui(&self) -> &egui::Context {
        &self.egui
    }

    /// One frame through `ends`; `true` when it was drawn and handed to the output.
    pub fn frame<E: FrameEnds>(&mut self, ends: &mut E) -> Result<bool, E::Error> {
        let now = Instant::now();
        let dt = (now - self.last).as_secs_f64().min(0.1);
        self.last = now;
        ends.input(&mut self.session, dt)?;
        self.session.pump(dt);
        let shown = *self.session.display_record();
        self.audio.update(&shown);
        ends.observe(&self.session);

        let Some(raw) = ends.panel_input(&self.session, dt)? else {
            return Ok(false);
        };
        let (actions, mut output) = self.run_panel(raw);
        for a in &actions {
            ends.on_action(a);
        }
        self.session.apply(actions);
        let ppp = output.pixels_per_point;
        let primitives = self
            .egui
            .tessellate(std::mem::take(&mut output.shapes), ppp);
        // Applied now (set) and after the frame (free); drained so nothing is left behind.
        let to_free = ends.upload_panel_textures(&mut output.textures_delta)?;
        let drawing = PanelDrawing {
            primitives,
            to_free,
            pixels_per_point: ppp,
            platform_output: std::mem::take(&mut output.platform_output),
        };

        // Live, or the reviewed take with its ghost hand, or takes A and B side by side:
        // whatever the panel shows, built the same way on every display.
        let layers = self.session.layers();
        self.session
            .build_frame(&mut self.frame, ends.binding(), &layers);
        ends.output(&mut self.session, &self.frame, drawing)?;
        Ok(true)
    }

    /// The panel's widgets (and the session's last error under them) for this input.
    fn run_panel(&mut self, raw: egui::RawInput) -> (Vec<UiAction>, egui::FullOutput) {
        let session = &mut self.session;
        let mut actions = Vec::new();
        let mut widgets = |ui: &mut egui::Ui| {
            egui::ScrollArea::vertical().show(ui, |ui| {
                actions = panel(ui, &mut session.model);
                if let Some(e) = &session.last_error {
                    ui.colored_label(egui::Color32::from_rgb(240, 110, 90), e);
                }
            });
        };
        let layout = self.layout;
        let output = self.egui.run_ui(raw, |root| match layout {
            PanelLayout::RightColumn { width, help } => {
                egui::Panel::right("graspxr-panel")
                    .exact_size(width)
                    .resizable(false)
                    .show(root, |ui| widgets(ui));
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
                                    egui::RichText::new(help)
                                        .size(14.0)
                                        .color(egui::Color32::WHITE),
                                );
                            });
                    });
            }
            PanelLayout::Full => {
                egui::CentralPanel::default().show(root, |ui| widgets(ui));
            }
        });
        (actions, output)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::app::live::{LiveDevice, LiveOptions};
    use crate::render::Material;
    use crate::render::frame::{MeshId, SceneObject};
    use crate::render::uniforms::Light;
    use std::path::PathBuf;

    /// Ends that record what the driver asked of them, with a scripted panel pointer.
    struct Fake {
        calls: Vec<&'static str>,
        draw: bool,
        events: Vec<egui::Event>,
        actions: Vec<String>,
        binding: SceneBinding,
        drawn: Option<(usize, bool)>,
    }

    impl FrameEnds for Fake {
        type Error = FrameError;
        fn input(&mut self, _: &mut LiveSession, dt: f64) -> Result<(), FrameError> {
            assert!((0.0..=0.1).contains(&dt));
            self.calls.push("input");
            Ok(())
        }
        fn observe(&mut self, _: &LiveSession) {
            self.calls.push("observe");
        }
        fn panel_input(
            &mut self,
            _: &LiveSession,
            _: f64,
        ) -> Result<Option<egui::RawInput>, FrameError> {
            self.calls.push("panel_input");
            Ok(self.draw.then(|| egui::RawInput {
                screen_rect: Some(egui::Rect::from_min_size(
                    egui::Pos2::ZERO,
                    egui::vec2(340.0, 480.0),
                )),
                events: std::mem::take(&mut self.events),
                ..Default::default()
            }))
        }
        fn on_action(&mut self, a: &UiAction) {
            self.actions.push(format!("{a:?}"));
        }
        fn upload_panel_textures(
            &mut self,
            delta: &mut egui::TexturesDelta,
        ) -> Result<Vec<egui::TextureId>, FrameError> {
            self.calls.push("upload");
            delta.set.drain();
            Ok(delta.free.drain().collect())
        }
        fn binding(&self) -> &SceneBinding {
            &self.binding
        }
        fn output(
            &mut self,
            _: &mut LiveSession,
            frame: &FrameDesc,
            _: PanelDrawing,
        ) -> Result<(), FrameError> {
            self.calls.push("output");
            self.drawn = Some((frame.objects.len(), frame.hand.is_some()));
            Ok(())
        }
    }

    #[test]
    fn the_steps_run_in_order_and_a_panel_click_reaches_the_session() {
        let takes = std::env::temp_dir().join(format!("graspxr-driver-{}", std::process::id()));
        let session = LiveSession::start(&LiveOptions {
            scene: PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("assets/scenes/lift-block.toml"),
            hand: None,
            device: LiveDevice::Scripted,
            rate_hz: 500.0,
            takes_dir: takes.clone(),
            realtime_priority: false,
            calibration: None,
            workspace_scale: None,
            samples: None,
            study: None,
            self_sampling: true,
        })
        .expect("the lift scene starts");
        let objects = session.scene.objects.len() + 1;
        let rig = Some(session.rig.clone());
        let mut driver = FrameDriver::new(session, PanelLayout::Full);
        let mut ends = Fake {
            calls: Vec::new(),
            draw: false,
            events: Vec::new(),
            actions: Vec::new(),
            binding: SceneBinding {
                objects: (0..objects)
                    .map(|i| SceneObject {
                        mesh: MeshId(i),
                        material: Material::palette(i),
                        mu_static: 0.5,
                        casts_shadow: true,
                        ground: false,
                    })
                    .collect(),
                rig,
                proxy_radius: 0.005,
                arrow_m_per_n: 0.01,
                light: Light::default(),
            },
            drawn: None,
        };
        // Not drawn (a headset that is not visible): nothing after the panel's input.
        assert!(!driver.frame(&mut ends).unwrap());
        assert_eq!(ends.calls, ["input", "observe", "panel_input"]);
        assert!(ends.drawn.is_none());

        ends.draw = true;
        ends.calls.clear();
        assert!(driver.frame(&mut ends).unwrap());
        assert_eq!(
            ends.calls,
            ["input", "observe", "panel_input", "upload", "output"]
        );
        let (drawn_objects, hand) = ends.drawn.expect("drawn");
        assert!(
            drawn_objects >= 2 && hand,
            "{drawn_objects} objects, hand {hand}"
        );
        assert!(ends.actions.is_empty(), "{:?}", ends.actions);

        // Press and release a tenth along the thumb's σ slider: a shape action, applied.
        let [x0, y0, _, y1] = driver
            .session
            .model
            .widget_rects
            .iter()
            .find(|(l, _)| l == "σ thumb")
            .map(|(_, r)| *r)
            .expect("the panel lists the σ thumb slider");
        let at = egui::pos2(x0 + 10.0, (y0 + y1) / 2.0);
        let button = |pressed| egui::Event::PointerButton {
            pos: at,
            button: egui::PointerButton::Primary,
            pressed,
            modifiers: Default::default(),
        };
        for events in [
            vec![egui::Event::PointerMoved(at)],
            vec![button(true)],
            vec![button(false)],
            vec![],
        ] {
            ends.events = events;
            driver.frame(&mut ends).unwrap();
        }
        assert!(
            ends.actions.iter().any(|a| a.starts_with("SetShape")),
            "{:?}",
            ends.actions
        );
        driver.session.stop().unwrap();
        let _ = std::fs::remove_dir_all(&takes);
    }
}
