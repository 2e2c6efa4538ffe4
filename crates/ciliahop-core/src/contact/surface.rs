//! The surface the tips stand on, in the surface frame (X along it, Z its outward normal).
//! A contact law asks it for the height, tangent and normal under a tip; terrain is another
//! variant of `Surface`, and no law changes with it.

#[derive(Clone, Debug, Default, PartialEq)]
pub enum Surface {
    /// Z = 0 everywhere (a slope is a rotation of gravity, `environment.slope_deg`).
    #[default]
    Flat,
}

impl Surface {
    /// Height of the surface at x (m).
    #[inline]
    pub fn height_m(&self, _x_m: f64) -> f64 {
        match self {
            Surface::Flat => 0.0,
        }
    }

    /// Unit tangent (toward +X) at x.
    #[inline]
    pub fn tangent(&self, _x_m: f64) -> [f64; 2] {
        match self {
            Surface::Flat => [1.0, 0.0],
        }
    }

    /// Outward unit normal at x.
    #[inline]
    pub fn normal(&self, x_m: f64) -> [f64; 2] {
        let [tx, tz] = self.tangent(x_m);
        [-tz, tx]
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn flat_surface_is_level_with_an_upward_normal() {
        let s = Surface::Flat;
        assert_eq!(s.height_m(0.3), 0.0);
        assert_eq!(s.tangent(-2.0), [1.0, 0.0]);
        assert_eq!(s.normal(5.0), [0.0, 1.0]);
    }
}
