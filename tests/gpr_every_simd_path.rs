//! Every predict path this CPU can run (x86-64-v4, x86-64-v3, baseline: see
//! `graspxr::grasp::adapt::SimdPath`) equals eq 18 evaluated literally with a dense LU
//! inverse, with the tolerance of `gpr_matches_dense_solve.rs`. That test runs the default
//! (best) path only; without this one the slower paths would go untested on a fast CPU.

mod adapt_common;

use adapt_common::*;
use graspxr::grasp::adapt::{Gpr, Hyper, SimdPath};
use proptest::prelude::*;

proptest! {
    #![proptest_config(ProptestConfig::with_cases(16))]

    #[test]
    fn every_path_equals_dense_eq18(
        seed in any::<u64>(),
        m in 1usize..80,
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
        prop_assert_eq!(gpr.simd_path(), SimdPath::best());
        let mut queries: Vec<_> = set.samples.iter().take(3).map(|s| s.context).collect();
        for _ in 0..5 {
            queries.push(rng.vec3(0.15));
        }
        let mut ran = 0;
        for path in SimdPath::ALL {
            if !gpr.use_simd_path(path) {
                // Not on this CPU: the model keeps the path it had.
                prop_assert_ne!(gpr.simd_path(), path);
                continue;
            }
            prop_assert_eq!(gpr.simd_path(), path);
            ran += 1;
            for &c in &queries {
                let (want, want_var) = dense_predict(&set, c);
                let mut out = set.prior;
                let var = gpr.predict_with_variance(c, &mut out);
                let got = shape_residual(&set.prior, &out);
                let scale = want.iter().fold(amp, |a, v| a.max(v.abs()));
                for (g, w) in got.iter().zip(&want) {
                    prop_assert!((g - w).abs() <= 1e-9 * scale, "{:?}: {} vs {}", path, g, w);
                }
                prop_assert!(
                    (var - want_var.max(0.0)).abs() <= 1e-9 * sf * sf,
                    "{:?}: {} vs {}", path, var, want_var
                );
                let mut out2 = set.prior;
                gpr.predict(c, &mut out2);
                prop_assert_eq!(out, out2);
            }
        }
        // Baseline always runs; on x86-64 with AVX2+FMA so does v3.
        prop_assert!(ran >= 1);
        prop_assert!(SimdPath::Baseline.available());
    }
}
