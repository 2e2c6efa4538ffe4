//! The surface the tips stand on, in the surface frame (X along the mean surface, Z its outward
//! normal; `environment.slope_deg` rotates gravity, not the surface). A contact law asks it for
//! the ground under a tip: flat, or a terrain (`terrain.rs`) made of pieces (lines and circular
//! arcs). An anchored tip remembers its piece, so that within a step it sees one smooth curve
//! and the crossing of a piece boundary is an event (docs/model.md, "Terrain").

use std::sync::Arc;

use super::terrain::{unit_tangent, Penetration, Terrain};

#[derive(Clone, Debug, Default, PartialEq)]
pub enum Surface {
    /// Z = 0 everywhere.
    #[default]
    Flat,
    Terrain(Arc<Terrain>),
}

/// The ground of one piece at one abscissa.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Ground {
    pub height_m: f64,
    /// (1, dz/dx): the velocity of a point that moves along the curve at unit ẋ.
    pub along: [f64; 2],
    /// Unit tangent (toward +X) and outward unit normal (−t_z, t_x).
    pub tangent: [f64; 2],
    pub normal: [f64; 2],
}

impl Ground {
    pub const LEVEL: Ground = Ground { height_m: 0.0, along: [1.0, 0.0], tangent: [1.0, 0.0], normal: [0.0, 1.0] };

    /// Tangential and normal components of a vector (F·t̂, F·n̂).
    #[inline(always)]
    pub fn components(&self, v: [f64; 2]) -> (f64, f64) {
        let [tx, tz] = self.tangent;
        (v[0] * tx + v[1] * tz, v[1] * tx - v[0] * tz)
    }
}

impl Surface {
    pub fn is_flat(&self) -> bool {
        matches!(self, Surface::Flat)
    }

    /// Height of the surface at x (m).
    #[inline]
    pub fn height_m(&self, x_m: f64) -> f64 {
        match self {
            Surface::Flat => 0.0,
            Surface::Terrain(t) => t.height_m(x_m),
        }
    }

    /// The piece under x; at a boundary, the one on the side of `direction` (its sign).
    #[inline]
    pub fn piece_toward(&self, x_m: f64, direction: f64) -> usize {
        match self {
            Surface::Flat => 0,
            Surface::Terrain(t) => t.piece_index_toward(x_m, direction),
        }
    }

    /// The piece under x (the one on the right at a boundary), starting from a guess.
    #[inline]
    pub fn piece_near(&self, x_m: f64, guess: usize) -> usize {
        match self {
            Surface::Flat => 0,
            Surface::Terrain(t) => t.piece_index_near(x_m, guess),
        }
    }

    /// The height of `piece` at x (m), its curve continued beyond its ends.
    #[inline]
    pub fn height_on(&self, piece: usize, x_m: f64) -> f64 {
        match self {
            Surface::Flat => 0.0,
            Surface::Terrain(t) => t.pieces()[piece].height_m(x_m),
        }
    }

    /// The ground of `piece` at x, its curve continued beyond its ends.
    #[inline(always)]
    pub fn ground_on(&self, piece: usize, x_m: f64) -> Ground {
        match self {
            Surface::Flat => Ground::LEVEL,
            Surface::Terrain(t) => {
                let p = &t.pieces()[piece];
                let slope = p.slope(x_m);
                let tangent = unit_tangent(slope);
                Ground { height_m: p.height_m(x_m), along: [1.0, slope], tangent, normal: [-tangent[1], tangent[0]] }
            }
        }
    }

    /// The ground under x (the piece on the right at a boundary).
    #[inline]
    pub fn ground(&self, x_m: f64) -> Ground {
        self.ground_on(self.piece_toward(x_m, 1.0), x_m)
    }

    /// [x_from, x_to] of a piece.
    #[inline]
    pub fn piece_bounds(&self, piece: usize) -> (f64, f64) {
        match self {
            Surface::Flat => (f64::NEG_INFINITY, f64::INFINITY),
            Surface::Terrain(t) => {
                let p = &t.pieces()[piece];
                (p.x_from_m, p.x_to_m)
            }
        }
    }

    /// μ0 of a friction patch on the piece; NaN: the cilium's own.
    #[inline]
    pub fn mu0_on(&self, piece: usize) -> f64 {
        match self {
            Surface::Flat => f64::NAN,
            Surface::Terrain(t) => t.pieces()[piece].mu0,
        }
    }

    /// How deep a point is below the surface, and where the surface pushes it out (None above).
    #[inline]
    pub fn penetration(&self, p_m: [f64; 2]) -> Option<Penetration> {
        match self {
            Surface::Flat => (p_m[1] < 0.0).then(|| Penetration {
                depth_m: -p_m[1],
                surface_point_m: [p_m[0], 0.0],
                push: [0.0, 1.0],
            }),
            Surface::Terrain(t) => t.penetration(p_m),
        }
    }

    /// The highest point of the surface (m): nothing above it touches.
    #[inline]
    pub fn max_height_m(&self) -> f64 {
        match self {
            Surface::Flat => 0.0,
            Surface::Terrain(t) => t.max_height_m(),
        }
    }

    /// Convex corners between two abscissae, which a body edge can rest on.
    #[inline]
    pub fn peaks_between(&self, x_lo_m: f64, x_hi_m: f64) -> &[[f64; 2]] {
        match self {
            Surface::Flat => &[],
            Surface::Terrain(t) => t.peaks_between(x_lo_m, x_hi_m),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn flat_surface_is_level_with_an_upward_normal() {
        let s = Surface::Flat;
        assert_eq!(s.height_m(0.3), 0.0);
        assert_eq!(s.ground(-2.0), Ground::LEVEL);
        assert_eq!(s.ground(5.0).normal, [0.0, 1.0]);
        assert_eq!(s.piece_bounds(0), (f64::NEG_INFINITY, f64::INFINITY));
        let p = s.penetration([0.1, -2e-6]).unwrap();
        assert_eq!((p.depth_m, p.push), (2e-6, [0.0, 1.0]));
        assert!(s.penetration([0.1, 1e-9]).is_none());
    }

    #[test]
    fn components_rotate_into_the_local_frame() {
        let a = 0.3f64;
        let g =
            Ground { height_m: 0.0, along: [1.0, a.tan()], tangent: [a.cos(), a.sin()], normal: [-a.sin(), a.cos()] };
        let (t, n) = g.components([2.0 * a.cos(), 2.0 * a.sin()]);
        assert!((t - 2.0).abs() < 1e-15 && n.abs() < 1e-15);
        let (t, n) = g.components(g.normal);
        assert!(t.abs() < 1e-15 && (n - 1.0).abs() < 1e-15);
    }
}
