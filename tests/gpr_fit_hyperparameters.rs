//! Maximum-likelihood hyperparameters: analytic gradient vs finite differences, recovery
//! of a known length scale, and the off-thread job.

mod adapt_common;

use adapt_common::*;
use glam::DVec3;
use graspxr::app::live::spawn_fit;
use graspxr::grasp::adapt::{
    Hyper, SampleSet, fit_hyperparameters, log_marginal_likelihood,
    log_marginal_likelihood_with_gradient,
};
use nalgebra::DMatrix;

/// m contexts in a 0.2 m cube, 3n outputs drawn independently from the GP prior with
/// `truth`, plus σ_n noise: data whose length scale is known exactly.
fn gp_draw(seed: u64, m: usize, n: usize, truth: Hyper, start: Hyper) -> SampleSet {
    let mut rng = SplitMix(seed);
    let p = prior(n);
    let ctx: Vec<DVec3> = (0..m).map(|_| rng.vec3(0.1)).collect();
    let k = DMatrix::from_fn(m, m, |i, j| {
        kernel(&truth, ctx[i], ctx[j]) + if i == j { 1e-10 } else { 0.0 }
    });
    let l = k.cholesky().expect("SPD").l();
    let d = 3 * n;
    let z = DMatrix::from_fn(m, d, |_, _| rng.normal());
    let f = &l * z;
    let mut set = SampleSet::new("drawn", "hand", p, start);
    for (s, &c) in ctx.iter().enumerate() {
        let r: Vec<f64> = (0..d)
            .map(|j| f[(s, j)] + truth.sigma_n * rng.normal())
            .collect();
        set.samples.push(sample(&p, c, &r));
    }
    set
}

const TRUTH: Hyper = Hyper {
    length_scale: 0.04,
    sigma_f: 0.05,
    sigma_n: 2e-3,
};

const BAD_START: Hyper = Hyper {
    length_scale: 0.3,
    sigma_f: 1.0,
    sigma_n: 0.1,
};

#[test]
fn analytic_gradient_matches_finite_differences() {
    let set = gp_draw(7, 30, 3, TRUTH, TRUTH);
    for h in [
        TRUTH,
        BAD_START,
        Hyper {
            length_scale: 0.01,
            sigma_f: 0.2,
            sigma_n: 1e-3,
        },
    ] {
        let (v, g) = log_marginal_likelihood_with_gradient(&set, &h).expect("lml");
        let logp = [h.length_scale.ln(), h.sigma_f.ln(), h.sigma_n.ln()];
        for i in 0..3 {
            let eps = 1e-5;
            let at = |delta: f64| {
                let mut q = logp;
                q[i] += delta;
                let hq = Hyper {
                    length_scale: q[0].exp(),
                    sigma_f: q[1].exp(),
                    sigma_n: q[2].exp(),
                };
                log_marginal_likelihood(&set, &hq).expect("lml")
            };
            let fd = (at(eps) - at(-eps)) / (2.0 * eps);
            let tol = 1e-6 * (g[i].abs() + 1e-3 * v.abs());
            assert!(
                (fd - g[i]).abs() <= tol,
                "param {i} at {h:?}: analytic {} vs fd {fd}",
                g[i]
            );
        }
    }
}

#[test]
fn fit_recovers_known_length_scale_and_improves_lml() {
    let set = gp_draw(11, 80, 5, TRUTH, BAD_START);
    let before = log_marginal_likelihood(&set, &BAD_START).expect("lml");
    let fitted = fit_hyperparameters(&set).expect("fit");
    let after = log_marginal_likelihood(&set, &fitted).expect("lml");
    assert!(after > before, "LML {before} -> {after}");
    let truth_lml = log_marginal_likelihood(&set, &TRUTH).expect("lml");
    // The optimum is at least as likely as the generating values (up to solver tolerance).
    assert!(
        after >= truth_lml - 1e-3 * truth_lml.abs(),
        "{after} vs truth {truth_lml}"
    );
    let ratio = fitted.length_scale / TRUTH.length_scale;
    assert!((0.5..=2.0).contains(&ratio), "fitted {fitted:?}");
    let ratio_f = fitted.sigma_f / TRUTH.sigma_f;
    assert!((0.5..=2.0).contains(&ratio_f), "fitted {fitted:?}");
    assert!(fitted.sigma_n >= Hyper::SIGMA_N_MIN);
}

#[test]
fn fit_respects_bounds() {
    // Pure noise with no spatial structure: the likelihood wants l → 0 or ∞; the answer
    // must still lie inside [1 mm, 1 m].
    let mut rng = SplitMix(3);
    let set = random_set(&mut rng, 2, 25, 0.2, 0.01, Hyper::default());
    let h = fit_hyperparameters(&set).expect("fit");
    assert!((Hyper::LENGTH_SCALE_MIN..=Hyper::LENGTH_SCALE_MAX).contains(&h.length_scale));
    assert!(h.sigma_n >= Hyper::SIGMA_N_MIN && h.sigma_f >= Hyper::SIGMA_F_MIN);
}

#[test]
fn spawned_fit_matches_synchronous_fit() {
    let set = gp_draw(5, 40, 2, TRUTH, BAD_START);
    let sync = fit_hyperparameters(&set).expect("fit");
    let mut job = spawn_fit(set.clone());
    let polled = loop {
        if let Some(r) = job.try_take() {
            break r.expect("fit");
        }
        std::thread::sleep(std::time::Duration::from_millis(1));
    };
    assert_eq!(polled, sync);
    assert!(job.try_take().is_none());
    let joined = spawn_fit(set).join().expect("fit");
    assert_eq!(joined, sync);
}
