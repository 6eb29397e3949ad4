//! Contact detection from proprioception, and the explorer's zero-allocation tick.

use std::alloc::{GlobalAlloc, Layout, System};
use std::sync::atomic::{AtomicUsize, Ordering};

use haptic_foothold::estimation::{
    ContactDetector, ContactDetectorSettings, EstimationError, Explorer, ExplorerSettings,
    FootMeasurement,
};
use nalgebra::Vector3;

/// Counts allocations made on the thread that has counting switched on.
struct Counting;

static ALLOCATIONS: AtomicUsize = AtomicUsize::new(0);
thread_local! {
    static COUNTING: std::cell::Cell<bool> = const { std::cell::Cell::new(false) };
}

unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        if COUNTING.with(|c| c.get()) {
            ALLOCATIONS.fetch_add(1, Ordering::SeqCst);
        }
        unsafe { System.alloc(layout) }
    }
    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        unsafe { System.dealloc(ptr, layout) }
    }
}

#[global_allocator]
static GLOBAL: Counting = Counting;

#[test]
fn contact_is_confirmed_after_the_debounce_at_the_mean_position() {
    let settings = ContactDetectorSettings {
        debounce_samples: 4,
        ..Default::default()
    };
    let mut d = ContactDetector::new(settings).unwrap();
    let n = Vector3::z();
    let pressed = Vector3::new(0.0, 0.0, 20.0);
    let still = Vector3::zeros();
    // Moving down fast: no contact whatever the force.
    for _ in 0..10 {
        let got = d
            .update(
                &Vector3::zeros(),
                &Vector3::new(0.0, 0.0, -0.2),
                &pressed,
                &n,
            )
            .unwrap();
        assert_eq!(got, None);
    }
    // Three still, pressed samples, then a bounce: the count starts over.
    for i in 0..3 {
        assert_eq!(
            d.update(
                &Vector3::new(0.0, 0.0, i as f64 * 1e-4),
                &still,
                &pressed,
                &n
            )
            .unwrap(),
            None
        );
    }
    assert_eq!(
        d.update(&Vector3::zeros(), &still, &Vector3::zeros(), &n)
            .unwrap(),
        None
    );
    let mut result = None;
    for i in 0..4 {
        result = d
            .update(
                &Vector3::new(0.01, 0.0, i as f64 * 1e-3),
                &still,
                &pressed,
                &n,
            )
            .unwrap();
        if i < 3 {
            assert_eq!(result, None);
        }
    }
    let c = result.unwrap();
    assert!((c - Vector3::new(0.01, 0.0, 1.5e-3)).norm() < 1e-15);
}

#[test]
fn detector_rejects_bad_numbers_and_settings() {
    let mut d = ContactDetector::new(ContactDetectorSettings::default()).unwrap();
    let before = d;
    let bad = Vector3::new(f64::NAN, 0.0, 0.0);
    let ok = Vector3::zeros();
    assert!(matches!(
        d.update(&bad, &ok, &ok, &Vector3::z()),
        Err(EstimationError::NonFinite { .. })
    ));
    assert_eq!(d, before);
    for s in [
        ContactDetectorSettings {
            force_threshold_n: 0.0,
            ..Default::default()
        },
        ContactDetectorSettings {
            speed_threshold_mps: -1.0,
            ..Default::default()
        },
        ContactDetectorSettings {
            debounce_samples: 0,
            ..Default::default()
        },
        ContactDetectorSettings {
            max_contact_error_m: 0.0,
            ..Default::default()
        },
        ContactDetectorSettings {
            max_contact_error_m: f64::NAN,
            ..Default::default()
        },
    ] {
        assert!(ContactDetector::new(s).is_err());
    }
}

#[test]
fn explorer_step_allocates_nothing() {
    let mut ex = Explorer::new(ExplorerSettings::default()).unwrap();
    // A foot that hits flat ground at z = 0 and sticks there: the explorer goes through
    // transfers, approaches, contacts, fits, settles and slides.
    ex.start(
        Vector3::zeros(),
        Vector3::new(0.0, 0.0, 0.05),
        Vector3::z(),
        0.0,
    )
    .unwrap();
    let mut p = Vector3::new(0.0, 0.0, 0.05);
    let mut t = 0.0;
    let mut phases = std::collections::BTreeSet::new();
    ALLOCATIONS.store(0, Ordering::SeqCst);
    for _ in 0..4000 {
        t += 0.0025;
        let below = p.z < 0.0;
        let m = FootMeasurement {
            time_s: t,
            position_W: Vector3::new(p.x, p.y, p.z.max(0.0)),
            velocity_W: Vector3::zeros(),
            force_W: if below {
                Vector3::new(0.0, 0.0, -p.z * 3000.0)
            } else {
                Vector3::zeros()
            },
        };
        COUNTING.with(|c| c.set(true));
        let cmd = ex.step(&m);
        let phase = ex.phase();
        COUNTING.with(|c| c.set(false));
        p = cmd.unwrap().position_W;
        phases.insert(phase.name());
    }
    assert_eq!(
        ALLOCATIONS.load(Ordering::SeqCst),
        0,
        "the explorer allocated in a step"
    );
    for expected in ["retracting", "approaching", "settling", "sliding"] {
        assert!(phases.contains(expected), "never {expected}: {phases:?}");
    }
}
