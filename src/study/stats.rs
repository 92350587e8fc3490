//! Tests between conditions: Student's paired t-test where trials pair, Welch's t-test
//! where they do not. The t distribution comes from `statrs`.

use serde::Serialize;
use statrs::distribution::{ContinuousCDF, StudentsT};

/// Location and spread of one condition's values.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Describe {
    pub n: usize,
    pub mean: f64,
    /// Sample standard deviation (n − 1); 0 for one value.
    pub sd: f64,
    pub q1: f64,
    pub median: f64,
    pub q3: f64,
    pub min: f64,
    pub max: f64,
}

/// `None` for no values.
pub fn describe(values: &[f64]) -> Option<Describe> {
    if values.is_empty() {
        return None;
    }
    let mut v = values.to_vec();
    v.sort_by(f64::total_cmp);
    let n = v.len();
    let mean = v.iter().sum::<f64>() / n as f64;
    Some(Describe {
        n,
        mean,
        sd: sd(&v, mean),
        q1: quantile(&v, 0.25),
        median: quantile(&v, 0.5),
        q3: quantile(&v, 0.75),
        min: v[0],
        max: v[n - 1],
    })
}

fn sd(v: &[f64], mean: f64) -> f64 {
    if v.len() < 2 {
        return 0.0;
    }
    (v.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / (v.len() - 1) as f64).sqrt()
}

/// Linear-interpolation quantile of sorted values (R's type 7, numpy's default).
pub fn quantile(sorted: &[f64], q: f64) -> f64 {
    if sorted.is_empty() {
        return f64::NAN;
    }
    let h = (sorted.len() - 1) as f64 * q.clamp(0.0, 1.0);
    let lo = h.floor() as usize;
    let hi = h.ceil() as usize;
    sorted[lo] + (h - lo as f64) * (sorted[hi] - sorted[lo])
}

/// A t-test's result.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct TTest {
    pub t: f64,
    pub df: f64,
    /// Two-sided. `None` when the test is undefined (fewer than 2 values per side, or no
    /// variance at all with equal means).
    pub p_value: Option<f64>,
}

fn two_sided(t: f64, df: f64) -> Option<f64> {
    if t.is_infinite() {
        return Some(0.0);
    }
    if !(t.is_finite() && df > 0.0) {
        return None;
    }
    let dist = StudentsT::new(0.0, 1.0, df).ok()?;
    // The survival function, not 1 − cdf: 1 − cdf rounds to 0 below ~1e-16, so a strong
    // effect printed p = 0.0; sf keeps the tail down to f64's range.
    Some((2.0 * dist.sf(t.abs())).clamp(0.0, 1.0))
}

/// Student's paired t-test on `a[i] − b[i]`.
pub fn paired_t(a: &[f64], b: &[f64]) -> TTest {
    let d: Vec<f64> = a.iter().zip(b).map(|(x, y)| x - y).collect();
    let n = d.len();
    if n < 2 {
        return TTest {
            t: f64::NAN,
            df: n as f64 - 1.0,
            p_value: None,
        };
    }
    let mean = d.iter().sum::<f64>() / n as f64;
    let se = sd(&d, mean) / (n as f64).sqrt();
    let t = if se > 0.0 {
        mean / se
    } else if mean == 0.0 {
        f64::NAN
    } else {
        mean.signum() * f64::INFINITY
    };
    let df = (n - 1) as f64;
    TTest {
        t,
        df,
        p_value: two_sided(t, df),
    }
}

/// Welch's unequal-variance t-test (Welch–Satterthwaite degrees of freedom).
pub fn welch_t(a: &[f64], b: &[f64]) -> TTest {
    let (na, nb) = (a.len() as f64, b.len() as f64);
    if a.len() < 2 || b.len() < 2 {
        return TTest {
            t: f64::NAN,
            df: f64::NAN,
            p_value: None,
        };
    }
    let ma = a.iter().sum::<f64>() / na;
    let mb = b.iter().sum::<f64>() / nb;
    let (va, vb) = (sd(a, ma).powi(2) / na, sd(b, mb).powi(2) / nb);
    let se = (va + vb).sqrt();
    let t = if se > 0.0 {
        (ma - mb) / se
    } else if ma == mb {
        f64::NAN
    } else {
        (ma - mb).signum() * f64::INFINITY
    };
    let df = if se > 0.0 {
        (va + vb).powi(2) / (va.powi(2) / (na - 1.0) + vb.powi(2) / (nb - 1.0))
    } else {
        na + nb - 2.0
    };
    TTest {
        t,
        df,
        p_value: two_sided(t, df),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    // Student's sleep data (Cushny & Peebles 1905; R's `sleep`): extra hours of sleep with
    // two drugs on the same ten patients. R: t.test(g1, g2, paired = TRUE) gives
    // t = −4.0621, df = 9, p = 0.002833; t.test(g1, g2) (Welch) gives t = −1.8608,
    // df = 17.776, p = 0.07939.
    const G1: [f64; 10] = [0.7, -1.6, -0.2, -1.2, -0.1, 3.4, 3.7, 0.8, 0.0, 2.0];
    const G2: [f64; 10] = [1.9, 0.8, 1.1, 0.1, -0.1, 4.4, 5.5, 1.6, 4.6, 3.4];

    #[test]
    fn paired_t_matches_the_textbook_sleep_data() {
        let r = paired_t(&G1, &G2);
        assert!((r.t - -4.0621).abs() < 1e-3, "t = {}", r.t);
        assert_eq!(r.df, 9.0);
        let p = r.p_value.unwrap();
        assert!((p - 0.002833).abs() < 2e-5, "p = {p}");
    }

    #[test]
    fn welch_t_matches_the_textbook_sleep_data() {
        let r = welch_t(&G1, &G2);
        assert!((r.t - -1.8608).abs() < 1e-3, "t = {}", r.t);
        assert!((r.df - 17.776).abs() < 1e-2, "df = {}", r.df);
        let p = r.p_value.unwrap();
        assert!((p - 0.07939).abs() < 2e-5, "p = {p}");
    }

    #[test]
    fn degenerate_inputs_give_no_p_value_or_a_certain_one() {
        assert_eq!(paired_t(&[1.0], &[2.0]).p_value, None);
        assert_eq!(paired_t(&[1.0, 1.0], &[1.0, 1.0]).p_value, None);
        assert_eq!(paired_t(&[2.0, 3.0], &[1.0, 2.0]).p_value, Some(0.0));
        assert_eq!(welch_t(&[1.0, 2.0], &[5.0]).p_value, None);
    }

    #[test]
    fn a_strong_effect_keeps_a_p_value_below_double_rounding() {
        // df = 1 is the Cauchy distribution: two-sided p = 2·atan(1/t)/π ≈ 2/(π t). At
        // t = 1e17 that is 6.366e-18, which 2·(1 − cdf) rounds to exactly 0.
        let p = two_sided(1e17, 1.0).unwrap();
        let exact = 2.0 / (std::f64::consts::PI * 1e17);
        assert!((p / exact - 1.0).abs() < 1e-6, "p = {p:e}, exact {exact:e}");
    }

    #[test]
    fn quartiles_interpolate_like_r_type_7() {
        let d = describe(&[4.0, 1.0, 3.0, 2.0, 5.0]).unwrap();
        assert_eq!((d.q1, d.median, d.q3), (2.0, 3.0, 4.0));
        let d = describe(&[1.0, 2.0, 3.0, 4.0]).unwrap();
        assert_eq!((d.q1, d.median, d.q3), (1.75, 2.5, 3.25));
        assert!((d.sd - 1.290_994).abs() < 1e-6);
    }
}
