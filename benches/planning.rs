#![allow(non_snake_case)]
//! The haptic plugin's judgement of one explored foothold: the stance check solves an
//! exact-wrench SOCP for each support triangle the foothold makes with two of the other
//! three feet and each corner of the lateral allowance (3 × 4 = 12 clarabel solves).
//! `plugin_judge_in_stance` times the whole one-shot `judge`; `haptic_plugin/judge_poll_one`
//! times one `poll(1)` of the same judgement spread over ticks (one of its 12 solves; the
//! untimed `begin_judge` starts the next job when one is finished).

use std::time::{Duration, Instant};

use criterion::{BatchSize, Criterion, black_box, criterion_group, criterion_main};
use haptic_foothold::FrictionCone;
use haptic_foothold::estimation::synthetic::slope_normal;
use haptic_foothold::estimation::{Classification, FootholdEstimate, MAX_TOUCHES};
use haptic_foothold::planning::{
    CrawlPlanner, CrawlSettings, FootstepPlanner, HapticPlugin, HapticPluginSettings,
    MAX_JUDGE_SOLVES, NextStance,
};
use haptic_foothold::wbc::{Leg, RobotState, StanceContact};
use nalgebra::{SVector, UnitQuaternion, Vector3};

fn judge(c: &mut Criterion) {
    let crawl = CrawlSettings::default();
    let feet_W = crawl.nominal_feet_B.map(|[x, y]| Vector3::new(x, y, 0.0));
    let state = RobotState::at_rest(
        0.0,
        Vector3::new(0.0, 0.0, 0.46),
        UnitQuaternion::identity(),
        SVector::zeros(),
    );
    let Ok(Some(mut step)) = CrawlPlanner::new(crawl)
        .and_then(|mut p| p.next_step(&state, &feet_W, &Vector3::new(2.0, 0.0, 0.0)))
    else {
        panic!("no step");
    };
    step.leg = Leg::RightFront;
    step.foothold_W = Vector3::new(0.45, -0.216, 0.0);
    let mut contacts = [Vector3::zeros(); MAX_TOUCHES];
    for (k, p) in contacts.iter_mut().enumerate().take(4) {
        let a = std::f64::consts::FRAC_PI_2 * k as f64;
        *p = Vector3::new(0.45 + 0.05 * a.cos(), -0.216 + 0.05 * a.sin(), 0.03);
    }
    let estimate = FootholdEstimate {
        contacts_W: contacts,
        touches: 4,
        normal_W: slope_normal(0.25, 1.0),
        angle_error_bound_rad: 0.02,
        normal_probability: 0.95,
        normal_converged: true,
        classification: Classification::Planar {
            rms_residual_m: 5e-4,
            p_value: 0.5,
        },
        mu: 0.5,
        mu_confidence: 0.95,
        mu_converged: true,
        slides: 8,
        time_used_s: 2.5,
        failure: None,
        centre_contact_W: None,
        position_noise_m: 1.5e-3,
    };
    let Ok(ground) = FrictionCone::new(Vector3::z(), 0.7, 0.02) else {
        panic!("cone");
    };
    let mut feet = [None; 4];
    for l in [Leg::LeftFront, Leg::LeftHind, Leg::RightHind] {
        feet[l.index()] = Some(StanceContact {
            p_WF: feet_W[l.index()],
            cone: ground,
        });
    }
    let stance = NextStance {
        feet,
        p_WCom: Vector3::new(0.0, 0.0, 0.46),
        mass_kg: 35.0,
        com_margin_m: 0.06,
        foot_radius_m: 0.03,
    };
    let fresh = || match HapticPlugin::new(
        CrawlPlanner::new(CrawlSettings::default()).unwrap_or_else(|e| panic!("{e}")),
        HapticPluginSettings::default(),
    ) {
        Ok(p) => p,
        Err(e) => panic!("{e}"),
    };
    c.bench_function("plugin_judge_in_stance", |b| {
        b.iter_batched_ref(
            fresh,
            |p| p.judge(black_box(&step), black_box(&estimate), &stance),
            BatchSize::SmallInput,
        )
    });
    let mut plugin = fresh();
    let begin = |p: &mut HapticPlugin<CrawlPlanner>| {
        if let Err(e) = p.begin_judge(&step, &estimate, &stance) {
            panic!("{e}");
        }
    };
    begin(&mut plugin);
    assert_eq!(plugin.pending_solves(), Some(MAX_JUDGE_SOLVES));
    let mut group = c.benchmark_group("haptic_plugin");
    group.bench_function("judge_poll_one", |b| {
        b.iter_custom(|iters| {
            let mut total = Duration::ZERO;
            for _ in 0..iters {
                if plugin.pending_solves().is_none() {
                    begin(&mut plugin);
                }
                let t = Instant::now();
                let polled = plugin.poll(black_box(1));
                total += t.elapsed();
                if let Err(e) = black_box(polled) {
                    panic!("{e}");
                }
            }
            total
        })
    });
    group.finish();
}

criterion_group!(benches, judge);
criterion_main!(benches);
