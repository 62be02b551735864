//! Boundary conditions of Friedrichs systems (`docs/theory.md` §12): the ghost state `ĝ` that
//! replaces the neighbour's state in the boundary bracket
//! `|b| [M(n)(u + ĝ) − |M(n)|(ĝ − u)] = 2|b| (M(n)⁺ u + M(n)⁻ ĝ)`, so that only the incoming
//! characteristics are taken from `ĝ`.

use std::fmt;

/// A boundary condition. [`Condition::Characteristic`] and [`Condition::Absorbing`] exist for
/// every model (`ĝ` = the data, `ĝ = 0`); the others are reflections that a model provides
/// through [`crate::Model::ghost_state`] and lists in its [`crate::ModelInfo::conditions`].
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum Condition {
    /// Characteristic (inflow) data: `ĝ = g(x, t)`, e.g. the exact solution.
    Characteristic,
    /// First-order absorbing: `ĝ = 0` (reflects `(1 − cos θ)/(1 + cos θ)` of a plane wave at
    /// incidence `θ` for acoustics and Maxwell).
    Absorbing,
    /// Outflow of a transported scalar: `ĝ = u` (nothing enters through a face where the
    /// velocity points outward).
    Outflow,
    /// Acoustic rigid wall `v·n = 0` (the slip wall of linearised Euler):
    /// `q̂ = q`, `v̂ = v − 2(v·n)n`.
    Wall,
    /// Acoustic pressure release `q = 0`: `q̂ = −q`, `v̂ = v`.
    PressureRelease,
    /// Perfect electric conductor `n × E = 0`: `Ê = −E + 2(E·n)n`, `Ĥ = H − 2(H·n)n`.
    Pec,
    /// Perfect magnetic conductor `n × H = 0`, the dual of PEC.
    Pmc,
    /// Traction free `σn = 0`: `v̂ = v`, the traction reflected (`σ̂n = −σn`).
    TractionFree,
    /// Clamped `v = 0`: `v̂ = −v`, `σ̂ = σ`.
    Clamped,
}

impl Condition {
    /// Every condition, in the order `rsph models` lists them.
    pub const ALL: [Condition; 9] = [
        Condition::Characteristic,
        Condition::Absorbing,
        Condition::Outflow,
        Condition::Wall,
        Condition::PressureRelease,
        Condition::Pec,
        Condition::Pmc,
        Condition::TractionFree,
        Condition::Clamped,
    ];

    /// The name in configuration files.
    pub fn name(self) -> &'static str {
        match self {
            Condition::Characteristic => "characteristic",
            Condition::Absorbing => "absorbing",
            Condition::Outflow => "outflow",
            Condition::Wall => "wall",
            Condition::PressureRelease => "pressure-release",
            Condition::Pec => "pec",
            Condition::Pmc => "pmc",
            Condition::TractionFree => "traction-free",
            Condition::Clamped => "clamped",
        }
    }

    /// The condition called `name` (also `inflow` for `characteristic` and `slip-wall` for
    /// `wall`).
    pub fn parse(name: &str) -> Option<Condition> {
        match name {
            "inflow" => Some(Condition::Characteristic),
            "slip-wall" => Some(Condition::Wall),
            _ => Condition::ALL.into_iter().find(|c| c.name() == name),
        }
    }

    /// Whether the condition takes data (`ĝ = g(x, t)`).
    pub fn has_data(self) -> bool {
        self == Condition::Characteristic
    }

    /// Whether every model has it (the others are the model's reflections).
    pub fn is_universal(self) -> bool {
        matches!(self, Condition::Characteristic | Condition::Absorbing)
    }
}

impl fmt::Display for Condition {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

/// `u − 2 (u·n) n` on the `d` components of `u` from `first`: the reflection of a vector
/// across the plane normal to the unit `n`.
#[inline]
pub(crate) fn reflect_normal<const P: usize>(u: &mut [f64; P], first: usize, n: &[f64]) {
    let un: f64 = n.iter().enumerate().map(|(a, &na)| na * u[first + a]).sum();
    for (a, &na) in n.iter().enumerate() {
        u[first + a] -= 2.0 * un * na;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn names_round_trip_and_aliases() {
        for c in Condition::ALL {
            assert_eq!(Condition::parse(c.name()), Some(c));
            assert_eq!(c.to_string(), c.name());
        }
        assert_eq!(Condition::parse("inflow"), Some(Condition::Characteristic));
        assert_eq!(Condition::parse("slip-wall"), Some(Condition::Wall));
        assert_eq!(Condition::parse("rigid"), None);
        assert!(Condition::Characteristic.has_data() && !Condition::Wall.has_data());
    }

    #[test]
    fn reflection_flips_the_normal_component_only() {
        let mut u = [7.0, 1.0, 2.0, 3.0];
        let n = [0.6, 0.8, 0.0];
        reflect_normal(&mut u, 1, &n);
        // u·n = 0.6 + 1.6 = 2.2: (1, 2, 3) − 4.4 (0.6, 0.8, 0) = (−1.64, −1.52, 3).
        let want = [7.0, 1.0 - 2.64, 2.0 - 3.52, 3.0];
        for k in 0..4 {
            assert!((u[k] - want[k]).abs() < 1e-15, "{u:?}");
        }
    }
}
