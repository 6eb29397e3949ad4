//! Friction-coefficient estimation from sliding probes (paper §IV, corrected in DESIGN.md).
//!
//! A probe presses the foot with a tangential/normal force ratio `mu_k` and observes
//! whether it slid: `z = 1` (stuck, no slip) or `z = 0` (slip). A ratio above the true
//! coefficient `mu*` slides the foot, one at or below it does not.

use serde::{Deserialize, Serialize};

use super::error::{EstimationError, Result, in_range, positive};
use super::stats::{incomplete_beta, normal_cdf};

/// The paper's strategy: a linear schedule from `mu_start` down by `step` after each slip,
/// with a Beta posterior `a += z`, `b += 1 - z` from `a = b = 1`; it stops when
/// `P(mu* > mu_k) = 1 - I_{mu_k}(a, b)` exceeds `confidence`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct PaperFriction {
    /// First probed coefficient. Default 1.0 (the paper's).
    pub mu_start: f64,
    /// Decrement after a slip. Default 0.01.
    pub step: f64,
    /// Lowest coefficient probed. Default 0.2 (the paper's).
    pub mu_min: f64,
    /// Stop when `P(mu* > mu_k)` exceeds this, in (0, 1). Default 0.9.
    pub confidence: f64,
    /// Give up after this many slides. Default 200.
    pub max_slides: u32,
}

impl Default for PaperFriction {
    fn default() -> Self {
        Self {
            mu_start: 1.0,
            step: 0.01,
            mu_min: 0.2,
            confidence: 0.9,
            max_slides: 200,
        }
    }
}

/// Bisection on a grid posterior over `mu*`.
///
/// The likelihood of a stick at probe ratio `m` is
/// `P(z = 1 | mu*) = q + (1 - p - q) Phi(((1 + c) mu*/m - 1) / sigma_r)`: the applied ratio
/// is off by a relative Gaussian error `sigma_r`, a foot pushed at most a fraction `c` above
/// `mu*` creeps too slowly for the slip detector and reads as stuck, a slide that would
/// stick reads as a slip with probability `p` (`misdetection`) and one that would slide
/// reads as stuck with probability `q` (`false_stick`; by default one rate, `q = p`). The next probe is the posterior `probe_quantile`; the reported coefficient is
/// the lower quantile `1 - confidence`, so `P(mu* >= mu_est) >= confidence` under the
/// model.
/// It stops when the reported value is within `tolerance` of the posterior median.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct BisectionFriction {
    /// Lower end of the prior (uniform) over `mu*`. Default 0.05.
    pub mu_lo: f64,
    /// Upper end of the prior over `mu*`. Default 1.2.
    pub mu_hi: f64,
    /// Grid cells over `[mu_lo, mu_hi]` (8 to 100 000). Default 460 (0.0025 wide).
    pub grid_cells: usize,
    /// Relative standard deviation of the applied force ratio. Default 0.013: fitted by
    /// maximum likelihood to the simulator's slides (`examples/proprio_eval`, which
    /// prints the fit), the largest of the per-group estimates over the crate's robot, the
    /// compact robot and a heavy-legged test robot at the default and three times the
    /// sensor noise (about 330 slides per group; the pooled 95 % interval was
    /// [0.0075, 0.0115]).
    pub ratio_sigma: f64,
    /// Probability that a slide the model calls stuck reads as a slip (false slip), in
    /// [0, 0.5). Default 0.024: the largest per-group estimate of the same fit (pooled
    /// [0.003, 0.010]). What it mostly covers are slips a few percent below `mu*`, the
    /// safe side.
    pub misdetection: f64,
    /// Probability that a slide the model calls slipped reads as stuck (false stick), in
    /// [0, 0.5). Default 0.024, the same as `misdetection` (one symmetric rate, as fitted).
    /// `examples/proprio_eval` also fits the two apart: on 1716 slides (seed 12) the
    /// false-stick rate came out near 0 (at most 0.0075 a group) and the false-slip rate
    /// up to 0.075, but with rates like those the estimates came out above `mu*` more
    /// often, not less (near the edge the slides of one foothold err together, which a
    /// per-slide fit cannot see), so the default keeps one rate.
    pub false_stick: f64,
    /// Relative excess `c` of the ratio over `mu*` below which a slide creeps too slowly to
    /// read as a slip, in [0, 0.5). Default 0.03 (measured in the simulator: at 1.7 %
    /// over `mu*` the foot creeps at an eighth of the commanded speed, at 3 % at a sixth).
    pub creep_fraction: f64,
    /// Posterior quantile probed next, in (0, 1). Default 0.5 (bisection).
    pub probe_quantile: f64,
    /// `P(mu* >= mu_est)` to guarantee, in (0.5, 1). Default 0.99.
    ///
    /// A calibrated posterior puts `mu_est` above `mu*` in `1 - confidence` of the
    /// footholds. The walk's bar is ≥ 98 % conservative over its ~70–100 stance
    /// footholds per walk: at 0.95 the expected 5 % tail fails it by design (measured: 94.0
    /// and 97.3 % at three times the sensor noise, 99.4 % at the default), at 0.99 the
    /// tail is 1 %, two binomial standard deviations inside the bar for 700 footholds.
    pub confidence: f64,
    /// Stop when `median - mu_est` is at most this. Default 0.0283.
    ///
    /// It is the former 0.02 at confidence 0.95 scaled by `z(0.99) / z(0.95)` = 2.326 /
    /// 1.645: the same posterior width at the stop (a posterior standard deviation of
    /// 0.0122 when it is near normal), so the number of slides stays what it was and only
    /// the reported quantile moves down, by about 0.0083.
    pub tolerance: f64,
    /// Give up after this many slides. Default 40.
    pub max_slides: u32,
}

impl Default for BisectionFriction {
    fn default() -> Self {
        Self {
            mu_lo: 0.05,
            mu_hi: 1.2,
            grid_cells: 460,
            ratio_sigma: 0.013,
            misdetection: 0.024,
            false_stick: 0.024,
            creep_fraction: 0.03,
            probe_quantile: 0.5,
            confidence: 0.99,
            tolerance: 0.0283,
            max_slides: 40,
        }
    }
}

/// Which friction strategy to run.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", deny_unknown_fields)]
pub enum FrictionStrategy {
    /// The paper's linear schedule with a Beta posterior.
    Paper(PaperFriction),
    /// Bisection on a grid posterior over `mu*`.
    Bisection(BisectionFriction),
}

impl Default for FrictionStrategy {
    fn default() -> Self {
        FrictionStrategy::Bisection(BisectionFriction::default())
    }
}

impl FrictionStrategy {
    /// The paper's strategy with its defaults.
    pub fn paper() -> Self {
        FrictionStrategy::Paper(PaperFriction::default())
    }

    /// Bisection with its defaults.
    pub fn bisection() -> Self {
        FrictionStrategy::Bisection(BisectionFriction::default())
    }

    /// A short name: `"paper"` or `"bisection"`.
    pub fn name(&self) -> &'static str {
        match self {
            FrictionStrategy::Paper(_) => "paper",
            FrictionStrategy::Bisection(_) => "bisection",
        }
    }

    /// Checks every field.
    ///
    /// # Errors
    /// [`EstimationError::OutOfRange`] or [`EstimationError::NonFinite`] naming the field.
    pub fn validate(&self) -> Result<()> {
        match self {
            FrictionStrategy::Paper(p) => {
                in_range("mu_min", p.mu_min, 1e-6, 100.0, "(0, 100]")?;
                in_range("mu_start", p.mu_start, p.mu_min, 100.0, "[mu_min, 100]")?;
                positive("step", p.step)?;
                in_range("confidence", p.confidence, 1e-12, 1.0 - 1e-12, "(0, 1)")?;
                count("max_slides", p.max_slides)?;
            }
            FrictionStrategy::Bisection(b) => {
                in_range("mu_lo", b.mu_lo, 0.0, 100.0, "[0, 100]")?;
                in_range("mu_hi", b.mu_hi, b.mu_lo + 1e-6, 100.0, "(mu_lo, 100]")?;
                if !(8..=100_000).contains(&b.grid_cells) {
                    return Err(EstimationError::OutOfRange {
                        what: "grid_cells",
                        value: b.grid_cells as f64,
                        allowed: "[8, 100000]",
                    });
                }
                positive("ratio_sigma", b.ratio_sigma)?;
                in_range("misdetection", b.misdetection, 0.0, 0.5 - 1e-9, "[0, 0.5)")?;
                in_range("false_stick", b.false_stick, 0.0, 0.5 - 1e-9, "[0, 0.5)")?;
                in_range(
                    "creep_fraction",
                    b.creep_fraction,
                    0.0,
                    0.5 - 1e-9,
                    "[0, 0.5)",
                )?;
                in_range(
                    "probe_quantile",
                    b.probe_quantile,
                    1e-6,
                    1.0 - 1e-6,
                    "(0, 1)",
                )?;
                in_range("confidence", b.confidence, 0.5, 1.0 - 1e-9, "[0.5, 1)")?;
                positive("tolerance", b.tolerance)?;
                count("max_slides", b.max_slides)?;
            }
        }
        Ok(())
    }
}

fn count(what: &'static str, n: u32) -> Result<()> {
    if n == 0 {
        Err(EstimationError::OutOfRange {
            what,
            value: 0.0,
            allowed: ">= 1",
        })
    } else {
        Ok(())
    }
}

/// The slip detector's error model for one slide, in the Bisection likelihood
/// `P(z = 1 | mu*) = q + (1 - p - q) Phi(((1 + c) mu*/m - 1) / sigma)` with
/// `sigma² = ratio_sigma² + extra_sigma²`: a slide pushed less than the fraction `c` above
/// `mu*` travels too little in its time to read as a slip, and the detector's own noise
/// blurs that edge by `extra_sigma` (relative).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct SlideLikelihood {
    /// Relative excess `c` of the ratio over `mu*` below which the slide reads as stuck,
    /// in [0, 1].
    pub creep_fraction: f64,
    /// Relative standard deviation of that edge from the detector's noise, in [0, 1].
    pub extra_sigma: f64,
}

impl SlideLikelihood {
    /// Checks every field.
    ///
    /// # Errors
    /// [`EstimationError::OutOfRange`] or [`EstimationError::NonFinite`] naming the field.
    pub fn validate(&self) -> Result<()> {
        in_range("creep_fraction", self.creep_fraction, 0.0, 1.0, "[0, 1]")?;
        in_range("extra_sigma", self.extra_sigma, 0.0, 1.0, "[0, 1]")?;
        Ok(())
    }
}

/// The outcome of a friction estimation.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct FrictionEstimate {
    /// The reported (conservative) friction coefficient.
    pub mu: f64,
    /// The criterion's probability that `mu* >= mu` (Paper: `1 - I_mu(a, b)`; Bisection:
    /// the posterior mass above `mu`).
    pub confidence: f64,
    /// Whether the stopping criterion was met (false: a slide limit or the lowest
    /// coefficient ended it).
    pub converged: bool,
    /// Slides used.
    pub slides: u32,
}

/// State of the paper's strategy.
#[derive(Debug, Clone, PartialEq)]
struct PaperState {
    settings: PaperFriction,
    mu_k: f64,
    a: f64,
    b: f64,
}

/// State of the bisection strategy: log-posterior weights at grid-cell centres.
#[derive(Debug, Clone, PartialEq)]
struct BisectionState {
    settings: BisectionFriction,
    log_weights: Vec<f64>,
    cdf: Vec<f64>,
    probe: f64,
}

#[derive(Debug, Clone, PartialEq)]
enum Inner {
    Paper(PaperState),
    Bisection(BisectionState),
}

/// A friction estimator: ask [`FrictionEstimator::next_ratio`], slide with that
/// tangential/normal ratio, report the outcome with [`FrictionEstimator::observe`],
/// until [`FrictionEstimator::is_done`].
///
/// All storage is allocated at construction; an update allocates nothing.
#[derive(Debug, Clone, PartialEq)]
pub struct FrictionEstimator {
    inner: Inner,
    slides: u32,
    done: bool,
    converged: bool,
}

impl FrictionEstimator {
    /// A new estimator running `strategy`.
    ///
    /// # Errors
    /// A validation error of the strategy's settings.
    pub fn new(strategy: &FrictionStrategy) -> Result<Self> {
        strategy.validate()?;
        let inner = match strategy {
            FrictionStrategy::Paper(p) => Inner::Paper(PaperState {
                settings: *p,
                mu_k: p.mu_start,
                a: 1.0,
                b: 1.0,
            }),
            FrictionStrategy::Bisection(b) => {
                let mut state = BisectionState {
                    settings: *b,
                    log_weights: vec![0.0; b.grid_cells],
                    cdf: vec![0.0; b.grid_cells + 1],
                    probe: 0.0,
                };
                state.refresh();
                Inner::Bisection(state)
            }
        };
        Ok(Self {
            inner,
            slides: 0,
            done: false,
            converged: false,
        })
    }

    /// Starts over with the prior, keeping the storage (allocates nothing).
    pub fn reset(&mut self) {
        match &mut self.inner {
            Inner::Paper(p) => {
                p.mu_k = p.settings.mu_start;
                p.a = 1.0;
                p.b = 1.0;
            }
            Inner::Bisection(b) => {
                b.log_weights.iter_mut().for_each(|w| *w = 0.0);
                b.refresh();
            }
        }
        self.slides = 0;
        self.done = false;
        self.converged = false;
    }

    /// The tangential/normal force ratio to apply in the next slide.
    pub fn next_ratio(&self) -> f64 {
        match &self.inner {
            Inner::Paper(p) => p.mu_k,
            Inner::Bisection(b) => b.probe,
        }
    }

    /// Whether the estimation has ended.
    pub fn is_done(&self) -> bool {
        self.done
    }

    /// Slides observed so far.
    pub fn slides(&self) -> u32 {
        self.slides
    }

    /// Records the outcome of a slide at ratio [`Self::next_ratio`]: `stuck = true` is the
    /// paper's `z = 1` (no slip). Bisection uses its settings' `creep_fraction` and
    /// `ratio_sigma`; [`Self::observe_slide`] gives a slide its own.
    ///
    /// # Errors
    /// [`EstimationError::WrongPhase`] once the estimation has ended (state unchanged).
    pub fn observe(&mut self, stuck: bool) -> Result<()> {
        self.observe_slide(stuck, None)
    }

    /// Records the outcome of a slide as [`Self::observe`], with the slip detector's own
    /// error model for this slide (Bisection only; the paper's strategy counts outcomes).
    /// `None` uses the settings'.
    ///
    /// # Errors
    /// [`EstimationError::WrongPhase`] once the estimation has ended;
    /// [`EstimationError::OutOfRange`] or [`EstimationError::NonFinite`] for a bad
    /// likelihood (state unchanged in both cases).
    pub fn observe_slide(
        &mut self,
        stuck: bool,
        likelihood: Option<SlideLikelihood>,
    ) -> Result<()> {
        if let Some(l) = likelihood {
            l.validate()?;
        }
        if self.done {
            return Err(EstimationError::WrongPhase {
                phase: "done",
                action: "observe a slide",
            });
        }
        self.slides += 1;
        let z = if stuck { 1.0 } else { 0.0 };
        let (converged, limit) = match &mut self.inner {
            Inner::Paper(p) => {
                p.a += z;
                p.b += 1.0 - z;
                let at_floor = p.mu_k <= p.settings.mu_min;
                if !stuck {
                    p.mu_k = (p.mu_k - p.settings.step).max(p.settings.mu_min);
                }
                // Only a stick can end it: the reported value is then a probed, held ratio.
                let converged = stuck && p.confidence_above(p.mu_k) > p.settings.confidence;
                // A slip at the floor cannot be followed by a lower probe.
                let floor_slip = !stuck && at_floor;
                (
                    converged,
                    floor_slip || self.slides >= p.settings.max_slides,
                )
            }
            Inner::Bisection(b) => {
                let l = likelihood.unwrap_or(SlideLikelihood {
                    creep_fraction: b.settings.creep_fraction,
                    extra_sigma: 0.0,
                });
                b.update(b.probe, stuck, &l);
                b.refresh();
                let median = b.quantile(0.5);
                let lower = b.quantile(1.0 - b.settings.confidence);
                let converged = median - lower <= b.settings.tolerance;
                (converged, self.slides >= b.settings.max_slides)
            }
        };
        self.converged = converged;
        self.done = converged || limit;
        Ok(())
    }

    /// The current estimate (the final one once [`Self::is_done`]).
    pub fn estimate(&self) -> FrictionEstimate {
        let (mu, confidence) = match &self.inner {
            Inner::Paper(p) => (p.mu_k, p.confidence_above(p.mu_k)),
            Inner::Bisection(b) => {
                let mu = b.quantile(1.0 - b.settings.confidence);
                (mu, 1.0 - b.cdf_at(mu))
            }
        };
        FrictionEstimate {
            mu,
            confidence,
            converged: self.converged,
            slides: self.slides,
        }
    }

    /// The posterior density of `mu*` at `mu` (Paper: the Beta density; Bisection: the
    /// grid density), for plots.
    pub fn density(&self, mu: f64) -> f64 {
        match &self.inner {
            Inner::Paper(p) => {
                if !(0.0..=1.0).contains(&mu) {
                    return 0.0;
                }
                let ln_b = statrs::function::beta::ln_beta(p.a, p.b);
                ((p.a - 1.0) * mu.ln() + (p.b - 1.0) * (1.0 - mu).ln() - ln_b).exp()
            }
            Inner::Bisection(b) => {
                let s = &b.settings;
                let width = (s.mu_hi - s.mu_lo) / s.grid_cells as f64;
                if mu < s.mu_lo || mu >= s.mu_hi {
                    return 0.0;
                }
                let i = (((mu - s.mu_lo) / width) as usize).min(s.grid_cells - 1);
                (b.cdf[i + 1] - b.cdf[i]) / width
            }
        }
    }

    /// The `q`-quantile of the posterior of `mu*` (`q = 0.5`: the median), for plots and
    /// recordings. Paper: the Beta posterior's quantile, by bisection of its CDF to 1e-9;
    /// Bisection: the grid posterior's, interpolated within a cell.
    ///
    /// # Errors
    /// [`EstimationError::OutOfRange`] for `q` outside `[0, 1]` or NaN.
    pub fn quantile(&self, q: f64) -> Result<f64> {
        if !(0.0..=1.0).contains(&q) {
            return Err(EstimationError::OutOfRange {
                what: "quantile q",
                value: q,
                allowed: "[0, 1]",
            });
        }
        Ok(match &self.inner {
            Inner::Paper(p) => {
                let (mut lo, mut hi) = (0.0_f64, 1.0_f64);
                while hi - lo > 1e-9 {
                    let mid = 0.5 * (lo + hi);
                    if incomplete_beta(mid, p.a, p.b) < q {
                        lo = mid;
                    } else {
                        hi = mid;
                    }
                }
                0.5 * (lo + hi)
            }
            Inner::Bisection(b) => b.quantile(q),
        })
    }

    /// The criterion's probability `P(mu* > mu)` under the current posterior.
    pub fn probability_above(&self, mu: f64) -> f64 {
        match &self.inner {
            Inner::Paper(p) => p.confidence_above(mu),
            Inner::Bisection(b) => 1.0 - b.cdf_at(mu),
        }
    }
}

impl PaperState {
    fn confidence_above(&self, mu: f64) -> f64 {
        1.0 - incomplete_beta(mu, self.a, self.b)
    }
}

impl BisectionState {
    fn cell_centre(&self, i: usize) -> f64 {
        let s = &self.settings;
        s.mu_lo + (i as f64 + 0.5) * (s.mu_hi - s.mu_lo) / s.grid_cells as f64
    }

    fn update(&mut self, ratio: f64, stuck: bool, l: &SlideLikelihood) {
        let s = self.settings;
        let sigma = (s.ratio_sigma * s.ratio_sigma + l.extra_sigma * l.extra_sigma).sqrt();
        for i in 0..self.log_weights.len() {
            let mu = self.cell_centre(i);
            let p_stick = normal_cdf(((1.0 + l.creep_fraction) * mu / ratio - 1.0) / sigma);
            // `1 - (p + q)`: with `q = p` exactly the former `1 - 2p` (doubling is exact).
            let p_z1 = s.false_stick + (1.0 - (s.misdetection + s.false_stick)) * p_stick;
            let like = if stuck { p_z1 } else { 1.0 - p_z1 };
            self.log_weights[i] += like.max(1e-300).ln();
        }
    }

    /// Recomputes the cumulative distribution and the next probe from the weights.
    fn refresh(&mut self) {
        let max = self
            .log_weights
            .iter()
            .copied()
            .fold(f64::NEG_INFINITY, f64::max);
        let mut total = 0.0;
        self.cdf[0] = 0.0;
        for i in 0..self.log_weights.len() {
            // Keep the weights bounded so they never underflow over many updates.
            self.log_weights[i] -= max;
            total += self.log_weights[i].exp();
            self.cdf[i + 1] = total;
        }
        for c in self.cdf.iter_mut() {
            *c /= total;
        }
        self.probe = self.quantile(self.settings.probe_quantile);
    }

    /// The posterior quantile `q` (piecewise-linear CDF over the grid cells).
    fn quantile(&self, q: f64) -> f64 {
        let s = &self.settings;
        let width = (s.mu_hi - s.mu_lo) / s.grid_cells as f64;
        let i = self.cdf.partition_point(|&c| c < q).clamp(1, s.grid_cells);
        let (c0, c1) = (self.cdf[i - 1], self.cdf[i]);
        let frac = if c1 > c0 { (q - c0) / (c1 - c0) } else { 0.5 };
        s.mu_lo + ((i - 1) as f64 + frac.clamp(0.0, 1.0)) * width
    }

    /// The posterior CDF at `mu`.
    fn cdf_at(&self, mu: f64) -> f64 {
        let s = &self.settings;
        let width = (s.mu_hi - s.mu_lo) / s.grid_cells as f64;
        if mu <= s.mu_lo {
            return 0.0;
        }
        if mu >= s.mu_hi {
            return 1.0;
        }
        let x = (mu - s.mu_lo) / width;
        let i = (x as usize).min(s.grid_cells - 1);
        let frac = x - i as f64;
        self.cdf[i] + frac * (self.cdf[i + 1] - self.cdf[i])
    }
}
