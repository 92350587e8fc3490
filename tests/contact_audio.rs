//! Contact audio, rendered offline through the crate's own kira backend: silence before a
//! contact, a click within a few ms of its onset that grows with the impact impulse, friction
//! sound only while a finger slides, scaling with normal force × speed, per finger; and a
//! backend that cannot start (no sound card) gives a silent instance and one warning.
//!
//! The records are synthetic: fingertips above a fixed table (object 0, surface y = 0,
//! normal +Y) descend at a known speed, press with the spring force of eq 10 and slide along
//! +X in known windows. Times are on the 1 kHz tick grid.

use glam::DVec3;
use graspxr::audio::{
    AudioParams, ContactAudio, ContactEventExtractor, ExtractorParams, OfflineRender,
    render_records,
};
use graspxr::grasp::grasper::FingertipInput;
use graspxr::grasp::pipeline::PipelineOutput;
use graspxr::grasp::proxy::ProxyContact;
use graspxr::grasp::{FingerShape, HandShape, Wrench};
use graspxr::math::Pose;
use graspxr::record::{MAX_OBJECTS, TickRecord};
use std::sync::Mutex;
use std::sync::atomic::{AtomicUsize, Ordering};

const TICK_HZ: f64 = 1000.0;
const RATE: u32 = 48_000;
const RADIUS: f64 = 0.005;
const STIFFNESS: f64 = 200.0;

/// What one finger does: approach and press, optionally slide.
#[derive(Clone, Copy)]
struct FingerScript {
    x0: f64,
    /// Tick of contact onset (`None`: never touches, stays 5 cm up).
    onset_tick: Option<u64>,
    /// Approach speed of the reference fingertip before onset, m/s.
    approach_mps: f64,
    /// Normal force once pressed, N (reference sinks F/C below the proxy).
    force_n: f64,
    /// Slide window [start, end) in ticks, and speed along +X.
    slide: Option<(u64, u64, f64)>,
}

impl FingerScript {
    fn touch(onset_tick: u64, approach_mps: f64) -> Self {
        Self {
            x0: 0.0,
            onset_tick: Some(onset_tick),
            approach_mps,
            force_n: 1.0,
            slide: None,
        }
    }

    /// Already pressing at the first record (no impact seen), sliding in a window.
    fn pressing(force_n: f64, slide: (u64, u64, f64)) -> Self {
        Self {
            x0: 0.0,
            onset_tick: Some(0),
            approach_mps: 0.0,
            force_n,
            slide: Some(slide),
        }
    }

    /// The proxy centre's x at tick k (moves only inside the slide window).
    fn x(&self, k: u64) -> f64 {
        match self.slide {
            Some((a, b, v)) => self.x0 + v * (k.clamp(a, b) - a) as f64 / TICK_HZ,
            None => self.x0,
        }
    }

    /// (reference, compliant, contact force) at tick k.
    fn state(&self, k: u64) -> (DVec3, DVec3, Option<f64>) {
        let x = self.x(k);
        let Some(on) = self.onset_tick else {
            let p = DVec3::new(x, 0.05, 0.0);
            return (p, p, None);
        };
        // The reference descends at approach speed, crossing the proxy's contact height
        // (y = RADIUS) exactly at the onset tick, and stops F/C below it.
        let t_rel = (k as f64 - on as f64) / TICK_HZ;
        let pressed = RADIUS - self.force_n / STIFFNESS;
        let y_ref = if self.approach_mps == 0.0 {
            pressed // already pressing
        } else {
            (RADIUS - self.approach_mps * t_rel).max(pressed)
        };
        if k < on {
            let p = DVec3::new(x, y_ref, 0.0);
            return (p, p, None);
        }
        let depth = RADIUS - y_ref;
        (
            DVec3::new(x, y_ref, 0.0),
            DVec3::new(x, RADIUS, 0.0),
            Some(STIFFNESS * depth),
        )
    }
}

fn records(fingers: &[FingerScript], ticks: u64) -> Vec<TickRecord> {
    let shape = HandShape::from_fingers(&vec![FingerShape::default(); fingers.len()]).unwrap();
    (0..ticks)
        .map(|k| {
            let mut out = PipelineOutput::empty(shape);
            for (i, f) in fingers.iter().enumerate() {
                let (h, ht, force) = f.state(k);
                out.reference[i] = Pose::from_translation(h);
                out.compliant[i] = Pose::from_translation(ht);
                if let Some(fz) = force {
                    out.contacts[i] = Some(ProxyContact {
                        object: 0,
                        normal: DVec3::Y,
                        point: DVec3::new(ht.x, 0.0, 0.0),
                        depth: ht.y - h.y,
                        sliding: f.slide.is_some_and(|(a, b, _)| (a..b).contains(&k)),
                        twisting: false,
                    });
                    out.wrenches[i] = Wrench {
                        force: DVec3::Y * fz,
                        torque: DVec3::ZERO,
                    };
                }
            }
            let mut objects = [Pose::IDENTITY; MAX_OBJECTS];
            objects[0] = Pose::IDENTITY;
            TickRecord {
                tick: k,
                time_s: k as f64 / TICK_HZ,
                phase: 0,
                input: FingertipInput {
                    thumb: DVec3::ZERO,
                    index: DVec3::ZERO,
                    index_dir: None,
                },
                output: out,
                applied_forces: [DVec3::ZERO; 2],
                object_count: 1,
                objects,
            }
        })
        .collect()
}

/// Renders with the table fixed (mass 0 = infinitely heavy).
fn render(fingers: &[FingerScript], ticks: u64) -> OfflineRender {
    render_records(
        &records(fingers, ticks),
        &[0.0],
        RATE,
        0.1,
        AudioParams::default(),
    )
    .unwrap()
}

fn t(tick: u64) -> f64 {
    tick as f64 / TICK_HZ
}

/// First take time at which |sample| exceeds `threshold` on either channel.
fn first_above(r: &OfflineRender, threshold: f32) -> Option<f64> {
    r.samples
        .iter()
        .position(|s| s.abs() > threshold)
        .map(|i| r.start_time_s + (i / 2) as f64 / f64::from(r.sample_rate))
}

/// Mean power of one channel (0 = left) over take times [t0, t1).
fn channel_power(r: &OfflineRender, ch: usize, t0: f64, t1: f64) -> f64 {
    let (a, b) = (r.frame_at(t0), r.frame_at(t1));
    let sum: f64 = (a..b)
        .map(|f| f64::from(r.samples[2 * f + ch]).powi(2))
        .sum();
    sum / (b - a) as f64
}

#[test]
fn silent_before_onset_and_click_within_a_few_ms_of_it() {
    let onset = 200;
    let r = render(&[FingerScript::touch(onset, 0.2)], 400);
    assert_eq!(r.clicks, 1);
    let before = r.rms(0.0, t(onset));
    assert_eq!(before, 0.0, "sound before the contact: rms {before}");
    let start = first_above(&r, 1e-3).expect("no click at all");
    let delay_ms = (start - t(onset)) * 1e3;
    assert!(
        (0.0..=3.0).contains(&delay_ms),
        "click starts {delay_ms:.2} ms after the onset"
    );
    let click_rms = r.rms(t(onset), t(onset) + 0.03);
    assert!(click_rms > 0.01, "click rms {click_rms}");
    // Pressing without sliding is silent once the click has rung out.
    let after = r.rms(t(onset) + 0.035, r.duration_s());
    assert!(
        after < 1e-5,
        "sound after the click while still: rms {after}"
    );
    eprintln!("onset click: starts +{delay_ms:.2} ms, rms over 30 ms {click_rms:.4}");
}

#[test]
fn click_energy_orders_with_impact_impulse() {
    let onset = 100;
    let speeds = [0.01, 0.05, 0.2, 0.6];
    let energies: Vec<f64> = speeds
        .iter()
        .map(|&v| {
            let r = render(&[FingerScript::touch(onset, v)], 200);
            r.mean_power(t(onset), t(onset) + 0.03)
        })
        .collect();
    eprintln!("approach speeds {speeds:?} m/s -> click power {energies:?}");
    for w in energies.windows(2) {
        assert!(
            w[1] > 1.5 * w[0],
            "click power not increasing with impulse: {energies:?}"
        );
    }
    // Below the floor impulse (15 g at 1 mm/s = 1.5e-5 N·s < 2e-5): no click at all.
    let r = render(&[FingerScript::touch(onset, 0.001)], 200);
    assert_eq!(r.clicks, 0);
    assert_eq!(r.rms(0.0, r.duration_s()), 0.0);
}

#[test]
fn slide_sound_only_in_its_window_and_proportional_to_force_times_speed() {
    let (a, b) = (300, 600);
    let cases = [(1.0, 0.02), (2.0, 0.02), (1.0, 0.08)];
    let mut powers = Vec::new();
    for &(force, speed) in &cases {
        let r = render(&[FingerScript::pressing(force, (a, b, speed))], 800);
        assert_eq!(r.clicks, 0, "a contact already under way is not an impact");
        let before = r.rms(0.0, t(a));
        let after = r.rms(t(b) + 0.03, r.duration_s());
        assert_eq!(before, 0.0, "sound before the slide: rms {before}");
        assert!(after < 1e-5, "sound after the slide: rms {after}");
        // Steady part of the window (skip the 20 ms level tween at the start).
        powers.push(r.mean_power(t(a) + 0.05, t(b)));
    }
    let drive = |(f, v): (f64, f64)| f * v;
    eprintln!("slide drive {:?} W -> power {powers:?}", cases.map(drive));
    for k in 1..cases.len() {
        let expected = drive(cases[k]) / drive(cases[0]);
        let got = powers[k] / powers[0];
        assert!(
            (got / expected - 1.0).abs() < 0.15,
            "power ratio {got:.3} for drive ratio {expected:.3}"
        );
    }
}

#[test]
fn each_finger_slides_in_its_own_window_and_place() {
    // Thumb (panned left) slides in [200, 400), the other finger (right) in [500, 700).
    let fingers = [
        FingerScript::pressing(1.5, (200, 400, 0.05)),
        FingerScript {
            x0: 0.05,
            ..FingerScript::pressing(1.5, (500, 700, 0.05))
        },
    ];
    let r = render(&fingers, 900);
    let p = |t0: u64, t1: u64| r.mean_power(t(t0), t(t1));
    let (thumb, other) = (p(230, 400), p(530, 700));
    assert!(
        thumb > 1e-4 && other > 1e-4,
        "slide power {thumb:.3e} / {other:.3e}"
    );
    for (t0, t1) in [(0, 200), (430, 500), (730, 900)] {
        assert!(
            p(t0, t1) < 1e-10,
            "sound outside both windows in [{t0}, {t1}) ms"
        );
    }
    let (l0, r0) = (
        channel_power(&r, 0, t(230), t(400)),
        channel_power(&r, 1, t(230), t(400)),
    );
    let (l1, r1) = (
        channel_power(&r, 0, t(530), t(700)),
        channel_power(&r, 1, t(530), t(700)),
    );
    assert!(
        l0 > 3.0 * r0,
        "thumb not on the left: L {l0:.3e} R {r0:.3e}"
    );
    assert!(
        r1 > 3.0 * l1,
        "second finger not on the right: L {l1:.3e} R {r1:.3e}"
    );
    eprintln!("per finger: thumb L/R {l0:.3e}/{r0:.3e}, finger 2 L/R {l1:.3e}/{r1:.3e}");
}

#[test]
fn extractor_impulse_is_reduced_mass_times_approach_speed() {
    let recs = records(&[FingerScript::touch(50, 0.3)], 60);
    let params = ExtractorParams::default();
    let run = |masses: &[f64]| {
        let mut x = ContactEventExtractor::new(params);
        x.set_object_masses(masses);
        recs.iter()
            .filter_map(|r| x.update(r).fingers[0].onset)
            .collect::<Vec<_>>()
    };
    let fixed = run(&[0.0]);
    assert_eq!(fixed.len(), 1);
    assert!((fixed[0].approach_speed_mps - 0.3).abs() < 1e-9);
    assert!((fixed[0].impulse_ns - params.finger_mass_kg * 0.3).abs() < 1e-12);
    // A 30 g object: reduced mass m_f m_o / (m_f + m_o).
    let light = run(&[0.03]);
    let m = params.finger_mass_kg * 0.03 / (params.finger_mass_kg + 0.03);
    assert!((light[0].impulse_ns - m * 0.3).abs() < 1e-12);
}

#[test]
fn a_finger_carried_by_a_moving_object_does_not_slide() {
    // The object (and the proxy stuck to it) translates at 0.5 m/s and turns: no slide.
    let mut recs = records(&[FingerScript::pressing(2.0, (0, 0, 0.0))], 100);
    for r in &mut recs {
        // Even where the friction model flags a slip, only motion over the surface counts.
        if let Some(c) = r.output.contacts[0].as_mut() {
            c.sliding = true;
        }
        let t = r.time_s;
        let pose = Pose::new(
            glam::DQuat::from_rotation_y(2.0 * t),
            DVec3::new(0.5 * t, 0.0, 0.0),
        );
        r.objects[0] = pose;
        r.output.compliant[0] =
            Pose::from_translation(pose.transform_point(r.output.compliant[0].translation));
        r.output.reference[0] =
            Pose::from_translation(pose.transform_point(r.output.reference[0].translation));
    }
    let mut x = ContactEventExtractor::new(ExtractorParams::default());
    let max_drive = recs
        .iter()
        .map(|r| x.update(r).fingers[0].slide.drive_w())
        .fold(0.0f64, f64::max);
    assert!(
        max_drive < 1e-9,
        "carried finger reported sliding: {max_drive} W"
    );
}

/// Counts the warnings this crate's audio logs.
struct CountingLogger;
static AUDIO_WARNINGS: AtomicUsize = AtomicUsize::new(0);
static LOG_LINES: Mutex<Vec<String>> = Mutex::new(Vec::new());

impl log::Log for CountingLogger {
    fn enabled(&self, _: &log::Metadata) -> bool {
        true
    }
    fn log(&self, record: &log::Record) {
        if record.level() == log::Level::Warn && record.target().starts_with("graspxr::audio") {
            AUDIO_WARNINGS.fetch_add(1, Ordering::SeqCst);
            LOG_LINES.lock().unwrap().push(record.args().to_string());
        }
    }
    fn flush(&self) {}
}

/// A backend whose device is missing, as cpal's is on a machine with no sound card.
struct NoSoundCard;

impl kira::backend::Backend for NoSoundCard {
    type Settings = ();
    type Error = &'static str;
    fn setup(_: (), _: usize) -> Result<(Self, u32), Self::Error> {
        Err("DeviceNotAvailable: no output device")
    }
    fn start(&mut self, _: kira::backend::Renderer) -> Result<(), Self::Error> {
        unreachable!()
    }
}

#[test]
fn no_sound_card_gives_one_warning_and_a_silent_instance() {
    static LOGGER: CountingLogger = CountingLogger;
    log::set_logger(&LOGGER).unwrap();
    log::set_max_level(log::LevelFilter::Warn);
    let mut audio = ContactAudio::<NoSoundCard>::new_or_silent((), RATE, AudioParams::default());
    assert!(audio.is_silent());
    assert!(audio.backend_mut().is_none());
    // It keeps working (events for UI) and never fails or warns again.
    let recs = records(&[FingerScript::touch(20, 0.3)], 60);
    let onsets = recs
        .iter()
        .filter(|r| audio.update(r).fingers[0].onset.is_some())
        .count();
    assert_eq!(onsets, 1);
    assert_eq!(audio.clicks_played(), 0);
    // Live playback of a take on it returns at once, having played nothing.
    assert!(!graspxr::audio::playback::play_records(
        &mut audio,
        &recs,
        std::time::Duration::from_secs(3600)
    ));
    assert_eq!(
        AUDIO_WARNINGS.load(Ordering::SeqCst),
        1,
        "{:?}",
        LOG_LINES.lock().unwrap()
    );
    // The real default backend: on this machine (no sound card) silent, elsewhere live;
    // either way, constructing it is not an error.
    let _live = ContactAudio::live(AudioParams::default());
}

#[test]
fn a_takes_audio_is_written_as_wav_and_reads_back() {
    use graspxr::take::TakeHeader;
    use graspxr::take::format::Take;
    let mut header = TakeHeader::new("unit-test", "pinch", 1, TICK_HZ);
    header.objects = vec![graspxr::take::TakeObject {
        name: "table".into(),
        mass_kg: 0.0,
        fixed: true,
        mesh: None,
    }];
    let take = Take {
        header,
        frames: records(&[FingerScript::touch(100, 0.2)], 300),
        truncated: false,
    };
    let r = graspxr::app::demo::render_contact_audio(&take, 44_100).unwrap();
    assert_eq!(r.clicks, 1);
    let dir = std::env::temp_dir().join(format!("graspxr-audio-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join("contact.wav");
    graspxr::audio::write_wav(&path, &r.samples, r.sample_rate).unwrap();
    let mut wav = hound::WavReader::open(&path).unwrap();
    let spec = wav.spec();
    assert_eq!(
        (spec.channels, spec.sample_rate, spec.bits_per_sample),
        (2, 44_100, 16)
    );
    let samples: Vec<i16> = wav.samples::<i16>().map(Result::unwrap).collect();
    assert_eq!(samples.len(), r.samples.len());
    // 0.299 s of records + 0.25 s tail.
    assert!(
        (r.duration_s() - 0.549).abs() < 1e-3,
        "{} s",
        r.duration_s()
    );
    let peak = samples.iter().map(|s| s.unsigned_abs()).max().unwrap();
    assert!(peak > 1000, "peak {peak}");
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn creep_of_a_stuck_proxy_is_silent() {
    // The proxy creeps at 0.5 mm/s under 3 N while the friction model says it sticks.
    let mut recs = records(&[FingerScript::pressing(3.0, (0, 300, 0.0005))], 300);
    for r in &mut recs {
        if let Some(c) = r.output.contacts[0].as_mut() {
            c.sliding = false;
        }
    }
    let mut x = ContactEventExtractor::new(ExtractorParams::default());
    assert!(
        recs.iter()
            .all(|r| x.update(r).fingers[0].slide.drive_w() == 0.0)
    );
    let r = render_records(&recs, &[0.0], RATE, 0.1, AudioParams::default()).unwrap();
    assert_eq!(r.rms(0.0, r.duration_s()), 0.0);
    assert_eq!(r.fingers[0].sliding_s, 0.0);
}
