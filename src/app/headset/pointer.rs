//! The panel's pointer in the headset: controller aim rays and a poking index tip become the
//! egui events a mouse would give, so the desktop panel works unchanged on the quad layer.
//!
//! The first hand whose aim ray meets the panel points (its trigger is the button, its
//! thumbstick the wheel); without a ray on the panel, an index tip within 1 cm of its plane
//! presses where it touches. Leaving the panel releases a held button and says the pointer
//! is gone, so a drag never sticks.

use crate::xr::input::InputFrame;
use crate::xr::panel_quad::PanelQuad;

/// Thumbstick scroll speed at full deflection, egui points per second.
const SCROLL_POINTS_PER_S: f32 = 600.0;
/// A resting thumbstick reads a little off centre; below this it does not scroll.
const SCROLL_DEAD_ZONE: f32 = 0.15;
/// How near the panel's plane a fingertip presses, metres.
const POKE_DEPTH_M: f64 = 0.01;

#[derive(Clone, Debug, Default)]
pub struct PanelPointer {
    down: bool,
    last: Option<egui::Pos2>,
}

impl PanelPointer {
    /// This frame's pointer events (`ppp`: panel pixels per egui point; `dt`: frame time).
    pub fn events(
        &mut self,
        input: &InputFrame,
        quad: &PanelQuad,
        visible: bool,
        ppp: f32,
        dt: f64,
    ) -> Vec<egui::Event> {
        let mut events = Vec::new();
        let mut hit = None;
        let mut pressed = false;
        let mut scroll = [0.0f32; 2];
        if visible {
            for h in input.hands.iter().rev() {
                if let Some(aim) = h.aim
                    && let Some(p) = quad.ray_hit(&aim)
                {
                    hit = Some(p.px);
                    pressed = h.trigger >= 0.5;
                    scroll = h.scroll;
                    break;
                }
            }
            if hit.is_none() {
                for h in input.hands.iter().rev() {
                    if let Some(tip) = h.index_tip
                        && let Some(p) = quad.poke(tip.translation, POKE_DEPTH_M)
                    {
                        hit = Some(p.px);
                        pressed = true;
                        break;
                    }
                }
            }
        }
        match hit {
            Some(px) => {
                let pos = egui::pos2(px[0] / ppp, px[1] / ppp);
                events.push(egui::Event::PointerMoved(pos));
                if pressed != self.down {
                    events.push(button(pos, pressed));
                    self.down = pressed;
                }
                // Pushed down: further down the panel.
                if scroll[1].abs() > SCROLL_DEAD_ZONE {
                    events.push(egui::Event::MouseWheel {
                        unit: egui::MouseWheelUnit::Point,
                        delta: egui::vec2(0.0, scroll[1] * SCROLL_POINTS_PER_S * dt as f32),
                        phase: egui::TouchPhase::Move,
                        modifiers: egui::Modifiers::NONE,
                    });
                }
                self.last = Some(pos);
            }
            None => {
                if self.down
                    && let Some(pos) = self.last
                {
                    events.push(button(pos, false));
                    self.down = false;
                }
                if self.last.take().is_some() {
                    events.push(egui::Event::PointerGone);
                }
            }
        }
        events
    }
}

fn button(pos: egui::Pos2, pressed: bool) -> egui::Event {
    egui::Event::PointerButton {
        pos,
        button: egui::PointerButton::Primary,
        pressed,
        modifiers: egui::Modifiers::NONE,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::math::Pose;
    use crate::xr::input::HandInput;
    use glam::{DQuat, DVec3};

    fn aiming_at(quad: &PanelQuad, px: [f32; 2], trigger: f32) -> InputFrame {
        let target = quad.point_at_pixel(px);
        let from = DVec3::new(0.1, 1.2, 0.2);
        let rot = DQuat::from_rotation_arc(DVec3::NEG_Z, (target - from).normalize());
        let mut f = InputFrame::default();
        f.hands[1] = HandInput {
            aim: Some(Pose::new(rot, from)),
            trigger,
            ..HandInput::default()
        };
        f
    }

    #[test]
    fn a_trigger_pull_on_the_ray_is_a_click_where_it_points() {
        let quad = PanelQuad::default();
        let mut p = PanelPointer::default();
        let e = p.events(
            &aiming_at(&quad, [200.0, 100.0], 0.0),
            &quad,
            true,
            2.0,
            0.01,
        );
        assert_eq!(e.len(), 1);
        let egui::Event::PointerMoved(pos) = e[0] else {
            panic!("{e:?}")
        };
        assert!(
            (pos.x - 100.0).abs() < 0.01 && (pos.y - 50.0).abs() < 0.01,
            "{pos:?}"
        );
        let e = p.events(
            &aiming_at(&quad, [200.0, 100.0], 0.9),
            &quad,
            true,
            2.0,
            0.01,
        );
        assert!(
            matches!(e[1], egui::Event::PointerButton { pressed: true, .. }),
            "{e:?}"
        );
        // Held: no repeated press.
        let e = p.events(
            &aiming_at(&quad, [200.0, 100.0], 0.9),
            &quad,
            true,
            2.0,
            0.01,
        );
        assert_eq!(e.len(), 1);
        let e = p.events(
            &aiming_at(&quad, [200.0, 100.0], 0.1),
            &quad,
            true,
            2.0,
            0.01,
        );
        assert!(
            matches!(e[1], egui::Event::PointerButton { pressed: false, .. }),
            "{e:?}"
        );
    }

    #[test]
    fn leaving_the_panel_releases_the_button_and_the_pointer() {
        let quad = PanelQuad::default();
        let mut p = PanelPointer::default();
        p.events(
            &aiming_at(&quad, [300.0, 300.0], 1.0),
            &quad,
            true,
            2.0,
            0.01,
        );
        let e = p.events(&InputFrame::default(), &quad, true, 2.0, 0.01);
        assert!(
            matches!(e[0], egui::Event::PointerButton { pressed: false, .. }),
            "{e:?}"
        );
        assert!(matches!(e[1], egui::Event::PointerGone), "{e:?}");
        assert!(
            p.events(&InputFrame::default(), &quad, true, 2.0, 0.01)
                .is_empty()
        );
        // A hidden panel takes no pointer at all.
        let e = p.events(
            &aiming_at(&quad, [300.0, 300.0], 1.0),
            &quad,
            false,
            2.0,
            0.01,
        );
        assert!(e.is_empty(), "{e:?}");
    }

    #[test]
    fn the_thumbstick_scrolls_past_its_dead_zone_and_a_fingertip_pokes() {
        let quad = PanelQuad::default();
        let mut p = PanelPointer::default();
        let mut f = aiming_at(&quad, [300.0, 300.0], 0.0);
        f.hands[1].scroll = [0.0, 0.1];
        assert_eq!(p.events(&f, &quad, true, 2.0, 0.1).len(), 1);
        f.hands[1].scroll = [0.0, -1.0];
        let e = p.events(&f, &quad, true, 2.0, 0.1);
        let egui::Event::MouseWheel { delta, .. } = e[1] else {
            panic!("{e:?}")
        };
        assert!((delta.y + 60.0).abs() < 1e-3, "{delta:?}");
        // Poke: the index tip 4 mm in front of the panel presses there.
        let mut p = PanelPointer::default();
        let tip =
            quad.point_at_pixel([100.0, 800.0]) + quad.pose.transform_vector(DVec3::Z) * 0.004;
        let mut f = InputFrame::default();
        f.hands[1].index_tip = Some(Pose::from_translation(tip));
        let e = p.events(&f, &quad, true, 2.0, 0.01);
        assert!(
            matches!(e[1], egui::Event::PointerButton { pressed: true, pos, .. } if (pos.x - 50.0).abs() < 0.01 && (pos.y - 400.0).abs() < 0.01),
            "{e:?}"
        );
    }
}
