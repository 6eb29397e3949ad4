//! Hot paths of the estimators: the plane fit, one posterior update of each friction
//! strategy, and one explorer step.

use criterion::{BenchmarkId, Criterion, black_box, criterion_group, criterion_main};
use haptic_foothold::estimation::synthetic::slope_normal;
use haptic_foothold::estimation::{
    Explorer, ExplorerSettings, FootMeasurement, FrictionEstimator, FrictionStrategy,
    PlaneFitSettings, fit_plane, surface_frame,
};
use nalgebra::Vector3;

fn plane_fit(c: &mut Criterion) {
    let n = slope_normal(0.3, 0.7);
    let frame = surface_frame(&n);
    let mut group = c.benchmark_group("plane_fit");
    for k in [4usize, 8, 16] {
        let pts: Vec<_> = (0..k)
            .map(|i| {
                let a = std::f64::consts::TAU * i as f64 / k as f64;
                frame * Vector3::new(0.04 * a.cos(), 0.04 * a.sin(), 1e-3 * (i as f64).sin())
            })
            .collect();
        let settings = PlaneFitSettings::default();
        group.bench_with_input(BenchmarkId::from_parameter(k), &pts, |b, pts| {
            b.iter(|| fit_plane(black_box(pts), &Vector3::z(), &settings))
        });
    }
    group.finish();
}

fn friction_update(c: &mut Criterion) {
    let mut group = c.benchmark_group("friction_update");
    for strategy in [FrictionStrategy::paper(), FrictionStrategy::bisection()] {
        let fresh = match FrictionEstimator::new(&strategy) {
            Ok(e) => e,
            Err(e) => panic!("{e}"),
        };
        group.bench_function(strategy.name(), |b| {
            b.iter_batched_ref(
                || fresh.clone(),
                |est| est.observe(black_box(true)),
                criterion::BatchSize::SmallInput,
            )
        });
    }
    group.finish();
}

fn explorer_step(c: &mut Criterion) {
    // An explorer in its approach phase, contact detector running: the common tick.
    let mut ex = match Explorer::new(ExplorerSettings::default()) {
        Ok(e) => e,
        Err(e) => panic!("{e}"),
    };
    let foot = Vector3::new(0.0, 0.0, 0.05);
    if let Err(e) = ex.start(Vector3::zeros(), foot, Vector3::z(), 0.0) {
        panic!("{e}");
    }
    let mut t = 0.0;
    while ex.phase() != haptic_foothold::estimation::ExplorerPhase::Approaching {
        t += 0.0025;
        let m = FootMeasurement {
            time_s: t,
            position_W: foot,
            velocity_W: Vector3::zeros(),
            force_W: Vector3::zeros(),
        };
        if let Err(e) = ex.step(&m) {
            panic!("{e}");
        }
    }
    let m = FootMeasurement {
        time_s: t + 0.0025,
        position_W: foot,
        velocity_W: Vector3::new(0.0, 0.0, -0.15),
        force_W: Vector3::zeros(),
    };
    c.bench_function("explorer_step/approach", |b| {
        b.iter_batched_ref(
            || ex.clone(),
            |ex| ex.step(black_box(&m)),
            criterion::BatchSize::SmallInput,
        )
    });
}

criterion_group!(benches, plane_fit, friction_update, explorer_step);
criterion_main!(benches);
