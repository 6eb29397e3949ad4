//! The exact cone against the 4-sided inscribed pyramid (the open-source controllers'
//! model) on 1000 seeded wrenches that the cone can produce: the cone tracks every one
//! exactly; the pyramid, a subset of the cone, cannot track some. Prints the rate.

mod common;

use haptic_foothold::wbc::{
    ConeMode, FrictionModel, StanceForceSettings, StanceForceSolver, StanceProblem, Tracking,
    WbcError,
};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

#[test]
fn pyramid_fails_some_wrenches_the_cone_tracks() {
    let base = StanceForceSettings {
        cone_mode: ConeMode::Nominal,
        ..Default::default()
    };
    let mut cone = StanceForceSolver::new(base.clone()).unwrap();
    let mut pyramid = StanceForceSolver::new(StanceForceSettings {
        friction_model: FrictionModel::InscribedPyramid,
        ..base
    })
    .unwrap();
    let mut rng = ChaCha8Rng::seed_from_u64(2024);
    let n = 1000;
    let mut pyramid_fails = 0;
    for _ in 0..n {
        let (inst, w) = common::comparison_instance(&mut rng);
        let pb = StanceProblem {
            contacts: inst.contacts,
            p_WCom: inst.p_WCom,
            wrench_des: w,
            external: &[],
            tracking: Tracking::Exact,
        };
        let c = cone.solve(&pb);
        assert!(c.is_ok(), "cone failed a wrench made of cone forces: {c:?}");
        match pyramid.solve(&pb) {
            Ok(sol) => {
                // A pyramid answer lies inside the pyramid, hence inside the cone.
                for i in 0..4 {
                    if let Some(ct) = &inst.contacts[i] {
                        let f = sol.f_W[i];
                        assert!(ct.cone.margin(&f) >= -1e-7 * f.norm());
                    }
                }
            }
            Err(WbcError::Infeasible { .. }) => pyramid_fails += 1,
            Err(e) => panic!("pyramid: {e:?}"),
        }
    }
    let rate = pyramid_fails as f64 / n as f64;
    println!(
        "pyramid cannot track {pyramid_fails} of {n} wrenches the cone tracks ({:.1} %)",
        100.0 * rate
    );
    assert!(pyramid_fails > 0 && pyramid_fails < n);
}
