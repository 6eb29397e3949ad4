//! Friction-coefficient estimation from sliding probes (paper §IV, corrected in DESIGN.md).
//!
//! A probe presses the foot with a tangential/normal force ratio `mu_k` and observes
//! whether it slid: `z = 1` (stuck, no slip) or `z = 0` (slip). A ratio above the true
//! coefficient `mu*` slides the foot, one at or below it does not.

use serde::{Deserialize, Serialize};

use super::error::{EstimationError, Result, in_range, positive};
use super::stats::{gauss_hermite_normal, incomplete_beta, normal_cdf};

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
///
/// The posterior is joint over `mu*` and the estimated normal's tilt `δ` along the slide
/// axis (rad; [`FrictionEstimator::set_tilt_sigma`] gives its prior, `N(0, σ_θ²)`, on
/// `tilt_nodes` Gauss–Hermite nodes). A slide of sign `s` along that axis at ratio `m`
/// about the estimated normal pushes at `tan(atan m + s δ)` about the true one, so it
/// sticks iff `m <= tan(atan mu* − s δ)`: the likelihood above with `mu*` replaced by
/// that. A tilt is fixed over a foothold's slides, so the slides that alternate direction
/// see it once each way; the reported value is a quantile of the `mu*` marginal. With a
/// tilt prior the probe is the `probe_quantile` of the stick limit
/// `tan(atan mu* − s δ)` of the next slide's direction `s`
/// ([`FrictionEstimator::next_direction`]): each direction's limit is bisected, where
/// the median of `mu*` alone would sit between the two limits and learn nothing more.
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
    /// Gauss–Hermite nodes of the tilt prior (1 to 41; 1: no tilt model, the posterior
    /// over `mu*` alone). Default 9: exact for the prior's moments to order 17, nodes out
    /// to ±4.5 `σ_θ`; an update then costs `grid_cells × tilt_nodes` normal CDFs (about
    /// 4 000, well under a millisecond, once per slide).
    pub tilt_nodes: usize,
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
            tilt_nodes: 9,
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
                if !(1..=41).contains(&b.tilt_nodes) {
                    return Err(EstimationError::OutOfRange {
                        what: "tilt_nodes",
                        value: b.tilt_nodes as f64,
                        allowed: "[1, 41]",
                    });
                }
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
/// blurs that edge by `extra_sigma` (relative). `direction` is the slide's sign along the
/// axis of the tilt prior ([`FrictionEstimator::set_tilt_sigma`]).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct SlideLikelihood {
    /// Relative excess `c` of the ratio over `mu*` below which the slide reads as stuck,
    /// in [0, 1].
    pub creep_fraction: f64,
    /// Relative standard deviation of that edge from the detector's noise, in [0, 1].
    pub extra_sigma: f64,
    /// The slide's direction along the tilt prior's axis, in [-1, 1]: +1 along it, −1
    /// against it, 0 when the tilt does not apply (the slide tells nothing about it).
    pub direction: f64,
}

impl SlideLikelihood {
    /// Checks every field.
    ///
    /// # Errors
    /// [`EstimationError::OutOfRange`] or [`EstimationError::NonFinite`] naming the field.
    pub fn validate(&self) -> Result<()> {
        in_range("creep_fraction", self.creep_fraction, 0.0, 1.0, "[0, 1]")?;
        in_range("extra_sigma", self.extra_sigma, 0.0, 1.0, "[0, 1]")?;
        in_range("direction", self.direction, -1.0, 1.0, "[-1, 1]")?;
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

/// State of the bisection strategy: log-posterior weights at grid-cell centres × tilt
/// nodes (`log_weights[i * nodes + j]`: cell `i`, node `j`).
#[derive(Debug, Clone, PartialEq)]
struct BisectionState {
    settings: BisectionFriction,
    log_weights: Vec<f64>,
    /// The `mu*` marginal's cumulative distribution at the cell edges.
    cdf: Vec<f64>,
    probe: f64,
    /// Standard-normal Gauss–Hermite nodes and their log weights.
    unit_nodes: Vec<f64>,
    log_prior: Vec<f64>,
    /// `tan δ_j` at the current tilt prior's nodes.
    tilt_tan: Vec<f64>,
    tilt_sigma_rad: f64,
    /// Per tilt node, the cumulative weights over the cells (`(grid_cells + 1)` each,
    /// normalised by the joint total).
    node_cdf: Vec<f64>,
}

#[derive(Debug, Clone, PartialEq)]
enum Inner {
    Paper(PaperState),
    Bisection(BisectionState),
}

/// A friction estimator: ask [`FrictionEstimator::next_ratio`] (and
/// [`FrictionEstimator::next_direction`], the side of the slide axis to slide toward),
/// slide with that tangential/normal ratio, report the outcome with
/// [`FrictionEstimator::observe`] (or [`FrictionEstimator::observe_slide`] with the
/// slide's direction), until [`FrictionEstimator::is_done`]. A caller that knows the
/// normal's tilt uncertainty along the slide axis gives it first with
/// [`FrictionEstimator::set_tilt_sigma`].
///
/// All storage is allocated at construction; an update allocates nothing.
#[derive(Debug, Clone, PartialEq)]
pub struct FrictionEstimator {
    inner: Inner,
    slides: u32,
    done: bool,
    converged: bool,
    /// The next slide's direction along the tilt axis (+1 or −1).
    direction: f64,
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
                let (unit_nodes, weights) = gauss_hermite_normal(b.tilt_nodes);
                let mut state = BisectionState {
                    settings: *b,
                    log_weights: vec![0.0; b.grid_cells * b.tilt_nodes],
                    cdf: vec![0.0; b.grid_cells + 1],
                    probe: 0.0,
                    unit_nodes,
                    log_prior: weights.iter().map(|w| w.max(1e-300).ln()).collect(),
                    tilt_tan: vec![0.0; b.tilt_nodes],
                    tilt_sigma_rad: 0.0,
                    node_cdf: vec![0.0; b.tilt_nodes * (b.grid_cells + 1)],
                };
                state.set_tilt(0.0);
                Inner::Bisection(state)
            }
        };
        Ok(Self {
            inner,
            slides: 0,
            done: false,
            converged: false,
            direction: 1.0,
        })
    }

    /// Starts over with the prior, keeping the storage (allocates nothing). The tilt
    /// prior goes back to none (`σ_θ = 0`): a new foothold has its own normal.
    pub fn reset(&mut self) {
        match &mut self.inner {
            Inner::Paper(p) => {
                p.mu_k = p.settings.mu_start;
                p.a = 1.0;
                p.b = 1.0;
            }
            Inner::Bisection(b) => b.set_tilt(0.0),
        }
        self.direction = 1.0;
        self.slides = 0;
        self.done = false;
        self.converged = false;
    }

    /// Sets the prior of the estimated normal's tilt along the slide axis, `N(0, σ_θ²)`
    /// with `sigma_rad = σ_θ` (rad, in [0, 0.5]), before the first slide (Bisection; the
    /// paper's strategy has no tilt model and ignores it). Slides then give their sign
    /// along that axis in [`SlideLikelihood::direction`]. Allocates nothing.
    ///
    /// # Errors
    /// [`EstimationError::OutOfRange`] or [`EstimationError::NonFinite`] for a bad
    /// `sigma_rad`; [`EstimationError::WrongPhase`] after a slide (state unchanged in both
    /// cases).
    pub fn set_tilt_sigma(&mut self, sigma_rad: f64) -> Result<()> {
        in_range("tilt sigma_rad", sigma_rad, 0.0, 0.5, "[0, 0.5]")?;
        if self.slides > 0 || self.done {
            return Err(EstimationError::WrongPhase {
                phase: "sliding",
                action: "set the tilt prior",
            });
        }
        if let Inner::Bisection(b) = &mut self.inner {
            b.set_tilt(sigma_rad);
        }
        Ok(())
    }

    /// The tilt prior's standard deviation set by [`Self::set_tilt_sigma`], rad (0 for
    /// none or for the paper's strategy).
    pub fn tilt_sigma(&self) -> f64 {
        match &self.inner {
            Inner::Paper(_) => 0.0,
            Inner::Bisection(b) => b.tilt_sigma_rad,
        }
    }

    /// The next slide's direction along the tilt prior's axis: +1 first, then the
    /// opposite of the last slide's [`SlideLikelihood::direction`] (the same after a
    /// slide without one). [`Self::next_ratio`] is the probe for a slide that way.
    pub fn next_direction(&self) -> f64 {
        self.direction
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
        if let Some(l) = likelihood.filter(|l| l.direction != 0.0) {
            self.direction = -l.direction.signum();
        }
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
                    direction: 0.0,
                });
                b.update(b.probe, stuck, &l);
                b.refresh(self.direction);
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

    /// The prior again, with the tilt prior `N(0, sigma_rad²)` on the nodes (before any
    /// slide: the first probe is for direction +1).
    fn set_tilt(&mut self, sigma_rad: f64) {
        self.tilt_sigma_rad = sigma_rad;
        for (t, x) in self.tilt_tan.iter_mut().zip(&self.unit_nodes) {
            *t = (sigma_rad * x).tan();
        }
        let nodes = self.log_prior.len();
        for (k, w) in self.log_weights.iter_mut().enumerate() {
            *w = self.log_prior[k % nodes];
        }
        self.refresh(1.0);
    }

    fn update(&mut self, ratio: f64, stuck: bool, l: &SlideLikelihood) {
        let s = self.settings;
        let sigma = (s.ratio_sigma * s.ratio_sigma + l.extra_sigma * l.extra_sigma).sqrt();
        let log_like = |mu_eff: f64| {
            let p_stick = normal_cdf(((1.0 + l.creep_fraction) * mu_eff / ratio - 1.0) / sigma);
            // `1 - (p + q)`: with `q = p` exactly the former `1 - 2p` (doubling is exact).
            let p_z1 = s.false_stick + (1.0 - (s.misdetection + s.false_stick)) * p_stick;
            let like = if stuck { p_z1 } else { 1.0 - p_z1 };
            like.max(1e-300).ln()
        };
        let nodes = self.tilt_tan.len();
        let tilted = l.direction != 0.0 && self.tilt_sigma_rad > 0.0;
        for i in 0..s.grid_cells {
            let mu = self.cell_centre(i);
            let row = &mut self.log_weights[i * nodes..(i + 1) * nodes];
            if !tilted {
                let ll = log_like(mu);
                row.iter_mut().for_each(|w| *w += ll);
                continue;
            }
            for (w, tan_d) in row.iter_mut().zip(&self.tilt_tan) {
                // `tan(atan mu − s δ)`; past a right angle the slide cannot slip.
                let t = l.direction * tan_d;
                let den = 1.0 + mu * t;
                let mu_eff = if den > 1e-12 { (mu - t) / den } else { 1e6 };
                *w += log_like(mu_eff);
            }
        }
    }

    /// Recomputes the marginal's cumulative distribution and the next probe from the
    /// weights.
    fn refresh(&mut self, direction: f64) {
        let max = self
            .log_weights
            .iter()
            .copied()
            .fold(f64::NEG_INFINITY, f64::max);
        let nodes = self.tilt_tan.len();
        let cells = self.settings.grid_cells;
        let mut total = 0.0;
        self.cdf[0] = 0.0;
        for j in 0..nodes {
            self.node_cdf[j * (cells + 1)] = 0.0;
        }
        for i in 0..cells {
            // Keep the weights bounded so they never underflow over many updates.
            for (j, w) in self.log_weights[i * nodes..(i + 1) * nodes]
                .iter_mut()
                .enumerate()
            {
                *w -= max;
                let e = w.exp();
                total += e;
                let k = j * (cells + 1) + i;
                self.node_cdf[k + 1] = self.node_cdf[k] + e;
            }
            self.cdf[i + 1] = total;
        }
        for c in self.node_cdf.iter_mut() {
            *c /= total;
        }
        for c in self.cdf.iter_mut() {
            *c /= total;
        }
        self.probe = if self.tilt_sigma_rad > 0.0 {
            self.limit_quantile(self.settings.probe_quantile, direction)
        } else {
            self.quantile(self.settings.probe_quantile)
        };
    }

    /// The posterior quantile `q` of the stick limit `tan(atan mu* − s δ)` of a slide in
    /// direction `s`, by bisection of its CDF
    /// `Σ_j P(mu* <= tan(atan v + s δ_j), node j)` to 1e-6 (at least 1e-3: a probe
    /// pushes).
    fn limit_quantile(&self, q: f64, s: f64) -> f64 {
        let set = &self.settings;
        let cells = set.grid_cells;
        let width = (set.mu_hi - set.mu_lo) / cells as f64;
        let cdf = |v: f64| -> f64 {
            let mut p = 0.0;
            for (j, tan_d) in self.tilt_tan.iter().enumerate() {
                let t = s * tan_d;
                let den = 1.0 - v * t;
                let mu = if den > 1e-12 {
                    (v + t) / den
                } else {
                    f64::INFINITY
                };
                let node = &self.node_cdf[j * (cells + 1)..(j + 1) * (cells + 1)];
                p += if mu <= set.mu_lo {
                    0.0
                } else if mu >= set.mu_hi {
                    node[cells]
                } else {
                    let x = (mu - set.mu_lo) / width;
                    let i = (x as usize).min(cells - 1);
                    node[i] + (x - i as f64) * (node[i + 1] - node[i])
                };
            }
            p
        };
        let spread = self.tilt_tan.iter().fold(0.0_f64, |m, t| m.max(t.abs()));
        let (mut lo, mut hi) = (
            1e-3_f64,
            (set.mu_hi + spread) / (1.0 - set.mu_hi * spread).max(1e-3),
        );
        while hi - lo > 1e-6 {
            let mid = 0.5 * (lo + hi);
            if cdf(mid) < q {
                lo = mid;
            } else {
                hi = mid;
            }
        }
        0.5 * (lo + hi)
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
