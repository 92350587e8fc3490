//! Review frames (`FrameDesc::build_takes`, what `LiveSession::build_frame` draws): the ghost
//! reference hand adds translucent pixels where the reference tips h project (blended at
//! about its alpha between the background and an opaque rendering of the same hand), none
//! when it is off; an A/B frame draws take B's hand and objects 0.40 m along +X, at the
//! positions B's record projects to. Validation layer on, no messages.

mod render_common;
use glam::Vec3;
use graspxr::gpu::OffscreenTarget;
use graspxr::record::TickRecord;
use graspxr::render::frame::{COMPARE_OFFSET_M, HandPosers, colours, compare_offset};
use graspxr::render::{Camera, FrameDesc, Layers, Renderer, View};
use render_common::*;

fn linear(c: u8) -> f64 {
    let s = c as f64 / 255.0;
    if s <= 0.04045 {
        s / 12.92
    } else {
        ((s + 0.055) / 1.055).powf(2.4)
    }
}

fn px_at(px: &[u8], w: u32, x: u32, y: u32) -> [u8; 3] {
    let i = ((y * w + x) * 4) as usize;
    [px[i], px[i + 1], px[i + 2]]
}

fn differs(a: [u8; 3], b: [u8; 3]) -> bool {
    (0..3).any(|c| a[c].abs_diff(b[c]) > 12)
}

/// Pixels within `r` px of `at` where `a` and `b` differ.
fn changed_near(a: &[u8], b: &[u8], w: u32, h: u32, at: glam::Vec2, r: i32) -> usize {
    let mut n = 0;
    for dy in -r..=r {
        for dx in -r..=r {
            let (x, y) = (at.x as i32 + dx, at.y as i32 + dy);
            if x < 0 || y < 0 || x >= w as i32 || y >= h as i32 {
                continue;
            }
            let (x, y) = (x as u32, y as u32);
            if differs(px_at(a, w, x, y), px_at(b, w, x, y)) {
                n += 1;
            }
        }
    }
    n
}

fn render(fx: &mut Fixture, f: &FrameDesc, views: &[View], t: &OffscreenTarget) -> Vec<u8> {
    fx.render(f, views, t)
}

fn takes_frame(
    fx: &Fixture,
    posers: &mut HandPosers,
    a: &TickRecord,
    b: Option<&TickRecord>,
    layers: &Layers,
) -> FrameDesc {
    let mut f = FrameDesc::default();
    f.build_takes(&fx.binding, posers, a, b, layers);
    f
}

#[test]
fn ghost_hand_is_translucent_on_the_reference_tips_and_b_sits_beside_a() {
    let ctx = context("render_review_ghost_and_ab");
    let (world, records) = lift_records(6000, 25);
    let (held, free) = contact_and_free(&records);
    let mut fx = Fixture::new(ctx.clone(), &world);
    let mut posers = HandPosers::default();

    // --- Ghost reference hand -----------------------------------------------------------
    // Closer than the rest so fingertip discs are several pixels across; no scene, so the
    // reference tips (commanded inside the block) are not hidden by it.
    let camera: Camera = "eye=-0.06,0.14,0.2;target=-0.08,0.05,0;fov=45"
        .parse()
        .unwrap();
    let (w, h) = (240, 180);
    let target = OffscreenTarget::new(&ctx, w, h, 1).unwrap();
    let views = Renderer::views_for(&camera, target.extent(), false);
    let off_layers = Layers::parse("-all,+hand").unwrap();
    let on_layers = Layers::parse("-all,+hand,+ghost-hand").unwrap();

    let off = takes_frame(&fx, &mut posers, &held, None, &off_layers);
    assert!(off.extra_hands.is_empty(), "no ghost with the layer off");
    // Off is exactly the single-hand frame the old API builds.
    let pose = fx.hand_pose(&held);
    let mut single = FrameDesc::default();
    single.build(&fx.binding, &held, Some(&pose), &off_layers);
    let px_single = render(&mut fx, &single, &views, &target);
    let px_off = render(&mut fx, &off, &views, &target);
    let d_off = px_off
        .chunks(4)
        .zip(px_single.chunks(4))
        .filter(|(a, b)| differs([a[0], a[1], a[2]], [b[0], b[1], b[2]]))
        .count();
    assert_eq!(d_off, 0, "ghost off: {d_off} pixels differ from build()");

    let on = takes_frame(&fx, &mut posers, &held, None, &on_layers);
    assert_eq!(on.extra_hands.len(), 1);
    assert!((on.extra_hands[0].alpha - colours::GHOST_HAND_ALPHA).abs() < 1e-6);
    let px_on = render(&mut fx, &on, &views, &target);
    // The same ghost drawn opaque: what a full-coverage ghost pixel would be.
    let mut opaque = on.clone();
    opaque.extra_hands[0].alpha = 1.0;
    let px_opaque = render(&mut fx, &opaque, &views, &target);

    let out = &held.output;
    let mut moved_mm = 0.0f64;
    for i in 0..out.n {
        moved_mm = moved_mm
            .max((out.reference[i].translation - out.compliant[i].translation).length() * 1e3);
        let tip = out.reference[i].translation.as_vec3();
        let at = views[0].project(tip, w, h).expect("reference tip in view");
        let n = changed_near(&px_on, &px_off, w, h, at, 3);
        assert!(
            n >= 5,
            "finger {i}: only {n} ghost pixels within 3 px of the reference tip ({:.1}, {:.1})",
            at.x,
            at.y
        );
    }
    assert!(
        moved_mm > 1.0,
        "the held record's reference tips are only {moved_mm:.2} mm from the compliant ones"
    );

    // Blend factor per ghost pixel, in linear light: (on − off) / (opaque − off).
    let bg = px_at(&px_off, w, 0, 0);
    let mut alphas = Vec::new();
    let mut over_background = 0;
    let mut between = 0;
    for k in 0..(w * h) as usize {
        let p = |v: &[u8]| [v[4 * k], v[4 * k + 1], v[4 * k + 2]];
        let (a, b, c) = (p(&px_off), p(&px_on), p(&px_opaque));
        if !differs(a, b) {
            continue;
        }
        // Strongest channel of the opaque − off contrast.
        let ch = (0..3)
            .max_by(|&x, &y| {
                let dx = (linear(c[x]) - linear(a[x])).abs();
                let dy = (linear(c[y]) - linear(a[y])).abs();
                dx.total_cmp(&dy)
            })
            .unwrap();
        let den = linear(c[ch]) - linear(a[ch]);
        if den.abs() < 0.05 {
            continue;
        }
        alphas.push((linear(b[ch]) - linear(a[ch])) / den);
        if a == bg {
            // Between background and (opaque) ghost colour in every channel; a finger seen
            // through another (two blended layers) or an MSAA edge may fall outside.
            over_background += 1;
            if (0..3).all(|q| b[q] + 2 >= a[q].min(c[q]) && b[q] <= a[q].max(c[q]) + 2) {
                between += 1;
            }
        }
    }
    alphas.sort_by(f64::total_cmp);
    assert!(alphas.len() > 300, "only {} ghost pixels", alphas.len());
    let median = alphas[alphas.len() / 2];
    let opaque_share = alphas.iter().filter(|&&a| a > 0.9).count() as f64 / alphas.len() as f64;
    eprintln!(
        "ghost: {} blended pixels ({over_background} over the background, {between} of them between background and ghost colour), median blend {median:.3} (alpha {}), {:.1}% near-opaque, reference tips up to {moved_mm:.1} mm from h̃",
        alphas.len(),
        colours::GHOST_HAND_ALPHA,
        opaque_share * 100.0
    );
    assert!(
        over_background > 100,
        "{over_background} ghost pixels over the background"
    );
    assert!(
        (median - colours::GHOST_HAND_ALPHA as f64).abs() < 0.08,
        "median blend factor {median:.3}, ghost alpha {}",
        colours::GHOST_HAND_ALPHA
    );
    assert!(
        opaque_share < 0.02,
        "{:.1}% ghost pixels near-opaque",
        opaque_share * 100.0
    );

    // --- A/B ------------------------------------------------------------------------------
    // Wide enough for both takes: A around x = 0, B around x = +0.40.
    let camera: Camera = "eye=0.2,0.3,0.55;target=0.2,0.03,0;fov=50".parse().unwrap();
    let (w, h) = (320, 200);
    let target = OffscreenTarget::new(&ctx, w, h, 1).unwrap();
    let views = Renderer::views_for(&camera, target.extent(), false);
    let (a, b) = (held, free);
    let offset = compare_offset();
    assert_eq!(offset.x, COMPARE_OFFSET_M);

    // Hands: the A/B frame against the same frame with its hands removed.
    let hands = Layers::parse("-all,+hand").unwrap();
    let ab = takes_frame(&fx, &mut posers, &a, Some(&b), &hands);
    assert!(ab.hand.is_some());
    assert_eq!(ab.extra_hands.len(), 1, "B's hand");
    let mut no_hands = ab.clone();
    no_hands.hand = None;
    no_hands.extra_hands.clear();
    let px_ab = render(&mut fx, &ab, &views, &target);
    let px_none = render(&mut fx, &no_hands, &views, &target);
    let rig = fx.binding.rig.clone().unwrap();
    let pose_b = {
        let out = &b.output;
        fx.ik
            .as_mut()
            .unwrap()
            .solve(
                &rig,
                &out.grasper.pose,
                &out.compliant[..out.n],
                graspxr::hand::WristMode::Fixed,
            )
            .pose
    };
    let pose_a = fx.hand_pose(&a);
    let mut hits = [0usize; 2];
    for (k, (r, pose, d)) in [(&a, &pose_a, Vec3::ZERO), (&b, &pose_b, offset.as_vec3())]
        .into_iter()
        .enumerate()
    {
        for i in 0..r.output.n {
            let tip = rig.fingertip_world(pose, i).translation.as_vec3() + d;
            let at = views[0].project(tip, w, h).expect("tip in view");
            let n = changed_near(&px_ab, &px_none, w, h, at, 2);
            assert!(
                n >= 3,
                "take {}: finger {i}: {n} hand pixels within 2 px of its tip ({:.1}, {:.1})",
                ["A", "B"][k],
                at.x,
                at.y
            );
            hits[k] += n;
        }
    }
    // Objects: A/B against A alone; B's block appears at its record's pose + offset.
    let scene = Layers::parse("-all,+scene").unwrap();
    let ab_scene = takes_frame(&fx, &mut posers, &a, Some(&b), &scene);
    let a_scene = takes_frame(&fx, &mut posers, &a, None, &scene);
    assert_eq!(
        ab_scene.objects.len(),
        a_scene.objects.len() + b.object_count - 1,
        "B draws every object but the shared ground"
    );
    let px_ab = render(&mut fx, &ab_scene, &views, &target);
    let px_a = render(&mut fx, &a_scene, &views, &target);
    let mut object_pixels = Vec::new();
    for obj in 1..b.object_count {
        let centre = b.objects()[obj].translation.as_vec3();
        let at_b = views[0].project(centre + offset.as_vec3(), w, h).unwrap();
        let n_b = changed_near(&px_ab, &px_a, w, h, at_b, 3);
        // Where A's copy of the object is, nothing changed.
        let at_a = views[0]
            .project(a.objects()[obj].translation.as_vec3(), w, h)
            .unwrap();
        let n_a = changed_near(&px_ab, &px_a, w, h, at_a, 3);
        assert!(
            n_b >= 40,
            "object {obj}: {n_b}/49 changed pixels at B's place"
        );
        assert_eq!(n_a, 0, "object {obj}: A's copy changed ({n_a} pixels)");
        let pb = px_at(&px_ab, w, at_b.x as u32, at_b.y as u32);
        let pa = px_at(&px_a, w, at_a.x as u32, at_a.y as u32);
        object_pixels.push((obj, n_b, pa, pb));
    }
    eprintln!(
        "A/B: hand pixels within 2 px of the tips: A {} B {}; objects (index, changed of 49 at B's place, A colour, B colour): {object_pixels:?}",
        hits[0], hits[1]
    );
    // The whole review frame (every layer, ghosts on), for a look by eye.
    let all = takes_frame(&fx, &mut posers, &a, Some(&b), &Layers::all());
    assert_eq!(all.extra_hands.len(), 3, "A's ghost, B, B's ghost");
    let px = render(&mut fx, &all, &views, &target);
    let png = std::env::temp_dir().join("graspxr-review-ab.png");
    graspxr::render::output::write_png(&png, w, h, &px).unwrap();
    eprintln!("review frame: {}", png.display());
    drop(fx);
    let v = ctx.validation_counts();
    assert_eq!((v.errors, v.warnings), (0, 0), "validation messages: {v:?}");
}
