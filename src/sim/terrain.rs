//! Terrain: a field of tilted planar tiles ("wedges"), a single slope, or fixed tiles,
//! with the ground truth (normal, friction coefficient, height) queryable at `(x, y)`.
//!
//! A tile is a tilted plane over a rectangle of the world `x`-`y` plane. Its
//! inclination `theta` (rad) and direction `phi` (rad, the azimuth from world `x` toward
//! world `y` in which the surface rises fastest) give the outward unit normal
//! `n = (-sin(theta) cos(phi), -sin(theta) sin(phi), cos(theta))` and the height
//! `z(x, y) = h_c + tan(theta) ((x - x_c) cos(phi) + (y - y_c) sin(phi))` about the
//! tile's centre `(x_c, y_c)` at height `h_c`. Neighbouring tiles of different slopes
//! meet at steps ("edges"), as real wedge fields do.
//!
//! In rapier, every tile is a convex hull (parry) of its 4 top corners and 4 corners of a
//! flat bottom below them; a single slope is one half-space. The friction coefficient of a
//! tile is its collider's friction; the feet use a much higher coefficient with
//! [`CoefficientCombineRule::Min`], so the effective coefficient is the tile's.

use nalgebra::{Unit, Vector3};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rapier3d_f64::prelude::{
    CoefficientCombineRule, ColliderBuilder, ColliderHandle, ColliderSet, InteractionGroups,
};
use serde::{Deserialize, Serialize};

use super::error::{Result, SimError, finite_all, in_range};
use super::math::to_glam;

/// A handle of one terrain tile: its index in [`Terrain::tiles`].
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize, Deserialize)]
pub struct TileId(pub u32);

/// One tile of the terrain as it is built: a tilted plane over a rectangle.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TileSpec {
    /// Centre of the tile's rectangle, world `(x, y)`, m.
    pub center_xy_m: [f64; 2],
    /// Side lengths of the rectangle along world `x` and `y`, m.
    pub size_xy_m: [f64; 2],
    /// Height of the surface at the centre, world `z`, m.
    pub center_height_m: f64,
    /// Inclination `theta` of the plane, rad, in `[0, 1.2]`.
    pub inclination_rad: f64,
    /// Direction `phi` in which the surface rises, rad (azimuth from world `x`).
    pub direction_rad: f64,
    /// Coulomb friction coefficient of the surface, in `[0, 5]`.
    pub mu: f64,
}

impl TileSpec {
    /// A flat tile.
    pub fn flat(center_xy_m: [f64; 2], size_xy_m: [f64; 2], mu: f64) -> Self {
        Self {
            center_xy_m,
            size_xy_m,
            center_height_m: 0.0,
            inclination_rad: 0.0,
            direction_rad: 0.0,
            mu,
        }
    }

    /// Checks every field.
    ///
    /// # Errors
    /// [`SimError::NonFinite`] or [`SimError::OutOfRange`] naming the field.
    pub fn validate(&self) -> Result<()> {
        finite_all("tile center_xy_m", &self.center_xy_m)?;
        for &s in &self.size_xy_m {
            in_range("tile size_xy_m", s, 1e-3, 1e4, "[1e-3, 1e4] m")?;
        }
        in_range(
            "tile center_height_m",
            self.center_height_m,
            -1e3,
            1e3,
            "[-1e3, 1e3] m",
        )?;
        in_range(
            "tile inclination_rad",
            self.inclination_rad,
            0.0,
            1.2,
            "[0, 1.2] rad",
        )?;
        in_range(
            "tile direction_rad",
            self.direction_rad,
            -1e3,
            1e3,
            "[-1e3, 1e3] rad",
        )?;
        in_range("tile mu", self.mu, 0.0, 5.0, "[0, 5]")
    }

    /// Outward unit normal of the tile's plane, world frame.
    pub fn normal(&self) -> Unit<Vector3<f64>> {
        let (st, ct) = self.inclination_rad.sin_cos();
        let (sp, cp) = self.direction_rad.sin_cos();
        Unit::new_normalize(Vector3::new(-st * cp, -st * sp, ct))
    }

    /// Height of the plane at world `(x, y)`, m (also outside the rectangle).
    pub fn plane_height(&self, x: f64, y: f64) -> f64 {
        let (sp, cp) = self.direction_rad.sin_cos();
        let dx = x - self.center_xy_m[0];
        let dy = y - self.center_xy_m[1];
        self.center_height_m + self.inclination_rad.tan() * (dx * cp + dy * sp)
    }

    /// Whether world `(x, y)` lies in the tile's rectangle (edges included).
    pub fn contains(&self, x: f64, y: f64) -> bool {
        (x - self.center_xy_m[0]).abs() <= 0.5 * self.size_xy_m[0]
            && (y - self.center_xy_m[1]).abs() <= 0.5 * self.size_xy_m[1]
    }
}

/// Settings of a random-wedge field: a grid of tiles with random slopes and friction,
/// generated from a seed, with a flat start area.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct RandomWedgeSettings {
    /// Seed of the generator. Default 0.
    pub seed: u64,
    /// Side length of a square tile, m. Default 0.5.
    pub tile_size_m: f64,
    /// Extent of the field along world `x`, `[min, max]`, m. Default `[-1.0, 4.0]`.
    pub x_range_m: [f64; 2],
    /// Extent of the field along world `y`, `[min, max]`, m. Default `[-1.5, 1.5]`.
    pub y_range_m: [f64; 2],
    /// Range of the inclinations, `[min, max]`, rad, drawn uniformly. Default `[0, 0.3]`.
    pub inclination_rad: [f64; 2],
    /// Range of the friction coefficients, `[min, max]`, drawn uniformly. Default `[0.3, 0.9]`.
    pub mu: [f64; 2],
    /// Range of the tiles' centre heights, `[min, max]`, m, drawn uniformly. Default `[0, 0]`.
    pub center_height_m: [f64; 2],
    /// Tiles whose centre lies within this half-size `[x, y]` of the start centre are flat
    /// (at height 0), m. Default `[0.75, 0.5]`.
    pub start_half_extent_m: [f64; 2],
    /// Centre of the flat start area, world `(x, y)`, m. Default `[0, 0]`.
    pub start_center_m: [f64; 2],
    /// Friction coefficient of the start area's tiles. Default 0.7.
    pub start_mu: f64,
}

impl Default for RandomWedgeSettings {
    fn default() -> Self {
        Self {
            seed: 0,
            tile_size_m: 0.5,
            x_range_m: [-1.0, 4.0],
            y_range_m: [-1.5, 1.5],
            inclination_rad: [0.0, 0.3],
            mu: [0.3, 0.9],
            center_height_m: [0.0, 0.0],
            start_half_extent_m: [0.75, 0.5],
            start_center_m: [0.0, 0.0],
            start_mu: 0.7,
        }
    }
}

/// The most tiles a random field may have.
pub const MAX_TILES: usize = 100_000;

fn check_range(
    what: &'static str,
    r: &[f64; 2],
    lo: f64,
    hi: f64,
    allowed: &'static str,
) -> Result<()> {
    in_range(what, r[0], lo, hi, allowed)?;
    in_range(what, r[1], r[0], hi, allowed)
}

impl RandomWedgeSettings {
    /// Whether a tile centred at world `(x, y)`, m, belongs to the flat start area.
    pub fn in_start_area(&self, x: f64, y: f64) -> bool {
        (x - self.start_center_m[0]).abs() <= self.start_half_extent_m[0]
            && (y - self.start_center_m[1]).abs() <= self.start_half_extent_m[1]
    }

    /// Checks every field.
    ///
    /// # Errors
    /// [`SimError::NonFinite`] or [`SimError::OutOfRange`] naming the field.
    pub fn validate(&self) -> Result<()> {
        in_range(
            "tile_size_m",
            self.tile_size_m,
            0.05,
            100.0,
            "[0.05, 100] m",
        )?;
        check_range(
            "x_range_m",
            &self.x_range_m,
            -1e4,
            1e4,
            "min <= max in [-1e4, 1e4] m",
        )?;
        check_range(
            "y_range_m",
            &self.y_range_m,
            -1e4,
            1e4,
            "min <= max in [-1e4, 1e4] m",
        )?;
        check_range(
            "inclination_rad",
            &self.inclination_rad,
            0.0,
            1.2,
            "min <= max in [0, 1.2] rad",
        )?;
        check_range("mu", &self.mu, 0.0, 5.0, "min <= max in [0, 5]")?;
        check_range(
            "center_height_m",
            &self.center_height_m,
            -10.0,
            10.0,
            "min <= max in [-10, 10] m",
        )?;
        for &h in &self.start_half_extent_m {
            in_range("start_half_extent_m", h, 0.0, 1e4, "[0, 1e4] m")?;
        }
        finite_all("start_center_m", &self.start_center_m)?;
        in_range("start_mu", self.start_mu, 0.0, 5.0, "[0, 5]")?;
        let (nx, ny) = self.grid_size();
        let n = nx.saturating_mul(ny);
        if n == 0 || n > MAX_TILES {
            return Err(SimError::OutOfRange {
                what: "number of tiles",
                value: n as f64,
                allowed: "[1, 100000]",
            });
        }
        Ok(())
    }

    /// Number of tiles along `x` and `y`.
    fn grid_size(&self) -> (usize, usize) {
        let n = |r: &[f64; 2]| (((r[1] - r[0]) / self.tile_size_m).ceil().max(1.0)) as usize;
        (n(&self.x_range_m), n(&self.y_range_m))
    }
}

/// Settings of a single slope: one infinite plane through the world origin.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct SlopeSettings {
    /// Inclination, rad, in `[0, 1.2]`. Default 0.2.
    pub inclination_rad: f64,
    /// Direction in which the surface rises, rad (azimuth from world `x`). Default 0.
    pub direction_rad: f64,
    /// Friction coefficient, in `[0, 5]`. Default 0.6.
    pub mu: f64,
}

impl Default for SlopeSettings {
    fn default() -> Self {
        Self {
            inclination_rad: 0.2,
            direction_rad: 0.0,
            mu: 0.6,
        }
    }
}

/// Which terrain to build.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum TerrainSettings {
    /// A random-wedge field (the default).
    RandomWedges(RandomWedgeSettings),
    /// One infinite plane (the paper's slope experiments), a rapier half-space.
    Slope(SlopeSettings),
    /// Fixed tiles, for tests; a point covered by several tiles belongs to the first.
    FixedTiles(Vec<TileSpec>),
}

impl Default for TerrainSettings {
    fn default() -> Self {
        Self::RandomWedges(RandomWedgeSettings::default())
    }
}

impl TerrainSettings {
    /// Flat ground of friction `mu` (one large fixed tile of 20 m × 20 m at height 0).
    pub fn flat(mu: f64) -> Self {
        Self::FixedTiles(vec![TileSpec::flat([0.0, 0.0], [20.0, 20.0], mu)])
    }

    /// Checks the settings.
    ///
    /// # Errors
    /// [`SimError::NonFinite`] or [`SimError::OutOfRange`] naming the field.
    pub fn validate(&self) -> Result<()> {
        match self {
            Self::RandomWedges(s) => s.validate(),
            Self::Slope(s) => {
                in_range(
                    "inclination_rad",
                    s.inclination_rad,
                    0.0,
                    1.2,
                    "[0, 1.2] rad",
                )?;
                in_range(
                    "direction_rad",
                    s.direction_rad,
                    -1e3,
                    1e3,
                    "[-1e3, 1e3] rad",
                )?;
                in_range("mu", s.mu, 0.0, 5.0, "[0, 5]")
            }
            Self::FixedTiles(tiles) => {
                if tiles.is_empty() || tiles.len() > MAX_TILES {
                    return Err(SimError::OutOfRange {
                        what: "number of tiles",
                        value: tiles.len() as f64,
                        allowed: "[1, 100000]",
                    });
                }
                tiles.iter().try_for_each(TileSpec::validate)
            }
        }
    }
}

/// The ground truth of the surface at one point.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SurfaceSample {
    /// The tile under the point.
    pub tile: TileId,
    /// Outward unit normal of the tile, world frame.
    pub normal_W: Unit<Vector3<f64>>,
    /// The tile's friction coefficient.
    pub mu: f64,
    /// Height of the tile's surface at the point, world `z`, m.
    pub height_m: f64,
}

#[derive(Debug, Clone, PartialEq)]
enum Layout {
    Grid {
        x0: f64,
        y0: f64,
        size: f64,
        nx: usize,
        ny: usize,
    },
    Slope,
    List,
}

/// Depth of a tile's flat bottom below its lowest top corner, m.
const TILE_DEPTH_M: f64 = 0.5;

/// The terrain: its tiles and a fast lookup of the tile under a point. Built once from
/// [`TerrainSettings`]; immutable.
#[derive(Debug, Clone, PartialEq)]
pub struct Terrain {
    settings: TerrainSettings,
    tiles: Vec<TileSpec>,
    layout: Layout,
}

impl Terrain {
    /// Builds the terrain (draws the random tiles from the seed).
    ///
    /// # Errors
    /// The errors of [`TerrainSettings::validate`].
    pub fn new(settings: &TerrainSettings) -> Result<Self> {
        settings.validate()?;
        let (tiles, layout) = match settings {
            TerrainSettings::RandomWedges(s) => {
                let (nx, ny) = s.grid_size();
                let mut rng = ChaCha8Rng::seed_from_u64(s.seed);
                let mut tiles = Vec::with_capacity(nx * ny);
                // Row-major in y then x, so tile (i, j) is at index j * nx + i.
                for j in 0..ny {
                    for i in 0..nx {
                        let cx = s.x_range_m[0] + (i as f64 + 0.5) * s.tile_size_m;
                        let cy = s.y_range_m[0] + (j as f64 + 0.5) * s.tile_size_m;
                        // Draw every tile's numbers, even in the start area, so that the
                        // field outside it does not depend on the start area's size.
                        let inclination =
                            rng.random_range(s.inclination_rad[0]..=s.inclination_rad[1]);
                        let direction = rng.random_range(0.0..std::f64::consts::TAU);
                        let mu = rng.random_range(s.mu[0]..=s.mu[1]);
                        let h = rng.random_range(s.center_height_m[0]..=s.center_height_m[1]);
                        tiles.push(if s.in_start_area(cx, cy) {
                            TileSpec::flat([cx, cy], [s.tile_size_m; 2], s.start_mu)
                        } else {
                            TileSpec {
                                center_xy_m: [cx, cy],
                                size_xy_m: [s.tile_size_m; 2],
                                center_height_m: h,
                                inclination_rad: inclination,
                                direction_rad: direction,
                                mu,
                            }
                        });
                    }
                }
                (
                    tiles,
                    Layout::Grid {
                        x0: s.x_range_m[0],
                        y0: s.y_range_m[0],
                        size: s.tile_size_m,
                        nx,
                        ny,
                    },
                )
            }
            TerrainSettings::Slope(s) => (
                vec![TileSpec {
                    center_xy_m: [0.0, 0.0],
                    size_xy_m: [f64::INFINITY, f64::INFINITY],
                    center_height_m: 0.0,
                    inclination_rad: s.inclination_rad,
                    direction_rad: s.direction_rad,
                    mu: s.mu,
                }],
                Layout::Slope,
            ),
            TerrainSettings::FixedTiles(t) => (t.clone(), Layout::List),
        };
        Ok(Self {
            settings: settings.clone(),
            tiles,
            layout,
        })
    }

    /// The settings it was built from.
    pub fn settings(&self) -> &TerrainSettings {
        &self.settings
    }

    /// All tiles, indexed by [`TileId`]. A slope is one tile of infinite size.
    pub fn tiles(&self) -> &[TileSpec] {
        &self.tiles
    }

    /// One tile.
    pub fn tile(&self, id: TileId) -> Option<&TileSpec> {
        self.tiles.get(id.0 as usize)
    }

    /// Tile `id`, mutable, or [`SimError::OutOfRange`] for an unknown tile.
    fn tile_mut(&mut self, id: TileId) -> Result<&mut TileSpec> {
        self.tiles
            .get_mut(id.0 as usize)
            .ok_or(SimError::OutOfRange {
                what: "tile id",
                value: id.0 as f64,
                allowed: "an index of Terrain::tiles",
            })
    }

    /// Sets tile `id`'s friction coefficient (its ground truth; the collider is the
    /// world's: [`crate::sim::SimWorld::set_tile_mu`]).
    pub(crate) fn set_tile_mu(&mut self, id: TileId, mu: f64) -> Result<()> {
        in_range("tile mu", mu, 0.0, 5.0, "[0, 5]")?;
        let tile = self.tile_mut(id)?;
        tile.mu = mu;
        Ok(())
    }

    /// Moves tile `id`'s surface by `dz_m` along world z (its ground truth; the collider
    /// is the world's: [`crate::sim::SimWorld::shift_tile`]).
    pub(crate) fn shift_tile(&mut self, id: TileId, dz_m: f64) -> Result<()> {
        let tile = self.tile_mut(id)?;
        let z = tile.center_height_m + dz_m;
        in_range("tile center_height_m", z, -1e3, 1e3, "[-1e3, 1e3] m")?;
        tile.center_height_m = z;
        Ok(())
    }

    /// The tile under world `(x, y)`, if any.
    pub fn tile_at(&self, x: f64, y: f64) -> Option<TileId> {
        if !(x.is_finite() && y.is_finite()) {
            return None;
        }
        match &self.layout {
            Layout::Slope => Some(TileId(0)),
            Layout::Grid {
                x0,
                y0,
                size,
                nx,
                ny,
            } => {
                let fi = ((x - x0) / size).floor();
                let fj = ((y - y0) / size).floor();
                if fi < 0.0 || fj < 0.0 || fi >= *nx as f64 || fj >= *ny as f64 {
                    return None;
                }
                Some(TileId((fj as usize * nx + fi as usize) as u32))
            }
            Layout::List => self
                .tiles
                .iter()
                .position(|t| t.contains(x, y))
                .map(|i| TileId(i as u32)),
        }
    }

    /// Ground truth at world `(x, y)`: the tile, its normal and mu, and the surface height.
    pub fn surface_at(&self, x: f64, y: f64) -> Option<SurfaceSample> {
        let tile = self.tile_at(x, y)?;
        let t = &self.tiles[tile.0 as usize];
        Some(SurfaceSample {
            tile,
            normal_W: t.normal(),
            mu: t.mu,
            height_m: t.plane_height(x, y),
        })
    }

    /// Inserts the terrain's colliders (fixed, no parent body) with friction combine rule
    /// [`CoefficientCombineRule::Min`]; returns the collider of every tile, by [`TileId`].
    pub(crate) fn insert_colliders(
        &self,
        colliders: &mut ColliderSet,
        groups: InteractionGroups,
    ) -> Result<Vec<ColliderHandle>> {
        let mut handles = Vec::with_capacity(self.tiles.len());
        for (i, t) in self.tiles.iter().enumerate() {
            let builder = if self.layout == Layout::Slope {
                let n = t.normal();
                ColliderBuilder::halfspace(rapier3d_f64::na::Unit::new_unchecked(to_glam(&n)))
            } else {
                // Corners relative to the tile's centre point on the surface.
                let hx = 0.5 * t.size_xy_m[0];
                let hy = 0.5 * t.size_xy_m[1];
                let corners = [(-hx, -hy), (hx, -hy), (hx, hy), (-hx, hy)];
                let dz = |dx: f64, dy: f64| {
                    t.plane_height(t.center_xy_m[0] + dx, t.center_xy_m[1] + dy) - t.center_height_m
                };
                let lowest = corners
                    .iter()
                    .map(|&(dx, dy)| dz(dx, dy))
                    .fold(f64::INFINITY, f64::min);
                let mut points = Vec::with_capacity(8);
                for &(dx, dy) in &corners {
                    points.push(to_glam(&Vector3::new(dx, dy, dz(dx, dy))));
                    points.push(to_glam(&Vector3::new(dx, dy, lowest - TILE_DEPTH_M)));
                }
                ColliderBuilder::convex_hull(&points).ok_or(SimError::DegenerateTile { tile: i })?
            };
            let collider = builder
                .translation(to_glam(&Vector3::new(
                    t.center_xy_m[0],
                    t.center_xy_m[1],
                    t.center_height_m,
                )))
                .friction(t.mu)
                .friction_combine_rule(CoefficientCombineRule::Min)
                .restitution(0.0)
                .collision_groups(groups)
                .build();
            handles.push(colliders.insert(collider));
        }
        Ok(handles)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn grid_lookup_and_start_area() {
        let s = RandomWedgeSettings {
            seed: 7,
            ..Default::default()
        };
        let t = Terrain::new(&TerrainSettings::RandomWedges(s.clone())).unwrap();
        assert_eq!(t.tiles().len(), 10 * 6);
        let start = t.surface_at(0.1, 0.1).unwrap();
        assert_eq!(start.normal_W.into_inner(), Vector3::z());
        assert_eq!(start.mu, s.start_mu);
        for tile in t.tiles() {
            assert!(tile.inclination_rad <= 0.3 && tile.mu >= 0.3 - 1e-12 && tile.mu <= 0.9);
            let id = t.tile_at(tile.center_xy_m[0], tile.center_xy_m[1]).unwrap();
            assert_eq!(t.tile(id), Some(tile));
        }
        assert!(t.surface_at(10.0, 0.0).is_none());
        let again = Terrain::new(&TerrainSettings::RandomWedges(s)).unwrap();
        assert_eq!(t, again);
    }

    #[test]
    fn plane_geometry() {
        let tile = TileSpec {
            center_xy_m: [1.0, 2.0],
            size_xy_m: [0.5, 0.5],
            center_height_m: 0.1,
            inclination_rad: 0.3,
            direction_rad: 0.7,
            mu: 0.5,
        };
        let n = tile.normal();
        // Two points on the plane: their difference is orthogonal to the normal.
        let p = |x: f64, y: f64| Vector3::new(x, y, tile.plane_height(x, y));
        let d = p(1.2, 1.9) - p(0.9, 2.1);
        assert!(n.dot(&d).abs() < 1e-14);
        assert!((n.z - 0.3f64.cos()).abs() < 1e-15);
        // Rises toward phi.
        assert!(tile.plane_height(1.0 + 0.1 * 0.7f64.cos(), 2.0 + 0.1 * 0.7f64.sin()) > 0.1);
    }

    #[test]
    fn bad_settings_are_rejected() {
        let bad = TerrainSettings::RandomWedges(RandomWedgeSettings {
            mu: [0.9, 0.3],
            ..Default::default()
        });
        assert!(matches!(
            Terrain::new(&bad),
            Err(SimError::OutOfRange { what: "mu", .. })
        ));
        let nan = TerrainSettings::Slope(SlopeSettings {
            inclination_rad: f64::NAN,
            ..Default::default()
        });
        assert!(matches!(
            Terrain::new(&nan),
            Err(SimError::NonFinite { .. })
        ));
        assert!(Terrain::new(&TerrainSettings::FixedTiles(vec![])).is_err());
    }
}
