//! The effective friction of a sphere foot is its tile's: pushed with `|f_t| / f_n`
//! 1 % above the tile's mu the foot slides, 1 % below it sticks, for mu in
//! {0.3, 0.5, 0.8}, on a flat and on a tilted tile. The foot is the robot's foot
//! collider on the multibody contact path ([`FootProbe`]).
#![cfg(feature = "sim")]
#![allow(non_snake_case)]

use haptic_foothold::sim::{FootProbe, SimSettings, TerrainSettings, TileSpec};
use nalgebra::Vector3;

const NORMAL_FORCE_N: f64 = 50.0;

/// Tangential displacement of the foot centre over the push, m, its part over the last
/// 0.2 s, m, and the tangential/normal ratio of the ground-truth contact force at the
/// end, for a push of `ratio · mu` on a tile.
fn push(tile: TileSpec, ratio: f64) -> (f64, f64, f64) {
    let settings = SimSettings {
        terrain: TerrainSettings::FixedTiles(vec![tile]),
        ..Default::default()
    };
    let mut probe = FootProbe::new(&settings, 0.03, 0.15, 0.0, 0.0).unwrap();
    let n = tile.normal().into_inner();
    // A tangent of the tile, not aligned with the slope, so gravity's share is off-axis.
    let t = (Vector3::new(0.6, 0.8, 0.0) - n * n.dot(&Vector3::new(0.6, 0.8, 0.0))).normalize();
    let f_t = ratio * tile.mu * NORMAL_FORCE_N;
    let holder = |s: f64, probe: &FootProbe| {
        // Total non-contact force on the foot: press along -n, push along t.
        -n * NORMAL_FORCE_N + t * (f_t * s) - probe.gravity_force()
    };
    // Press for 0.1 s, ramp the push over 0.1 s, hold it for 0.4 s.
    let mut p_start = probe.position();
    let mut p_late = p_start;
    for step in 0..600 {
        let time = step as f64 * 1e-3;
        if step == 100 {
            p_start = probe.position();
        }
        if step == 400 {
            p_late = probe.position();
        }
        let s = ((time - 0.1) / 0.1).clamp(0.0, 1.0);
        probe.set_force(holder(s, &probe)).unwrap();
        probe.step().unwrap();
    }
    let tangential = |d: Vector3<f64>| (d - n * n.dot(&d)).norm();
    let c = probe.contact();
    let fn_ = c.normal_force();
    let ratio_out = (c.f_W - c.normal_W * fn_).norm() / fn_;
    (
        tangential(probe.position() - p_start),
        tangential(probe.position() - p_late),
        ratio_out,
    )
}

fn tiles(mu: f64) -> [TileSpec; 2] {
    let flat = TileSpec::flat([0.0, 0.0], [4.0, 4.0], mu);
    let tilted = TileSpec {
        inclination_rad: 0.25,
        direction_rad: 2.0,
        ..flat
    };
    [flat, tilted]
}

#[test]
fn slides_above_mu_and_sticks_below() {
    for mu in [0.3, 0.5, 0.8] {
        for tile in tiles(mu) {
            let (slide, _, slide_ratio) = push(tile, 1.01);
            let (stick, stick_late, stick_ratio) = push(tile, 0.99);
            println!(
                "mu {mu}, tile inclination {}: push 1.01 mu -> slides {:.2} mm (contact |f_t|/f_n = {:.5}); push 0.99 mu -> {:.4} mm, {:.1e} mm in the last 0.2 s (contact |f_t|/f_n = {:.5})",
                tile.inclination_rad,
                1e3 * slide,
                slide_ratio,
                1e3 * stick,
                1e3 * stick_late,
                stick_ratio
            );
            assert!(
                slide > 10e-3,
                "mu {mu}: 1 % above mu should slide, moved {slide} m"
            );
            // Sticking: the contact's compliance gives way a few µm under the load, then
            // the foot stands still.
            assert!(
                stick < 50e-6,
                "mu {mu}: 1 % below mu should stick, moved {stick} m"
            );
            assert!(stick_late < 1e-6, "mu {mu}: creeping {stick_late} m");
            // The contact force saturates at the tile's cone while sliding and
            // balances the push while sticking.
            assert!(
                (slide_ratio - mu).abs() < 1e-3 * mu,
                "sliding ratio {slide_ratio}"
            );
            assert!(
                (stick_ratio - 0.99 * mu).abs() < 1e-3 * mu,
                "sticking ratio {stick_ratio}"
            );
        }
    }
}

#[test]
fn slip_threshold_is_within_a_fraction_of_a_percent() {
    // Bisection of the push ratio at which the flat-ground foot starts to slide.
    for mu in [0.3, 0.5, 0.8] {
        let tile = tiles(mu)[0];
        let (mut lo, mut hi) = (0.99, 1.01);
        for _ in 0..8 {
            let mid = 0.5 * (lo + hi);
            if push(tile, mid).0 > 1e-3 {
                hi = mid;
            } else {
                lo = mid;
            }
        }
        println!("mu {mu}: the foot starts to slide between {lo:.5} mu and {hi:.5} mu");
        assert!(lo > 0.995 && hi < 1.005);
    }
}
