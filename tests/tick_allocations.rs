//! Counts heap allocations of a control tick (kinematics + SOCP + torques) after the
//! first, with a counting global allocator.
#![allow(non_snake_case)]

use std::alloc::{GlobalAlloc, Layout, System};
use std::sync::atomic::{AtomicUsize, Ordering};

use haptic_foothold::FrictionCone;
use haptic_foothold::wbc::{
    Controller, ControllerInput, ControllerSettings, LegCommand, RobotModel, RobotState,
    TrunkTarget,
};
use nalgebra::{SVector, UnitQuaternion, Vector3};

struct Counting;
static ALLOCS: AtomicUsize = AtomicUsize::new(0);
unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, l: Layout) -> *mut u8 {
        ALLOCS.fetch_add(1, Ordering::Relaxed);
        unsafe { System.alloc(l) }
    }
    unsafe fn dealloc(&self, p: *mut u8, l: Layout) {
        unsafe { System.dealloc(p, l) }
    }
}
#[global_allocator]
static GLOBAL: Counting = Counting;

#[test]
fn control_tick_allocation_count() {
    let mut c = Controller::new(
        RobotModel::quadruped().unwrap(),
        ControllerSettings::default(),
    )
    .unwrap();
    let p = Vector3::new(0.0, 0.0, 0.5);
    let q = SVector::<f64, 12>::from_column_slice(&[
        0.0, 0.6, -1.2, 0.0, 0.6, -1.2, 0.0, -0.6, 1.2, 0.0, -0.6, 1.2,
    ]);
    let input = ControllerInput {
        state: RobotState::at_rest(0.0, p, UnitQuaternion::identity(), q),
        trunk: TrunkTarget::hold(p + Vector3::new(0.01, 0.0, 0.0), UnitQuaternion::identity()),
        legs: [LegCommand::Stance(FrictionCone::new(Vector3::z(), 0.6, 0.05).unwrap()); 4],
    };
    c.step(&input).unwrap();
    let before = ALLOCS.load(Ordering::Relaxed);
    for _ in 0..10 {
        c.step(&input).unwrap();
    }
    let per_tick = (ALLOCS.load(Ordering::Relaxed) - before) as f64 / 10.0;
    // The same count for the SOCP alone (clarabel's solve inside).
    let mut solver = haptic_foothold::wbc::StanceForceSolver::new(Default::default()).unwrap();
    let mut contacts = [None; 4];
    for (i, p_WF) in [(0.3, 0.2), (0.3, -0.2), (-0.3, 0.2), (-0.3, -0.2)]
        .iter()
        .enumerate()
    {
        contacts[i] = Some(haptic_foothold::wbc::StanceContact {
            p_WF: Vector3::new(p_WF.0, p_WF.1, -0.45),
            cone: FrictionCone::new(Vector3::z(), 0.6, 0.05).unwrap(),
        });
    }
    let pb = haptic_foothold::wbc::StanceProblem {
        contacts,
        p_WCom: Vector3::zeros(),
        wrench_des: nalgebra::Vector6::new(0.0, 0.0, 343.0, 0.0, 0.0, 0.0),
        external: &[],
        tracking: haptic_foothold::wbc::Tracking::LeastSquares,
    };
    solver.solve(&pb).unwrap();
    let before = ALLOCS.load(Ordering::Relaxed);
    for _ in 0..10 {
        solver.solve(&pb).unwrap();
    }
    let per_solve = (ALLOCS.load(Ordering::Relaxed) - before) as f64 / 10.0;
    println!("heap allocations per control tick: {per_tick}, per SOCP solve: {per_solve}");
    // Everything but clarabel's solve() is allocation-free: a tick allocates no more
    // than the solve inside it (clarabel makes 1 small allocation per solve, measured).
    assert!(per_tick <= per_solve, "tick {per_tick} > solve {per_solve}");
    assert!(per_solve <= 1.0, "{per_solve} allocations per solve");
}
