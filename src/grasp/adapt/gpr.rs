//! Gaussian-process regression of the shaping residual θ − θ_d over grasp context
//! (eq 16–18; Rasmussen & Williams 2006, algorithm 2.1).
//!
//! Layout is chosen for the real-time call, not for elegance:
//! - contexts are stored as three separate coordinate arrays, so the kernel row k_* is one
//!   straight loop over contiguous memory;
//! - α = K⁻¹(Θ_S − Θ_d)ᵀ is kept twice. Column-major (one contiguous column of length m per
//!   output) for the training side ([`Gpr::add`], [`Gpr::alpha_column`]); and sample-major,
//!   each sample's 3n coefficients padded to a multiple of four, for prediction: the mean
//!   k_*ᵀα is then one pass of axpy over samples (acc += k_s · α_s, four-wide FMAs on whole
//!   rows) that reads α once, front to back, instead of 3n separate dot products;
//! - the Cholesky factor L is stored as packed rows of the lower triangle, so forward
//!   substitution reads rows contiguously and adding a sample appends one row without
//!   moving anything.
//!
//! The predict path (kernel row with a polynomial `exp`, the axpy, the triangular solve of
//! the variance) is compiled three times and chosen at run time by CPU feature detection
//! ([`SimdPath`], pulp's tokens): x86-64-v4 (AVX-512) where the CPU has it, else x86-64-v3
//! (AVX2 + FMA), else the portable baseline, so a release binary stays generic x86-64.
//! [`simd_path`] says which one runs (the bench JSON's `gpr_kernel`), and
//! [`Gpr::use_simd_path`] lets tests run each on one machine. All are exact f64: they differ
//! only in FMA rounding (≤ 1 ulp per operation) and lane order, far inside the 1e-9
//! relative agreement with the dense eq-18 solve that tests/gpr_matches_dense_solve.rs and
//! tests/gpr_every_simd_path.rs assert. f32 would not hold that bound (α of a nearly
//! interpolating K is large with cancelling signs), and truncating the squared-exponential's
//! tail saves nothing at hand scale (contexts span a few length scales), so neither is used.
//!
//! The kernels are plain loops that LLVM vectorises inside each path's
//! `#[target_feature]` context (8 f64 lanes on v4, 4 on v3). A kernel row fused with the
//! axpy in blocks of 16–256 samples measured no faster on v4 and slower on v3 (a stand-alone
//! harness on an AVX-512 EPYC), so the two passes stay separate: k_* is 8 KB at m = 1000
//! and stays in L1 between them.
//!
//! # Invariants the training side maintains
//! After any change to α (`alpha`), the contexts (`cx`, `cy`, `cz`) or `m`, call
//! [`Gpr::sync_predict`] (it repacks `rows` from `alpha`, O(m·3n)); `refactor` and `add`
//! do. Prediction reads only `cx`/`cy`/`cz`/`rows`/`sf2`/`neg_inv_2l2` and the first `m`
//! samples; `rows` has `cap · stride` entries, the padding lanes of each row are zero, and
//! one kernel row (one length scale and σ_f for all outputs) serves every output.

use super::{AdaptError, Hyper, SampleSet, ShapingSample, TargetHyper};
use crate::grasp::{HandShape, MAX_FINGERS};
use glam::DVec3;
use nalgebra::DMatrix;

/// Outputs per finger: ρ, φ, z (σ is never regressed, it always comes from θ_d).
const PER_FINGER: usize = 3;
/// Widest sample-major α row: 3n for six fingers, rounded up to four lanes.
const MAX_STRIDE: usize = (PER_FINGER * MAX_FINGERS).next_multiple_of(4);

/// The shaping process 𝒜(c, S) of eq 18 for one object.
///
/// All 3n outputs share one kernel and hence one K and one L: a single factorisation per
/// sample set, and one k_* per prediction.
#[derive(Clone, Debug)]
pub struct Gpr {
    prior: HandShape,
    hyper: Hyper,
    /// σ_f², −1/(2l²), σ_n²: the kernel constants, precomputed for the hot loop.
    sf2: f64,
    neg_inv_2l2: f64,
    sn2: f64,
    /// 3n.
    dim: usize,
    /// Samples in the model.
    m: usize,
    /// Allocated sample slots; every per-sample buffer below has at least this length.
    cap: usize,
    cx: Vec<f64>,
    cy: Vec<f64>,
    cz: Vec<f64>,
    /// Residuals θ_s − θ_d, row-major m × dim. Only needed to rebuild or add, not to predict.
    resid: Vec<f64>,
    /// Lower-triangular L with K = L Lᵀ, row i stored at [i(i+1)/2, i(i+1)/2 + i].
    chol: Vec<f64>,
    /// α, column-major with column stride `cap`: α[j·cap + s]. The training side's copy.
    alpha: Vec<f64>,
    /// α, sample-major with row stride `stride` (3n rounded up to a multiple of four, the
    /// pad lanes zero): rows[s·stride + j] = α[j·cap + s]. The predict path's copy, kept
    /// equal to `alpha` by [`Gpr::sync_predict`].
    rows: Vec<f64>,
    /// 3n rounded up to a multiple of four (≤ [`MAX_STRIDE`]).
    stride: usize,
    /// Scratch: k_* (length cap).
    kstar: Vec<f64>,
    /// Scratch: v = L⁻¹k_* (length cap).
    v: Vec<f64>,
    /// Training side: per-sample multipliers of σ_n² (1/quality, §8: a low-quality sample
    /// is a noisier observation); empty = every sample 1.
    noise: Vec<f64>,
    /// Training side: per-target (ρ, φ, z) σ_f/σ_n. `None`: `hyper` for all. With targets,
    /// `hyper` holds φ's values, so L (and the variance) is φ's, and each target's α is
    /// pre-scaled by σ_f,target²/σ_f,φ² so predict keeps one kernel row for every output.
    targets: Option<TargetHyper>,
    /// The instruction set predict runs on: the CPU's best at construction
    /// ([`SimdPath::best`]); tests pin others with [`Gpr::use_simd_path`].
    path: SimdPath,
}

impl Gpr {
    /// A model with no samples: predicts θ_d everywhere, with full prior variance.
    pub fn new(prior: HandShape, hyper: Hyper) -> Result<Self, AdaptError> {
        Self::with_capacity(prior, hyper, 0)
    }

    /// Like [`Gpr::new`], with room for `capacity` samples so that adding up to that many
    /// does not reallocate the per-sample buffers.
    pub fn with_capacity(
        prior: HandShape,
        hyper: Hyper,
        capacity: usize,
    ) -> Result<Self, AdaptError> {
        hyper.check().map_err(|why| AdaptError::BadHyper { why })?;
        let n = prior.n;
        if n == 0 || n > MAX_FINGERS {
            return Err(AdaptError::FingerCount {
                expected: MAX_FINGERS,
                got: n,
            });
        }
        if !prior.fingers().iter().all(|f| {
            f.sigma.is_finite() && f.rho.is_finite() && f.phi.is_finite() && f.z.is_finite()
        }) {
            return Err(AdaptError::NonFinite {
                what: "prior grasp",
            });
        }
        let dim = PER_FINGER * n;
        let stride = dim.next_multiple_of(4);
        let l = hyper.length_scale;
        Ok(Self {
            prior,
            hyper,
            sf2: hyper.sigma_f * hyper.sigma_f,
            neg_inv_2l2: -1.0 / (2.0 * l * l),
            sn2: hyper.sigma_n * hyper.sigma_n,
            dim,
            m: 0,
            cap: capacity,
            cx: vec![0.0; capacity],
            cy: vec![0.0; capacity],
            cz: vec![0.0; capacity],
            resid: Vec::with_capacity(capacity * dim),
            chol: Vec::with_capacity(capacity * (capacity + 1) / 2),
            alpha: vec![0.0; capacity * dim],
            rows: vec![0.0; capacity * stride],
            stride,
            kstar: vec![0.0; capacity],
            v: vec![0.0; capacity],
            noise: Vec::new(),
            targets: None,
            path: SimdPath::best(),
        })
    }

    /// A model with its own σ_f/σ_n per target (ρ and z in metres, φ in radians, one shared
    /// length scale) and a quality in (0, 1] per sample, which divides σ_n² (§8: older or
    /// worse samples weigh less). `quality` may be empty (all 1); otherwise one per sample.
    pub fn from_weighted(
        prior: HandShape,
        targets: TargetHyper,
        samples: &[ShapingSample],
        quality: &[f64],
    ) -> Result<Self, AdaptError> {
        targets
            .check()
            .map_err(|why| AdaptError::BadHyper { why })?;
        if !quality.is_empty()
            && (quality.len() != samples.len()
                || !quality.iter().all(|q| q.is_finite() && *q > 0.0))
        {
            return Err(AdaptError::BadHyper {
                why: "sample qualities must be one finite value > 0 per sample",
            });
        }
        let mut g = Self::with_capacity(prior, targets.reference(), samples.len())?;
        for s in samples {
            g.check_sample(s)?;
        }
        for (i, s) in samples.iter().enumerate() {
            g.cx[i] = s.context.x;
            g.cy[i] = s.context.y;
            g.cz[i] = s.context.z;
            g.push_residual(s);
        }
        g.noise = quality.iter().map(|q| 1.0 / q.min(1.0)).collect();
        g.targets = Some(targets);
        g.m = samples.len();
        g.refactor()?;
        Ok(g)
    }

    /// The per-target hyperparameters, when the model was built with them.
    pub fn target_hyper(&self) -> Option<TargetHyper> {
        self.targets
    }

    /// Builds the model for a whole set with one dense Cholesky factorisation (O(m³)).
    pub fn from_set(set: &SampleSet) -> Result<Self, AdaptError> {
        set.validate()?;
        Self::from_samples(set.prior, set.hyper, &set.samples)
    }

    /// Builds from scratch: K = k(C, C) + σ_n² I, L = chol(K), α = L⁻ᵀL⁻¹(Θ_S − Θ_d)ᵀ.
    pub fn from_samples(
        prior: HandShape,
        hyper: Hyper,
        samples: &[ShapingSample],
    ) -> Result<Self, AdaptError> {
        let mut g = Self::with_capacity(prior, hyper, samples.len())?;
        for s in samples {
            g.check_sample(s)?;
        }
        let m = samples.len();
        for (i, s) in samples.iter().enumerate() {
            g.cx[i] = s.context.x;
            g.cy[i] = s.context.y;
            g.cz[i] = s.context.z;
            g.push_residual(s);
        }
        g.m = m;
        g.refactor()?;
        Ok(g)
    }

    /// Replaces the hyperparameters (e.g. with a fit result) and refactors K from the stored
    /// samples. On error the model is left unchanged.
    pub fn set_hyper(&mut self, hyper: Hyper) -> Result<(), AdaptError> {
        hyper.check().map_err(|why| AdaptError::BadHyper { why })?;
        let mut next = self.clone();
        next.hyper = hyper;
        // A hand-set value overrides per-target ones (the panel's sliders).
        next.targets = None;
        next.sf2 = hyper.sigma_f * hyper.sigma_f;
        next.neg_inv_2l2 = -1.0 / (2.0 * hyper.length_scale * hyper.length_scale);
        next.sn2 = hyper.sigma_n * hyper.sigma_n;
        next.refactor()?;
        *self = next;
        Ok(())
    }

    /// Dense O(m³) factorisation of the current samples with nalgebra: one per target group
    /// (ρ, φ, z) with per-target scales, else one for all outputs.
    fn refactor(&mut self) -> Result<(), AdaptError> {
        let (m, dim, cap) = (self.m, self.dim, self.cap);
        let l = self.hyper.length_scale;
        let e = DMatrix::from_fn(m, m, |i, j| {
            (-self.context(i).distance_squared(self.context(j)) / (2.0 * l * l)).exp()
        });
        let not_pd = |this: &Self| {
            // Name the sample most likely at fault: the last one, as with `add`.
            let c = if m > 0 {
                this.context(m - 1)
            } else {
                DVec3::ZERO
            };
            AdaptError::NotPositiveDefinite {
                x: c.x,
                y: c.y,
                z: c.z,
            }
        };
        // (σ_f², σ_n², output components) per factorisation; the first one is L's.
        let groups: Vec<(f64, f64, Vec<usize>)> = match self.targets {
            None => vec![(self.sf2, self.sn2, (0..PER_FINGER).collect())],
            Some(t) => [(t.phi, 1), (t.rho, 0), (t.z, 2)]
                .iter()
                .map(|(s, o)| (s.sigma_f * s.sigma_f, s.sigma_n * s.sigma_n, vec![*o]))
                .collect(),
        };
        let mut ref_l: Option<DMatrix<f64>> = None;
        for (sf2, sn2, comps) in &groups {
            let mut k = &e * *sf2;
            for i in 0..m {
                k[(i, i)] += sn2 * self.noise.get(i).copied().unwrap_or(1.0);
            }
            let chol = k.cholesky().ok_or_else(|| not_pd(self))?;
            let cols: Vec<usize> = (0..dim)
                .filter(|j| comps.contains(&(j % PER_FINGER)))
                .collect();
            let y = DMatrix::from_fn(m, cols.len(), |s, c| self.resid[s * dim + cols[c]]);
            let alpha = chol.solve(&y);
            let lm = chol.l();
            if !alpha.iter().all(|a| a.is_finite()) || !lm.iter().all(|a| a.is_finite()) {
                return Err(not_pd(self));
            }
            // Predict multiplies by the shared k_* = σ_f,ref²·e; fold the ratio in here.
            let ratio = sf2 / self.sf2;
            for (c, &j) in cols.iter().enumerate() {
                for s in 0..m {
                    self.alpha[j * cap + s] = alpha[(s, c)] * ratio;
                }
            }
            ref_l.get_or_insert(lm);
        }
        let lm = ref_l.unwrap_or_else(|| DMatrix::zeros(0, 0));
        self.chol.clear();
        for i in 0..m {
            for j in 0..=i {
                self.chol.push(lm[(i, j)]);
            }
        }
        self.sync_predict();
        Ok(())
    }

    /// Repacks the predict path's sample-major α (`rows`) from the column-major `alpha`
    /// for the first `m` samples. O(m·3n); see the module's invariants.
    fn sync_predict(&mut self) {
        let (m, dim, cap, stride) = (self.m, self.dim, self.cap, self.stride);
        for (s, row) in self.rows.chunks_exact_mut(stride).take(m).enumerate() {
            for (j, r) in row.iter_mut().enumerate() {
                *r = if j < dim {
                    self.alpha[j * cap + s]
                } else {
                    0.0
                };
            }
        }
    }

    /// Adds one sample in O(m²) without refactoring (off the real-time path: it may grow
    /// buffers).
    ///
    /// With k = k(C, c_new), κ = σ_f² + σ_n²: the new row of L is l = L⁻¹k, d = √(κ − lᵀl);
    /// α follows from the block inverse of [[K, k], [kᵀ, κ]] with Schur complement s = d²,
    /// b = K⁻¹k = L⁻ᵀl and r = y_new − kᵀα: α ← α − b rᵀ/s, α_new = r/s.
    /// A sample whose Schur complement is not clearly positive (a repeated context with too
    /// little noise) is rejected and the model is left unchanged.
    pub fn add(&mut self, sample: &ShapingSample) -> Result<(), AdaptError> {
        self.check_sample(sample)?;
        if self.targets.is_some() || !self.noise.is_empty() {
            return self.add_refactoring(sample);
        }
        let m = self.m;
        let c = sample.context;
        // Room first so every scratch slice below has length ≥ m + 1.
        self.reserve(m + 1);
        self.fill_kstar(c);
        let kappa = self.sf2 + self.sn2;
        // l = L⁻¹k into v.
        forward_substitute(&self.chol, &self.kstar[..m], &mut self.v[..m]);
        let ltl = dot(&self.v[..m], &self.v[..m]);
        let s = kappa - ltl;
        let tol = kappa * f64::EPSILON * (m as f64 + 1.0) * 4.0;
        // Also catches NaN: a NaN Schur complement compares false.
        if !s.is_finite() || s <= tol {
            return Err(AdaptError::NotPositiveDefinite {
                x: c.x,
                y: c.y,
                z: c.z,
            });
        }
        // r = y − kᵀα, one value per output.
        let mut r = [0.0; PER_FINGER * MAX_FINGERS];
        let y = self.residual_of(sample);
        for (j, rj) in r[..self.dim].iter_mut().enumerate() {
            let col = &self.alpha[j * self.cap..j * self.cap + m];
            *rj = y[j] - dot(&self.kstar[..m], col);
        }
        // b = L⁻ᵀl, computed in place over a copy of l (k is no longer needed).
        let (b, l) = (&mut self.kstar[..m], &self.v[..m]);
        b.copy_from_slice(l);
        back_substitute_transposed(&self.chol, b);
        let inv_s = 1.0 / s;
        for (j, &rj) in r[..self.dim].iter().enumerate() {
            let col = &mut self.alpha[j * self.cap..j * self.cap + m + 1];
            let f = rj * inv_s;
            for (a, &bi) in col[..m].iter_mut().zip(b.iter()) {
                *a -= bi * f;
            }
            col[m] = f;
        }
        self.chol.extend_from_slice(&self.v[..m]);
        self.chol.push(s.sqrt());
        self.cx[m] = c.x;
        self.cy[m] = c.y;
        self.cz[m] = c.z;
        self.push_residual(sample);
        self.m = m + 1;
        self.sync_predict();
        Ok(())
    }

    /// [`Gpr::add`] for a model with per-target scales or sample qualities (quality 1 for the
    /// new sample): O(m³) refactoring, on the trainer side anyway.
    fn add_refactoring(&mut self, sample: &ShapingSample) -> Result<(), AdaptError> {
        let before = self.clone();
        let m = self.m;
        self.reserve(m + 1);
        let c = sample.context;
        self.cx[m] = c.x;
        self.cy[m] = c.y;
        self.cz[m] = c.z;
        self.push_residual(sample);
        if !self.noise.is_empty() {
            self.noise.push(1.0);
        }
        self.m = m + 1;
        if let Err(e) = self.refactor() {
            *self = before;
            return Err(e);
        }
        Ok(())
    }

    /// Eq 18 mean: θ(c) = θ_d + k_*ᵀα, written into `out` (σ and unused fingers from θ_d).
    ///
    /// Real-time safe: no allocation, O(m·3n). A non-finite context (lost tracking) yields
    /// θ_d, the paper's "basic yet functional" grasp, rather than NaN fingertips.
    pub fn predict(&mut self, c: DVec3, out: &mut HandShape) {
        *out = self.prior;
        if self.m == 0 || !c.is_finite() {
            return;
        }
        self.kernel_row_and_mean(c, out);
    }

    /// [`Gpr::predict`] plus the latent variance σ_f² − vᵀv, v = L⁻¹k_* (O(m²)). The
    /// variance says how much the prediction is backed by nearby samples; see
    /// [`Gpr::confidence`].
    pub fn predict_with_variance(&mut self, c: DVec3, out: &mut HandShape) -> f64 {
        *out = self.prior;
        let m = self.m;
        if m == 0 || !c.is_finite() {
            return self.sf2;
        }
        self.kernel_row_and_mean(c, out);
        let vtv = dispatch(
            self.path,
            Variance {
                chol: &self.chol,
                k: &self.kstar[..m],
                v: &mut self.v[..m],
            },
        );
        (self.sf2 - vtv).max(0.0)
    }

    /// Maps a latent variance to 1 − var/σ_f² in [0, 1]: 1 on top of a (noise-free) sample,
    /// 0 where only the prior θ_d speaks. Meant for a UI tint.
    pub fn confidence(&self, variance: f64) -> f64 {
        let c = 1.0 - variance / self.sf2;
        if c.is_finite() {
            c.clamp(0.0, 1.0)
        } else {
            0.0
        }
    }

    /// The instruction set this model's predict path runs on.
    pub fn simd_path(&self) -> SimdPath {
        self.path
    }

    /// Runs predict on `path` from now on, if this CPU has it (returns false and changes
    /// nothing otherwise). For tests that check every compiled path against the dense
    /// eq-18 solve on one machine; the default, [`SimdPath::best`], is the fastest.
    pub fn use_simd_path(&mut self, path: SimdPath) -> bool {
        let ok = path.available();
        if ok {
            self.path = path;
        }
        ok
    }

    pub fn len(&self) -> usize {
        self.m
    }

    pub fn is_empty(&self) -> bool {
        self.m == 0
    }

    pub fn hyper(&self) -> Hyper {
        self.hyper
    }

    pub fn prior(&self) -> &HandShape {
        &self.prior
    }

    /// Number of regressed outputs, 3n (ρ_i, φ_i, z_i for each finger, in that order).
    pub fn outputs(&self) -> usize {
        self.dim
    }

    /// Column `j` of α = K⁻¹(Θ_S − Θ_d)ᵀ (length m); output j is finger j / 3, component
    /// j % 3 of (ρ, φ, z). Exposed for tests and diagnostics.
    pub fn alpha_column(&self, j: usize) -> &[f64] {
        if j >= self.dim {
            return &[];
        }
        &self.alpha[j * self.cap..j * self.cap + self.m]
    }

    /// Context of sample `i`; `None` past the last sample.
    pub fn sample_context(&self, i: usize) -> Option<DVec3> {
        (i < self.m).then(|| self.context(i))
    }

    /// Context of slot `i`; callers guarantee i < cap.
    fn context(&self, i: usize) -> DVec3 {
        DVec3::new(self.cx[i], self.cy[i], self.cz[i])
    }

    /// k_*[s] = k(c, c_s) (eq 16) for all samples: three contiguous input streams, one
    /// output stream, no bounds checks inside the loop.
    #[inline]
    fn fill_kstar(&mut self, c: DVec3) {
        let m = self.m;
        let (sf2, g) = (self.sf2, self.neg_inv_2l2);
        let k = &mut self.kstar[..m];
        let xs = &self.cx[..m];
        let ys = &self.cy[..m];
        let zs = &self.cz[..m];
        for (((k, &x), &y), &z) in k.iter_mut().zip(xs).zip(ys).zip(zs) {
            let (dx, dy, dz) = (x - c.x, y - c.y, z - c.z);
            *k = sf2 * fast_exp((dx * dx + dy * dy + dz * dz) * g);
        }
    }

    /// k_* into `kstar` and out += k_*ᵀα (eq 18), on the best SIMD path (see [`dispatch`]).
    #[inline]
    fn kernel_row_and_mean(&mut self, c: DVec3, out: &mut HandShape) {
        let m = self.m;
        let mut acc = [0.0; MAX_STRIDE];
        dispatch(
            self.path,
            Mean {
                c,
                sf2: self.sf2,
                g: self.neg_inv_2l2,
                xs: &self.cx[..m],
                ys: &self.cy[..m],
                zs: &self.cz[..m],
                rows: &self.rows[..m * self.stride],
                stride: self.stride,
                k: &mut self.kstar[..m],
                acc: &mut acc,
            },
        );
        for (f, a) in out
            .fingers_mut()
            .iter_mut()
            .zip(acc.chunks_exact(PER_FINGER))
        {
            f.rho += a[0];
            f.phi += a[1];
            f.z += a[2];
        }
    }

    fn check_sample(&self, s: &ShapingSample) -> Result<(), AdaptError> {
        if s.fingers.n != self.prior.n {
            return Err(AdaptError::FingerCount {
                expected: self.prior.n,
                got: s.fingers.n,
            });
        }
        if !s.context.is_finite() {
            return Err(AdaptError::NonFinite {
                what: "sample context",
            });
        }
        if !s.fingers.fingers().iter().all(|f| f.is_finite()) {
            return Err(AdaptError::NonFinite {
                what: "sample shape",
            });
        }
        Ok(())
    }

    /// θ_s − θ_d in output order (ρ, φ, z per finger). A sample's ρ is mean-free (eq 15), so
    /// it is compared with θ_d's mean-free ρ: an authored preshape's mean ρ (a fixed size
    /// added to every finger) then survives near samples instead of being cancelled.
    fn residual_of(&self, s: &ShapingSample) -> [f64; PER_FINGER * MAX_FINGERS] {
        let mut y = [0.0; PER_FINGER * MAX_FINGERS];
        let mean_rho = super::prior_mean_rho(&self.prior);
        for ((y, f), p) in y
            .chunks_exact_mut(PER_FINGER)
            .zip(s.fingers.fingers())
            .zip(self.prior.fingers())
        {
            y[0] = f.rho - (p.rho - mean_rho);
            y[1] = f.phi - p.phi;
            y[2] = f.z - p.z;
        }
        y
    }

    fn push_residual(&mut self, s: &ShapingSample) {
        let y = self.residual_of(s);
        self.resid.extend_from_slice(&y[..self.dim]);
    }

    /// Grows every per-sample buffer to hold at least `need` samples, re-laying out α's
    /// columns for the new stride. Doubling keeps repeated `add` amortised O(m²).
    fn reserve(&mut self, need: usize) {
        if need <= self.cap {
            return;
        }
        let cap = need.max(self.cap * 2).max(16);
        let mut alpha = vec![0.0; cap * self.dim];
        for j in 0..self.dim {
            alpha[j * cap..j * cap + self.m]
                .copy_from_slice(&self.alpha[j * self.cap..j * self.cap + self.m]);
        }
        self.alpha = alpha;
        // Sample-major: growing keeps every row where it is.
        self.rows.resize(cap * self.stride, 0.0);
        for b in [
            &mut self.cx,
            &mut self.cy,
            &mut self.cz,
            &mut self.kstar,
            &mut self.v,
        ] {
            b.resize(cap, 0.0);
        }
        self.chol.reserve(cap * (cap + 1) / 2 - self.chol.len());
        self.cap = cap;
    }
}

/// An instruction set the predict path (kernel row, axpy, triangular solve) is compiled
/// for, chosen at run time so a release binary stays generic x86-64.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum SimdPath {
    /// AVX-512 F/BW/CD/DQ/VL on top of v3 (x86-64-v4), through pulp's V4 token: 8 f64 lanes,
    /// so one zmm FMA covers half of a human hand's 16-wide α row.
    V4,
    /// AVX2 + FMA (x86-64-v3), through pulp's V3 token.
    V3,
    /// The target's generic code (SSE2 on x86-64), no fused multiply-add.
    Baseline,
}

impl SimdPath {
    /// Best first.
    pub const ALL: [SimdPath; 3] = [SimdPath::V4, SimdPath::V3, SimdPath::Baseline];

    /// The name the bench JSON reports.
    pub fn name(self) -> &'static str {
        match self {
            SimdPath::V4 => "x86-64-v4",
            SimdPath::V3 => "x86-64-v3",
            SimdPath::Baseline => "baseline",
        }
    }

    /// Whether this CPU runs the path (detected once; afterwards a few atomic loads, no
    /// allocation).
    pub fn available(self) -> bool {
        match self {
            #[cfg(target_arch = "x86_64")]
            SimdPath::V4 => v4().is_some(),
            #[cfg(target_arch = "x86_64")]
            SimdPath::V3 => v3().is_some(),
            #[cfg(not(target_arch = "x86_64"))]
            SimdPath::V4 | SimdPath::V3 => false,
            SimdPath::Baseline => true,
        }
    }

    /// The fastest path this CPU has: V4, else V3, else baseline.
    pub fn best() -> SimdPath {
        Self::ALL
            .into_iter()
            .find(|p| p.available())
            .unwrap_or(SimdPath::Baseline)
    }
}

/// Which predict path this CPU runs by default: `"x86-64-v4"`, `"x86-64-v3"` or
/// `"baseline"` (see [`SimdPath`]). For benchmark reports.
pub fn simd_path() -> &'static str {
    SimdPath::best().name()
}

/// The CPU's AVX2 + FMA token, detected once (a few atomic loads afterwards, no allocation).
#[cfg(target_arch = "x86_64")]
#[inline]
fn v3() -> Option<pulp::x86::V3> {
    static V3: std::sync::OnceLock<Option<pulp::x86::V3>> = std::sync::OnceLock::new();
    *V3.get_or_init(pulp::x86::V3::try_new)
}

/// The CPU's AVX-512 (x86-64-v4) token, detected once like [`v3`].
#[cfg(target_arch = "x86_64")]
#[inline]
fn v4() -> Option<pulp::x86::V4> {
    static V4: std::sync::OnceLock<Option<pulp::x86::V4>> = std::sync::OnceLock::new();
    *V4.get_or_init(pulp::x86::V4::try_new)
}

/// A predict-path kernel, written once as plain loops that LLVM vectorises; `FMA` says
/// whether fused multiply-add is available (it is used only then: without hardware FMA,
/// `mul_add` is a libm call).
trait Kernel {
    type Out;
    fn run<const FMA: bool>(self) -> Self::Out;
}

/// Runs `k` compiled for `path`: V4 and V3 inside pulp's `vectorize` (a `#[target_feature]`
/// function for the token's features), baseline as plain code. The kernels are
/// `#[inline(always)]` so each is compiled into that context (an earlier explicit-SIMD
/// kernel built from closures ran every AVX operation as a call: the README's "GPR predict"
/// history). A path the CPU lacks (never chosen: see [`Gpr::use_simd_path`]) falls back to
/// the baseline.
#[inline(always)]
fn dispatch<K: Kernel>(path: SimdPath, k: K) -> K::Out {
    struct WithFma<K>(K);
    impl<K: Kernel> pulp::WithSimd for WithFma<K> {
        type Output = K::Out;
        #[inline(always)]
        fn with_simd<S: pulp::Simd>(self, _: S) -> K::Out {
            self.0.run::<true>()
        }
    }
    match path {
        #[cfg(target_arch = "x86_64")]
        SimdPath::V4 => match v4() {
            Some(simd) => pulp::Simd::vectorize(simd, WithFma(k)),
            None => k.run::<false>(),
        },
        #[cfg(target_arch = "x86_64")]
        SimdPath::V3 => match v3() {
            Some(simd) => pulp::Simd::vectorize(simd, WithFma(k)),
            None => k.run::<false>(),
        },
        _ => k.run::<false>(),
    }
}

#[inline(always)]
fn fma<const FMA: bool>(a: f64, b: f64, c: f64) -> f64 {
    if FMA { a.mul_add(b, c) } else { a * b + c }
}

/// Eq 16 and 18 for one query: k[s] = σ_f² exp(−|c − c_s|²/2l²), then acc = Σ_s k[s]·α_s
/// over the sample-major rows.
struct Mean<'a> {
    c: DVec3,
    sf2: f64,
    g: f64,
    xs: &'a [f64],
    ys: &'a [f64],
    zs: &'a [f64],
    rows: &'a [f64],
    stride: usize,
    k: &'a mut [f64],
    acc: &'a mut [f64; MAX_STRIDE],
}

impl Kernel for Mean<'_> {
    type Out = ();
    #[inline(always)]
    fn run<const FMA: bool>(self) {
        let (c, sf2, g) = (self.c, self.sf2, self.g);
        for (((k, &x), &y), &z) in self.k.iter_mut().zip(self.xs).zip(self.ys).zip(self.zs) {
            let (dx, dy, dz) = (x - c.x, y - c.y, z - c.z);
            let d2 = fma::<FMA>(dz, dz, fma::<FMA>(dy, dy, dx * dx));
            *k = sf2 * fast_exp_with::<FMA>(d2 * g);
        }
        let (k, rows, acc) = (&*self.k, self.rows, self.acc);
        match self.stride {
            4 => axpy_rows::<4, FMA>(k, rows, acc),
            8 => axpy_rows::<8, FMA>(k, rows, acc),
            12 => axpy_rows::<12, FMA>(k, rows, acc),
            16 => axpy_rows::<16, FMA>(k, rows, acc),
            _ => axpy_rows::<MAX_STRIDE, FMA>(k, rows, acc),
        }
    }
}

/// acc[..W] = Σ_s k[s]·rows[s·W..(s+1)·W]. Two samples per step into two accumulator sets,
/// so 2·W/L independent FMA chains (L = 4 lanes on V3, 8 on V4) hide the FMA latency; W is
/// a constant, so each row is a few whole-register FMAs with no bounds checks. Four samples
/// per step measured slower on V3 (its 16 ymm registers spill) and no faster on V4.
#[inline(always)]
fn axpy_rows<const W: usize, const FMA: bool>(k: &[f64], rows: &[f64], acc: &mut [f64]) {
    let mut a0 = [0.0; W];
    let mut a1 = [0.0; W];
    let pairs = rows.chunks_exact(2 * W);
    let last = pairs.remainder();
    let kp = k.chunks_exact(2);
    let k_last = kp.remainder();
    for (r, kk) in pairs.zip(kp) {
        let (r0, r1) = r.split_at(W);
        let (k0, k1) = (kk[0], kk[1]);
        for j in 0..W {
            a0[j] = fma::<FMA>(k0, r0[j], a0[j]);
            a1[j] = fma::<FMA>(k1, r1[j], a1[j]);
        }
    }
    if let (Some(&k0), true) = (k_last.first(), last.len() == W) {
        for j in 0..W {
            a0[j] = fma::<FMA>(k0, last[j], a0[j]);
        }
    }
    for ((o, x), y) in acc.iter_mut().zip(a0).zip(a1) {
        *o = x + y;
    }
}

/// vᵀv with v = L⁻¹k_* (the variance's O(m²) part), on the dispatched path.
struct Variance<'a> {
    chol: &'a [f64],
    k: &'a [f64],
    v: &'a mut [f64],
}

impl Kernel for Variance<'_> {
    type Out = f64;
    #[inline(always)]
    fn run<const FMA: bool>(self) -> f64 {
        forward_substitute(self.chol, self.k, self.v);
        dot(self.v, self.v)
    }
}

/// Solves L x = b for packed lower-triangular L (first b.len() rows): x_i = (b_i − L_i,<i·x_<i)/L_ii.
/// Each step is a contiguous dot product over row i. Inlined so the dispatched variance
/// path compiles it for its SIMD target.
#[inline(always)]
fn forward_substitute(chol: &[f64], b: &[f64], x: &mut [f64]) {
    let m = b.len().min(x.len());
    let mut start = 0;
    for i in 0..m {
        let row = &chol[start..start + i + 1];
        let (off, diag) = row.split_at(i);
        x[i] = (b[i] - dot(off, &x[..i])) / diag[0];
        start += i + 1;
    }
}

/// Solves Lᵀ x = b in place (x = b on entry), column-sweep form so it also reads L by
/// contiguous rows: for i from the bottom, x_i /= L_ii, then x_<i −= x_i · L_i,<i.
fn back_substitute_transposed(chol: &[f64], x: &mut [f64]) {
    let m = x.len();
    for i in (0..m).rev() {
        let start = i * (i + 1) / 2;
        let row = &chol[start..start + i + 1];
        let (off, diag) = row.split_at(i);
        let xi = x[i] / diag[0];
        x[i] = xi;
        for (xj, &lij) in x[..i].iter_mut().zip(off) {
            *xj -= xi * lij;
        }
    }
}

/// Dot product with eight independent accumulators: breaks the serial dependency of a
/// naive f64 sum so the compiler can keep SIMD lanes busy (it may not reassociate on its
/// own).
#[inline(always)]
fn dot(a: &[f64], b: &[f64]) -> f64 {
    let n = a.len().min(b.len());
    let (a, b) = (&a[..n], &b[..n]);
    let ca = a.chunks_exact(8);
    let cb = b.chunks_exact(8);
    let (ra, rb) = (ca.remainder(), cb.remainder());
    let mut acc = [0.0f64; 8];
    for (x, y) in ca.zip(cb) {
        for k in 0..8 {
            acc[k] += x[k] * y[k];
        }
    }
    let mut tail = 0.0;
    for (x, y) in ra.iter().zip(rb) {
        tail += x * y;
    }
    ((acc[0] + acc[4]) + (acc[1] + acc[5])) + ((acc[2] + acc[6]) + (acc[3] + acc[7])) + tail
}

/// e^x for x ≤ 0, vectorisable (no libm call, branch-free): x = n·ln2 + r with |r| ≤ ln2/2,
/// e^r by a degree-11 near-minimax polynomial (3.2e-18 from e^r on that interval), 2^n put
/// into the exponent bits. Below −700 it returns 0: such a kernel value (< 1e-304 σ_f²)
/// cannot change any prediction. libm's exp does not vectorise and was the cost of
/// the whole kernel row.
///
/// Error: the polynomial's part is negligible; the f64 rounding of the reduction and of the
/// polynomial's sum leaves at most 4.33e-16 (1.95 ε) relative to libm's `exp` over
/// [−700, 0] (22 million points, with or without FMA; the degree-13 Taylor sum it replaced
/// measured the same). `fast_exp_matches_std` asserts < 2 ε = 4.44e-16.
#[inline(always)]
fn fast_exp(x: f64) -> f64 {
    fast_exp_with::<false>(x)
}

/// [`fast_exp`] with the reduction and the polynomial in fused multiply-adds when `FMA`.
#[inline(always)]
fn fast_exp_with<const FMA: bool>(x: f64) -> f64 {
    const LOG2E: f64 = std::f64::consts::LOG2_E;
    const LN2_HI: f64 = 6.931_471_803_691_238e-1;
    const LN2_LO: f64 = 1.908_214_929_270_587_7e-10;
    // 1.5·2^52: adding it rounds to an integer held in the low mantissa bits.
    const SHIFT: f64 = 6_755_399_441_055_744.0;
    let xc = x.max(-700.0);
    let t = fma::<FMA>(xc, LOG2E, SHIFT);
    let nf = t - SHIFT;
    let r = fma::<FMA>(-nf, LN2_LO, fma::<FMA>(-nf, LN2_HI, xc));
    // e^r ≈ Σ c_k r^k, k ≤ 11: the degree-11 Chebyshev interpolant of e^r on
    // [−ln2/2, ln2/2] (mpmath `chebyfit`, 50 digits, coefficients rounded to f64), which is
    // within 3.2e-18 of e^r there, against 6.3e-15 for the degree-11 Taylor sum (the old
    // code needed degree 13 for the same accuracy). Estrin's form: a dependency chain of 4
    // FMAs, so the vectorised kernel row is throughput-bound.
    const C: [f64; 12] = [
        1.0,
        1.0,
        0.500_000_000_000_001_9,
        0.166_666_666_666_666_8,
        0.041_666_666_666_488_1,
        0.008_333_333_333_319_601,
        0.001_388_888_895_231_477_5,
        0.000_198_412_698_900_471_13,
        2.480_148_548_232_849_4e-5,
        2.755_724_091_857_897e-6,
        2.763_263_963_904_103e-7,
        2.511_003_760_596_377_7e-8,
    ];
    let r2 = r * r;
    let r4 = r2 * r2;
    let r8 = r4 * r4;
    let q = |k: usize| fma::<FMA>(C[k + 1], r, C[k]);
    let s0 = fma::<FMA>(q(2), r2, q(0));
    let s1 = fma::<FMA>(q(6), r2, q(4));
    let s2 = fma::<FMA>(q(10), r2, q(8));
    let t0 = fma::<FMA>(s1, r4, s0);
    let p = fma::<FMA>(s2, r8, t0);
    // n sits in the low bits of t's mantissa as SHIFT's integer + n.
    let n_bits = t.to_bits().wrapping_sub(SHIFT.to_bits());
    let scale = f64::from_bits(n_bits.wrapping_add(1023) << 52);
    let y = p * scale;
    if x < -700.0 { 0.0 } else { y }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Worst relative error against libm over [−700, 0] (a coarse sweep of the whole range
    /// and a fine one of the first few reduction intervals, where r covers [−ln2/2, ln2/2]).
    fn worst_exp_error(f: impl Fn(f64) -> f64) -> f64 {
        let coarse = (0..=200_000).map(|i| -700.0 * f64::from(i) / 200_000.0);
        let fine = (0..=200_000).map(|i| -3.0 * f64::from(i) / 200_000.0);
        coarse
            .chain(fine)
            .map(|x| {
                let want = x.exp();
                ((f(x) - want) / want).abs()
            })
            .fold(0.0, f64::max)
    }

    #[test]
    fn fast_exp_matches_std() {
        let worst = worst_exp_error(fast_exp);
        assert!(worst < 2.0 * f64::EPSILON, "worst relative error {worst:e}");
        assert_eq!(fast_exp(0.0), 1.0);
        assert_eq!(fast_exp(-800.0), 0.0);
        assert_eq!(fast_exp(f64::NEG_INFINITY), 0.0);
    }

    #[test]
    fn fast_exp_with_fma_matches_std() {
        let worst = worst_exp_error(fast_exp_with::<true>);
        assert!(worst < 2.0 * f64::EPSILON, "worst relative error {worst:e}");
        assert_eq!(fast_exp_with::<true>(0.0), 1.0);
        assert_eq!(fast_exp_with::<true>(-800.0), 0.0);
    }

    /// A model of `n` fingers and `m` samples with scattered contexts and shapes.
    fn model(n: usize, m: usize) -> Gpr {
        use crate::grasp::FingerShape;
        use crate::grasp::adapt::{FingerSample, FingerSamples};
        let prior: Vec<FingerShape> = (0..n)
            .map(|i| FingerShape {
                sigma: 0.5,
                rho: 0.01,
                phi: 0.9 * i as f64,
                z: 0.0,
            })
            .collect();
        let prior = HandShape::from_fingers(&prior).expect("1..=6 fingers");
        let h = |i: usize, k: f64| ((i as f64 + 1.0) * k).sin();
        let samples: Vec<ShapingSample> = (0..m)
            .map(|i| {
                let f: Vec<FingerSample> = (0..n)
                    .map(|j| FingerSample {
                        rho: 0.004 * h(i + j, 0.37),
                        phi: 0.9 * j as f64 + 0.1 * h(i * 3 + j, 0.11),
                        z: 0.004 * h(i + 7 * j, 0.23),
                    })
                    .collect();
                ShapingSample {
                    context: DVec3::new(h(i, 1.3), h(i, 2.9), h(i, 0.7)) * 0.06,
                    fingers: FingerSamples::from_fingers(&f).expect("1..=6 fingers"),
                }
            })
            .collect();
        let hyper = Hyper {
            length_scale: 0.03,
            sigma_f: 0.1,
            sigma_n: 1e-2,
        };
        // Half by one factorisation, half by incremental adds: both must keep `rows` in sync.
        let mut g = Gpr::from_samples(prior, hyper, &samples[..m / 2]).expect("build");
        for s in &samples[m / 2..] {
            g.add(s).expect("add");
        }
        g
    }

    /// The old column-major evaluation: k_* by the scalar kernel, one dot per output.
    fn reference_mean(g: &mut Gpr, c: DVec3) -> Vec<f64> {
        g.fill_kstar(c);
        let m = g.m;
        (0..g.dim)
            .map(|j| dot(&g.kstar[..m], g.alpha_column(j)))
            .collect()
    }

    #[test]
    fn every_simd_path_matches_the_column_major_mean() {
        let paths: Vec<SimdPath> = SimdPath::ALL
            .into_iter()
            .filter(|p| p.available())
            .collect();
        assert_eq!(paths.first(), Some(&SimdPath::best()));
        assert_eq!(paths.last(), Some(&SimdPath::Baseline));
        for n in 1..=MAX_FINGERS {
            for m in [1usize, 2, 3, 5, 7, 64, 301] {
                let mut g = model(n, m);
                for q in 0..5 {
                    let c = DVec3::new(0.03 * q as f64 - 0.06, 0.01, -0.02 * q as f64);
                    let want = reference_mean(&mut g, c);
                    // Rounding of a sum of m products is bounded by the sum of their
                    // magnitudes (not by the result, which can cancel): per output.
                    let magnitude: Vec<f64> = (0..g.dim)
                        .map(|j| {
                            g.kstar[..m]
                                .iter()
                                .zip(g.alpha_column(j))
                                .map(|(k, a)| (k * a).abs())
                                .sum::<f64>()
                                .max(1e-3)
                        })
                        .collect();
                    let mut run = |path: SimdPath| {
                        let mut acc = [0.0; MAX_STRIDE];
                        let op = Mean {
                            c,
                            sf2: g.sf2,
                            g: g.neg_inv_2l2,
                            xs: &g.cx[..m],
                            ys: &g.cy[..m],
                            zs: &g.cz[..m],
                            rows: &g.rows[..m * g.stride],
                            stride: g.stride,
                            k: &mut g.kstar[..m],
                            acc: &mut acc,
                        };
                        dispatch(path, op);
                        acc
                    };
                    for &path in &paths {
                        let acc = run(path);
                        for (j, w) in want.iter().enumerate() {
                            assert!(
                                (acc[j] - w).abs() <= 1e-12 * magnitude[j],
                                "{path:?} n={n} m={m} output {j}: {} vs {w}",
                                acc[j]
                            );
                        }
                        // Pad lanes stay zero.
                        assert!(acc[g.dim..].iter().all(|&a| a == 0.0), "{path:?}");
                    }
                }
            }
        }
    }

    #[test]
    fn simd_path_names_what_the_cpu_runs() {
        let path = simd_path();
        #[cfg(target_arch = "x86_64")]
        {
            use std::arch::is_x86_feature_detected as has;
            // pulp's V3 and V4 feature lists.
            let v3 = has!("fxsr")
                && has!("sse3")
                && has!("ssse3")
                && has!("sse4.1")
                && has!("sse4.2")
                && has!("popcnt")
                && has!("avx")
                && has!("avx2")
                && has!("bmi1")
                && has!("bmi2")
                && has!("fma")
                && has!("lzcnt");
            let v4 = v3
                && has!("avx512f")
                && has!("avx512bw")
                && has!("avx512cd")
                && has!("avx512dq")
                && has!("avx512vl");
            assert_eq!(SimdPath::V4.available(), v4);
            assert_eq!(SimdPath::V3.available(), v3);
            let want = if v4 {
                "x86-64-v4"
            } else if v3 {
                "x86-64-v3"
            } else {
                "baseline"
            };
            assert_eq!(path, want);
        }
        assert!(SimdPath::Baseline.available());
        assert!(
            ["x86-64-v4", "x86-64-v3", "baseline"].contains(&path),
            "{path}"
        );
    }

    #[test]
    fn dot_matches_naive() {
        for n in [0usize, 1, 7, 8, 9, 31, 100] {
            let a: Vec<f64> = (0..n).map(|i| (i as f64 * 0.37).sin()).collect();
            let b: Vec<f64> = (0..n).map(|i| (i as f64 * 0.11).cos()).collect();
            let naive: f64 = a.iter().zip(&b).map(|(x, y)| x * y).sum();
            assert!((dot(&a, &b) - naive).abs() < 1e-12);
        }
    }

    #[test]
    fn triangular_solves_invert_l() {
        // L = chol of a small SPD matrix, packed by rows.
        let l = [2.0, 0.5, 1.5, -0.3, 0.2, 1.1];
        let b = [1.0, -2.0, 0.5];
        let mut x = [0.0; 3];
        forward_substitute(&l, &b, &mut x);
        // Check L x = b.
        let lx = [
            l[0] * x[0],
            l[1] * x[0] + l[2] * x[1],
            l[3] * x[0] + l[4] * x[1] + l[5] * x[2],
        ];
        for (u, v) in lx.iter().zip(b) {
            assert!((u - v).abs() < 1e-14);
        }
        let mut y = b;
        back_substitute_transposed(&l, &mut y);
        // Check Lᵀ y = b.
        let lty = [
            l[0] * y[0] + l[1] * y[1] + l[3] * y[2],
            l[2] * y[1] + l[4] * y[2],
            l[5] * y[2],
        ];
        for (u, v) in lty.iter().zip(b) {
            assert!((u - v).abs() < 1e-14);
        }
    }
}
