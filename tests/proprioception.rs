//! Proprioception on a robot with heavy legs: the momentum observer's foot force stays
//! near zero while a heavy leg lags its swing target in the air, where the static residual
//! reads the swing impedance's pull as a ground force; and the exploration's contacts lie
//! on the true surface.
#![cfg(feature = "sim")]

use haptic_foothold::locomotion::{RobotFile, static_foot_force};
use haptic_foothold::sim::observe::{SimObserver, TickView};
use haptic_foothold::sim::{ProbeSite, TrialSettings, run_exploration_trial_observed};
use haptic_foothold::wbc::{Leg, RobotData, RobotModel};

fn heavy() -> (RobotModel, TrialSettings) {
    let path = concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/tests/fixtures/heavy_legs.toml"
    );
    let file = RobotFile::load(path).unwrap();
    let settings = TrialSettings {
        robot_gait: Some(file.gait.clone()),
        ..Default::default()
    };
    (file.model().unwrap(), settings)
}

/// The largest ground force along +z each estimate reads while the probing foot is in the
/// air (no simulated contact for three observer time constants, 60 ms: the estimate of a
/// touch it just left decays with that lag; its sphere at least 5 mm above the ground).
struct InTheAir {
    model: RobotModel,
    data: RobotData,
    leg: Leg,
    radius: f64,
    observer_max_n: f64,
    static_max_n: f64,
    ticks: u32,
    last_contact_s: f64,
}

impl SimObserver for InTheAir {
    fn on_tick(&mut self, tick: &TickView<'_>) {
        let Some(probe) = tick.probe else {
            return;
        };
        let truth = tick.world.ground_truth();
        let foot = &truth.feet[self.leg.index()];
        if foot.normal_force() > 0.0 {
            self.last_contact_s = truth.time_s;
        }
        if truth.time_s - self.last_contact_s < 0.06 || foot.p_WF.z - self.radius < 0.005 {
            return;
        }
        let s = &truth.state;
        self.model
            .update(&mut self.data, &s.p_WB, &s.R_WB, &s.q)
            .unwrap();
        let observed = probe.observer().foot_force_W(&self.data).z;
        let residual = static_foot_force(&self.data, self.leg, s).z;
        self.observer_max_n = self.observer_max_n.max(observed);
        self.static_max_n = self.static_max_n.max(residual);
        self.ticks += 1;
    }
}

#[test]
fn a_heavy_leg_lagging_its_swing_reads_no_force_and_touches_the_true_surface() {
    let (model, base) = heavy();
    let threshold = base.explorer.detector.force_threshold_n;
    for leg in [Leg::RightFront, Leg::LeftHind] {
        let mut settings = base.clone();
        settings.leg = leg;
        let radius = model.leg(leg).foot_radius.unwrap_or(0.0);
        let mut watch = InTheAir {
            model: model.clone(),
            data: model.make_data(),
            leg,
            radius,
            observer_max_n: f64::NEG_INFINITY,
            static_max_n: f64::NEG_INFINITY,
            ticks: 0,
            last_contact_s: f64::NEG_INFINITY,
        };
        let site = ProbeSite {
            inclination_rad: 0.0,
            direction_rad: 0.0,
            mu: 0.6,
        };
        let r = run_exploration_trial_observed(&model, &site, &settings, true, 3, Some(&mut watch))
            .unwrap();
        println!(
            "{}: {} ticks in the air, observer max {:.2} N, static residual max {:.2} N; \
             planar {}, mu {:.3}",
            leg.short_name(),
            watch.ticks,
            watch.observer_max_n,
            watch.static_max_n,
            r.estimate.classification.is_planar(),
            r.estimate.mu
        );
        assert!(watch.ticks > 100, "{} ticks in the air", watch.ticks);
        // The observer never reaches the touch threshold in the air (noise and the trunk's
        // own motion, which it neglects, give a few newtons) ...
        assert!(
            watch.observer_max_n < threshold,
            "observer {} N",
            watch.observer_max_n
        );
        // ... where the static residual reads the lagging leg's own pull as a ground force.
        assert!(
            watch.static_max_n > threshold,
            "static {} N, observer {} N",
            watch.static_max_n,
            watch.observer_max_n
        );
        // Every recorded contact lies on the flat tile (z = 0), within 2 mm.
        for c in r.estimate.contacts() {
            let off = c.z - radius;
            assert!(off.abs() <= 2e-3, "contact {c} is {off} m off the surface");
        }
        assert!(r.estimate.classification.is_planar() && !r.fell);
        assert!(
            r.estimate.mu <= site.mu,
            "mu {} above {}",
            r.estimate.mu,
            site.mu
        );
    }
}

/// The crate's robot and trial settings.
fn quadruped() -> (RobotModel, TrialSettings) {
    let path = concat!(env!("CARGO_MANIFEST_DIR"), "/assets/quadruped.toml");
    let file = RobotFile::load(path).unwrap();
    (file.model().unwrap(), TrialSettings::default())
}

#[test]
fn a_creeping_slide_is_not_taken_for_a_stick() {
    // The first Bisection probe is at 0.625 (the prior's median): on mu* 0.61 it is 2.4 %
    // over, where the foot only creeps. The estimate must stay at or below mu*.
    for (model, settings) in [quadruped(), heavy()] {
        let site = ProbeSite {
            inclination_rad: 0.0,
            direction_rad: 0.0,
            mu: 0.61,
        };
        let r = haptic_foothold::sim::run_exploration_trial(&model, &site, &settings, true, 11)
            .unwrap();
        println!(
            "{:.1} kg: mu {:.3} after {} slides ({:?})",
            model.total_mass(),
            r.estimate.mu,
            r.estimate.slides,
            r.slides.first()
        );
        let first = r.slides.first().expect("a slide was made");
        // The precondition: the probe is 2.4 % over mu* (with the tilt prior the first
        // probe is the median of the slide's stick limit, 0.625 to within the tilt's
        // curvature, about 3e-5).
        assert!(
            (first.ratio - 0.625).abs() < 1e-3,
            "first probe {}",
            first.ratio
        );
        assert!(
            !first.stuck,
            "the creeping first slide read as stuck: {first:?}"
        );
        assert!(
            r.estimate.slides > 0 && r.estimate.mu <= site.mu,
            "mu {}",
            r.estimate.mu
        );
        assert!(site.mu - r.estimate.mu < 0.05, "mu {}", r.estimate.mu);
    }
}

#[test]
fn slides_with_three_times_the_noise_stay_conservative() {
    for (model, mut settings) in [quadruped(), heavy()] {
        settings.noise_scale = 3.0;
        for (seed, mu) in [(21, 0.45), (22, 0.85)] {
            let site = ProbeSite {
                inclination_rad: 0.0,
                direction_rad: 0.0,
                mu,
            };
            let r =
                haptic_foothold::sim::run_exploration_trial(&model, &site, &settings, true, seed)
                    .unwrap();
            println!(
                "{:.1} kg, mu* {mu}: mu {:.3}, {} slides, noise {:.2} mm, planar {}",
                model.total_mass(),
                r.estimate.mu,
                r.estimate.slides,
                r.estimate.position_noise_m * 1e3,
                r.estimate.classification.is_planar()
            );
            assert!(r.estimate.classification.is_planar() && !r.fell);
            // The noise is measured, not assumed: about three times the default's.
            assert!(
                r.estimate.position_noise_m > 1.5e-3,
                "{}",
                r.estimate.position_noise_m
            );
            assert!(
                r.estimate.slides > 0 && r.estimate.mu <= mu,
                "mu {}",
                r.estimate.mu
            );
            for s in &r.slides {
                // A slide pushed clearly over mu* (beyond its creep fraction) reads as a slip.
                let excess = 1.0 - mu / s.ratio;
                if excess > s.creep_fraction / (1.0 + s.creep_fraction) + 0.02 {
                    assert!(!s.stuck, "slide {s:?} over mu* {mu} read as stuck");
                }
            }
        }
    }
}

/// At three times the noise the slide's impedance force carries `K σ_p + D σ_v` of noise
/// per tick, and the normal force follows it at the ratio. Filtered
/// (`SlideSettings::force_filter_s`), no slide clearly below mu* moves and the estimate
/// lands within 0.05 below mu*.
///
/// This trial was found by `proprio_eval` when rapier solved friction in its relax pass
/// only: unfiltered, the contact force chattered between nothing and 40 N at 400 Hz, slides
/// 10–30 % below mu* 1.0 slid 4–27 mm and the estimate was 0.83. With friction in both
/// passes (`PhysicsSettings::friction_in_bias_pass`, the default) the unfiltered trial's
/// slides below mu* hold too; the filter stays for the force noise it removes.
#[test]
fn a_noisy_slide_force_does_not_chatter_the_foot_off_its_stick() {
    let (model, mut settings) = quadruped();
    let path = concat!(env!("CARGO_MANIFEST_DIR"), "/assets/quadruped.toml");
    settings.robot_gait = Some(RobotFile::load(path).unwrap().gait);
    settings.leg = Leg::LeftHind;
    settings.noise_scale = 3.0;
    let mu = 1.0;
    let site = ProbeSite {
        inclination_rad: 0.0,
        direction_rad: 0.0,
        mu,
    };
    let run = |settings: &TrialSettings| {
        haptic_foothold::sim::run_exploration_trial(
            &model,
            &site,
            settings,
            true,
            785977769701668047,
        )
        .unwrap()
    };
    let r = run(&settings);
    for s in &r.slides {
        println!(
            "ratio {:.4} stuck {} displacement {:.2} mm",
            s.ratio,
            s.stuck,
            s.displacement_m * 1e3
        );
        if s.ratio < 0.95 * mu {
            assert!(s.stuck, "slide {s:?} 5 % below mu* {mu} read as a slip");
        }
    }
    assert!(!r.fell && r.estimate.slides > 0);
    assert!(
        r.estimate.mu <= mu && r.estimate.mu >= mu - 0.05,
        "mu {}",
        r.estimate.mu
    );
}
