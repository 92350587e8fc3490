//! The packed-Cholesky, column-major-α implementation equals eq 18 evaluated literally with
//! a dense LU inverse: θ = θ_d + [K_* K⁻¹ (Θ_S − Θ_d)ᵀ]ᵀ, var = σ_f² − K_* K⁻¹ K_*ᵀ.

mod adapt_common;

use adapt_common::*;
use graspxr::grasp::adapt::{Gpr, Hyper};
use proptest::prelude::*;

proptest! {
    #![proptest_config(ProptestConfig::with_cases(32))]

    #[test]
    fn prediction_equals_dense_eq18(
        seed in any::<u64>(),
        m in 1usize..60,
        n in 1usize..=6,
        l in 0.01f64..0.2,
        sf in 0.01f64..2.0,
        noise_ratio in 0.01f64..0.5,
    ) {
        let h = Hyper { length_scale: l, sigma_f: sf, sigma_n: sf * noise_ratio };
        let mut rng = SplitMix(seed);
        let amp = 0.05;
        let set = random_set(&mut rng, n, m, 0.2, amp, h);
        let mut gpr = Gpr::from_set(&set).expect("build");
        let mut out = set.prior;
        // Query at samples, near them and in between.
        let mut queries: Vec<_> = set.samples.iter().take(3).map(|s| s.context).collect();
        for _ in 0..5 {
            queries.push(rng.vec3(0.15));
        }
        for c in queries {
            let (want, want_var) = dense_predict(&set, c);
            let var = gpr.predict_with_variance(c, &mut out);
            let got = shape_residual(&set.prior, &out);
            let scale = want.iter().fold(amp, |a, v| a.max(v.abs()));
            for (g, w) in got.iter().zip(&want) {
                prop_assert!((g - w).abs() <= 1e-9 * scale, "{} vs {}", g, w);
            }
            prop_assert!((var - want_var.max(0.0)).abs() <= 1e-9 * sf * sf, "{} vs {}", var, want_var);
            // The mean-only path gives the same numbers.
            let mut out2 = set.prior;
            gpr.predict(c, &mut out2);
            prop_assert_eq!(out, out2);
        }
    }
}
