//! The MUSCL reconstruction (`docs/theory.md` §10): per particle the renormalized gradient of
//! every component and the local range of the values, then for each pair the states
//! `u_i + ½ φ((x_j − x_i)·∇u_i, u_j − u_i)` limited pairwise by [`Limiter`] and, when bounded,
//! clipped to the local range.

use crate::SolverError;
use crate::scheme::{PairStates, skipped};
use rayon::prelude::*;
use rsph_geometry::Vector;
use rsph_models::State;
use rsph_operators::{MIN_LEN, PairBlock, Pairs};
use std::fmt;
use std::str::FromStr;

/// The slope limiter of the MUSCL reconstruction (`docs/theory.md` §10). For the pair `(i, j)`
/// it combines the increment predicted by the gradient, `a = (x_j − x_i)·∇u_i`, with the jump
/// `b = u_j − u_i`, component by component; every choice returns `a` when `a = b` (linear data are
/// reconstructed exactly).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
#[cfg_attr(
    feature = "serde",
    derive(serde::Serialize, serde::Deserialize),
    serde(rename_all = "kebab-case")
)]
pub enum Limiter {
    /// `φ = a`: no limiting. Second order on smooth data, oscillates at discontinuities.
    Unlimited,
    /// `φ = minmod(a, b)`: the most diffusive.
    Minmod,
    /// `φ = 2ab/(a + b)` when `ab > 0`, else 0 (van Leer's harmonic mean).
    #[default]
    VanLeer,
    /// `φ = minmod(2a, 2b, (a + b)/2)` (monotonised central).
    Mc,
    /// `φ = (2a + b)/3`: no limiting; van Leer's κ = 1/3 blend of the gradient's increment and
    /// the jump, third order on lattices (`docs/theory.md` §10). Oscillates at discontinuities.
    ThirdOrder,
    /// `φ = minmod(2a, 2b, (2a + b)/3)`: the κ = 1/3 blend bounded as `mc` bounds its centre
    /// (Koren's limiter, in the pairwise form of this scheme).
    Koren,
}

impl Limiter {
    /// Every limiter, in the order of the documentation.
    pub const ALL: [Limiter; 6] = [
        Limiter::Unlimited,
        Limiter::Minmod,
        Limiter::VanLeer,
        Limiter::Mc,
        Limiter::ThirdOrder,
        Limiter::Koren,
    ];

    /// The configuration name: `unlimited`, `minmod`, `van-leer`, `mc`, `third-order`, `koren`.
    pub fn name(self) -> &'static str {
        match self {
            Limiter::Unlimited => "unlimited",
            Limiter::Minmod => "minmod",
            Limiter::VanLeer => "van-leer",
            Limiter::Mc => "mc",
            Limiter::ThirdOrder => "third-order",
            Limiter::Koren => "koren",
        }
    }

    /// `φ(a, b)` of the limiter (`docs/theory.md` §10).
    #[inline(always)]
    pub fn apply(self, a: f64, b: f64) -> f64 {
        // Doubling is exact: these are the bits of the formulas written with φ.
        2.0 * self.half()(a, b)
    }

    /// `½ φ`, the form the reconstruction uses (`u_i→ij = u_i + ½ φ`). The pair loop matches
    /// on the limiter itself so that each of these is inlined into its own loop.
    fn half(self) -> fn(f64, f64) -> f64 {
        match self {
            Limiter::Unlimited => half_unlimited,
            Limiter::Minmod => half_minmod,
            Limiter::VanLeer => half_van_leer,
            Limiter::Mc => half_mc,
            Limiter::ThirdOrder => half_third,
            Limiter::Koren => half_koren,
        }
    }
}

/// `½ a`: no limiting.
#[inline(always)]
fn half_unlimited(a: f64, _b: f64) -> f64 {
    0.5 * a
}

/// `minmod(a, b) = median(a, b, 0)`: the argument of smaller magnitude when `a` and `b` have
/// the same sign, else 0 — four compare-and-selects.
#[inline(always)]
fn minmod(a: f64, b: f64) -> f64 {
    greater(lesser(a, b), lesser(greater(a, b), 0.0))
}

/// `min(a, b)` as one compare-and-select (`f64::min` also orders NaN, which costs extra
/// instructions in the limiters; a NaN state still reaches the flux through the states
/// themselves, where the step's finiteness check catches it).
#[inline(always)]
pub(crate) fn lesser(a: f64, b: f64) -> f64 {
    if a < b { a } else { b }
}

/// `max(a, b)` as one compare-and-select (see [`lesser`]).
#[inline(always)]
pub(crate) fn greater(a: f64, b: f64) -> f64 {
    if a > b { a } else { b }
}

/// `½ minmod(a, b)`, branch-free. The limiters are written halved, as the reconstruction uses
/// them (`u_i→ij = u_i + ½ φ`): scaling by a power of two is exact (above the subnormal
/// range), so these are the bits of `½ φ` and they save the operations the factors cost.
#[inline(always)]
fn half_minmod(a: f64, b: f64) -> f64 {
    0.5 * minmod(a, b)
}

/// `½` van Leer: `ab/(a + b)` for `ab > 0`, else 0; branch-free (the denominator is replaced
/// by 1 where the numerator vanishes, so `a = −b` gives 0, not NaN).
#[inline(always)]
fn half_van_leer(a: f64, b: f64) -> f64 {
    let ab = a * b;
    let den = if ab > 0.0 { a + b } else { 1.0 };
    greater(ab, 0.0) / den
}

/// `½ minmod(2a, 2b, (a + b)/2) = minmod(a, b, (a + b)/4)`, branch-free in eight
/// compare-and-selects and arithmetic operations: with `lo, hi = min, max(a, b)`, the value
/// `(a + b)/4` is clipped to `[min(hi, 0), max(lo, 0)]`, which is `[0, lo]` when both are positive,
/// `[hi, 0]` when both are negative and `{0}` otherwise.
#[inline(always)]
fn half_mc(a: f64, b: f64) -> f64 {
    let (lo, hi) = (lesser(a, b), greater(a, b));
    greater(lesser(0.25 * (a + b), greater(lo, 0.0)), lesser(hi, 0.0))
}

/// `½ (2a + b)/3 = (2a + b)/6`, the κ = 1/3 blend.
#[inline(always)]
fn half_third(a: f64, b: f64) -> f64 {
    (2.0 * a + b) / 6.0
}

/// `½ minmod(2a, 2b, (2a + b)/3) = minmod(a, b, (2a + b)/6)`, branch-free as [`half_mc`]:
/// `(2a + b)/6` clipped to `[min(hi, 0), max(lo, 0)]`.
#[inline(always)]
fn half_koren(a: f64, b: f64) -> f64 {
    let (lo, hi) = (lesser(a, b), greater(a, b));
    greater(lesser(half_third(a, b), greater(lo, 0.0)), lesser(hi, 0.0))
}

impl fmt::Display for Limiter {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

impl FromStr for Limiter {
    type Err = SolverError;
    fn from_str(s: &str) -> Result<Self, SolverError> {
        Limiter::ALL
            .into_iter()
            .find(|l| l.name() == s)
            .ok_or_else(|| {
                SolverError::InvalidOption(format!(
                    "unknown limiter '{s}' (known: {})",
                    Limiter::ALL.map(Limiter::name).join(", ")
                ))
            })
    }
}

/// The MUSCL reconstruction of `docs/theory.md` §10: per particle the renormalized gradient
/// `∇u_i` of every component (`rsph_operators::Pairs::gradient_at`: Lanson & Vila 2005,
/// eq. (2), exact for linear data) and the room `[u_i − M_i, u_i − m_i]` of the increments,
/// from the smallest and largest value `m_i`, `M_i` among `i` and its neighbours.
pub(crate) struct Slopes<V: Vector, const P: usize> {
    limiter: Limiter,
    bounded: bool,
    /// `∇u_i` per component, per particle (all components of a particle in consecutive bytes).
    grad: Vec<[V; P]>,
    /// The room `[u_i − M_i, u_i − m_i]` per component: the interval an increment `δ` may take
    /// for its reflection `u_i − δ` to stay within `[m_i, M_i]`. Empty when not bounded: the
    /// unbounded reconstruction never reads it, and its pair loop then streams half the bytes.
    room: Vec<[[f64; 2]; P]>,
}

impl<V: Vector, const P: usize> Slopes<V, P> {
    pub(crate) fn new(n: usize, limiter: Limiter, bounded: bool) -> Self {
        Self {
            limiter,
            bounded,
            grad: vec![[V::ZERO; P]; n],
            room: if bounded {
                vec![[[0.0; 2]; P]; n]
            } else {
                Vec::new()
            },
        }
    }

    /// Whether the increments are clipped to the local range (the rooms are kept).
    pub(crate) fn bounded(&self) -> bool {
        self.bounded
    }

    pub(crate) fn memory_bytes(&self) -> usize {
        self.grad.capacity() * std::mem::size_of::<[V; P]>()
            + self.room.capacity() * std::mem::size_of::<[[f64; 2]; P]>()
    }

    /// Gradients (and, when bounded, rooms) of the states `u` on the pairs of `pairs`, at the
    /// particles `rows` flags (all with `None`; zero gradients at the others).
    pub(crate) fn compute(
        &mut self,
        pairs: &Pairs<'_, V>,
        (u, rows): (&[State<P>], Option<&[bool]>),
    ) {
        if !self.bounded {
            self.grad
                .par_iter_mut()
                .with_min_len(MIN_LEN)
                .enumerate()
                // One scratch block per task: every entry is written before it is read.
                .for_each_init(PairBlock::default, |g, (i, s)| {
                    *s = if skipped(rows, i) {
                        [V::ZERO; P]
                    } else {
                        pairs.gradient_at(i, u, g, |_| {})
                    };
                });
            return;
        }
        self.grad
            .par_iter_mut()
            .zip(self.room.par_iter_mut())
            .with_min_len(MIN_LEN)
            .enumerate()
            .for_each_init(PairBlock::default, |g, (i, (s, room))| {
                if skipped(rows, i) {
                    (*s, *room) = ([V::ZERO; P], [[0.0; 2]; P]);
                    return;
                }
                let ui = u[i];
                let (mut lo, mut hi) = (ui, ui);
                *s = pairs.gradient_at(i, u, g, |j| {
                    let uj = u[j];
                    for k in 0..P {
                        lo[k] = lesser(lo[k], uj[k]);
                        hi[k] = greater(hi[k], uj[k]);
                    }
                });
                for k in 0..P {
                    room[k] = [ui[k] - hi[k], ui[k] - lo[k]];
                }
            });
    }
}

impl<V: Vector, const P: usize> Slopes<V, P> {
    /// Sets the gradient of every particle `rows` flags (all with `None`; zero at the others)
    /// from `each(i) = (∇u_i, [m_i, M_i])` (the stored pair geometry's pass, `crate::fixed`),
    /// in parallel; the range is asked for (`RANGE`) and kept as the room
    /// `[u_i − M_i, u_i − m_i]` only when bounded.
    #[allow(clippy::type_complexity)]
    pub(crate) fn fill<const RANGE: bool>(
        &mut self,
        (u, rows): (&[State<P>], Option<&[bool]>),
        each: impl Fn(usize) -> ([V; P], [State<P>; 2]) + Sync,
    ) {
        assert_eq!(RANGE, self.bounded, "the range is computed when bounded");
        if !RANGE {
            self.grad
                .par_iter_mut()
                .with_min_len(MIN_LEN)
                .enumerate()
                .for_each(|(i, s)| {
                    *s = if skipped(rows, i) {
                        [V::ZERO; P]
                    } else {
                        each(i).0
                    }
                });
            return;
        }
        self.grad
            .par_iter_mut()
            .zip(self.room.par_iter_mut())
            .with_min_len(MIN_LEN)
            .enumerate()
            .for_each(|(i, (s, room))| {
                if skipped(rows, i) {
                    (*s, *room) = ([V::ZERO; P], [[0.0; 2]; P]);
                    return;
                }
                let (grad, [lo, hi]) = each(i);
                *s = grad;
                let ui = u[i];
                *room = std::array::from_fn(|k| [ui[k] - hi[k], ui[k] - lo[k]]);
            });
    }
}

impl<V: Vector, const P: usize> Slopes<V, P> {
    /// The state of particle `i` at the boundary point `x_i + d` (`docs/theory.md` §12):
    /// `u_i + d·∇u_i` per component, clipped to the local range `[m_i, M_i]` when bounded (no
    /// limiter: beyond the face there is no neighbour to compare the slope with).
    #[inline]
    pub(crate) fn at_point(&self, i: usize, d: V, ui: &State<P>) -> State<P> {
        let grad = &self.grad[i];
        std::array::from_fn(|k| {
            let delta = grad[k].dot(d);
            let delta = if self.bounded {
                // u_i + δ ∈ [m_i, M_i] ⇔ δ ∈ [−room₁, −room₀].
                let room = &self.room[i][k];
                lesser(greater(delta, -room[1]), -room[0])
            } else {
                delta
            };
            ui[k] + delta
        })
    }
}

impl<V: Vector, const P: usize> Slopes<V, P> {
    /// The state of particle `i` towards a mirror image at `x_i + e` whose state is `uj`
    /// (`docs/theory.md` §12): `u_i + ½ φ(e·∇u_i, uj − u_i)`, the side `i` of a pair of
    /// [`PairStates::states`] (clipped to the local range when bounded).
    #[inline]
    pub(crate) fn toward(&self, i: usize, e: V, ui: &State<P>, uj: &State<P>) -> State<P> {
        let grad = &self.grad[i];
        let half_phi = self.limiter.half();
        std::array::from_fn(|k| {
            let mut d = half_phi(grad[k].dot(e), uj[k] - ui[k]);
            if self.bounded {
                let room = &self.room[i][k];
                d = lesser(greater(d, room[0]), room[1]);
            }
            ui[k] + d
        })
    }

    /// `∇u_i` per component.
    #[inline]
    pub(crate) fn gradient(&self, i: usize) -> &[V; P] {
        &self.grad[i]
    }

    /// Replaces `∇u_i` and widens the range of particle `i` to `[lo, hi]` (values of the
    /// mirror images next to a face, `docs/theory.md` §12).
    pub(crate) fn set(
        &mut self,
        i: usize,
        grad: [V; P],
        ui: &State<P>,
        lo: &State<P>,
        hi: &State<P>,
    ) {
        self.grad[i] = grad;
        if self.bounded {
            let room = &mut self.room[i];
            for k in 0..P {
                room[k] = [
                    lesser(room[k][0], ui[k] - hi[k]),
                    greater(room[k][1], ui[k] - lo[k]),
                ];
            }
        }
    }
}

impl<V: Vector, const P: usize> PairStates<V, P> for Slopes<V, P> {
    const LINEAR: bool = true;
    /// `u_i→ij = u_i + ½ φ((x_j − x_i)·∇u_i, u_j − u_i)` and `u_j→ij` likewise; when bounded,
    /// each increment `δ` is then clipped so that its reflection `u_i − δ` stays within
    /// `[m_i, M_i]` (`docs/theory.md` §10).
    #[inline(always)]
    fn states(
        &self,
        i: usize,
        j: usize,
        r: V,
        ui: &State<P>,
        uj: &State<P>,
    ) -> (State<P>, State<P>) {
        // One predictable branch per pair; the component loop is specialised per limiter.
        match self.limiter {
            Limiter::Unlimited => self.limited(half_unlimited, i, j, r, ui, uj),
            Limiter::Minmod => self.limited(half_minmod, i, j, r, ui, uj),
            Limiter::VanLeer => self.limited(half_van_leer, i, j, r, ui, uj),
            Limiter::Mc => self.limited(half_mc, i, j, r, ui, uj),
            Limiter::ThirdOrder => self.limited(half_third, i, j, r, ui, uj),
            Limiter::Koren => self.limited(half_koren, i, j, r, ui, uj),
        }
    }
}

impl<V: Vector, const P: usize> Slopes<V, P> {
    #[inline(always)]
    fn limited(
        &self,
        half_phi: impl Fn(f64, f64) -> f64,
        i: usize,
        j: usize,
        r: V,
        ui: &State<P>,
        uj: &State<P>,
    ) -> (State<P>, State<P>) {
        let (gi, gj) = (&self.grad[i], &self.grad[j]);
        // Side 0 is `i`, side 1 is `j`: φ(slope, jump) for both sides and every component in
        // one flat loop of 2P, which the compiler vectorises (two limiters per instruction).
        let mut slope = [[0.0; P]; 2];
        let mut jump = [[0.0; P]; 2];
        for k in 0..P {
            let d = uj[k] - ui[k];
            slope[0][k] = -gi[k].dot(r);
            slope[1][k] = gj[k].dot(r);
            jump[0][k] = d;
            jump[1][k] = -d;
        }
        let mut delta = [[0.0; P]; 2];
        for ((d, &a), &b) in delta
            .as_flattened_mut()
            .iter_mut()
            .zip(slope.as_flattened())
            .zip(jump.as_flattened())
        {
            *d = half_phi(a, b);
        }
        if self.bounded {
            for (side, room) in [&self.room[i], &self.room[j]].into_iter().enumerate() {
                for (d, room) in delta[side].iter_mut().zip(room) {
                    *d = lesser(greater(*d, room[0]), room[1]);
                }
            }
        }
        (
            std::array::from_fn(|k| ui[k] + delta[0][k]),
            std::array::from_fn(|k| uj[k] + delta[1][k]),
        )
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rsph_geometry::{DVec2, Distribution, Domain, NeighborList};
    use rsph_kernels::{Kernel, KernelKind};
    use rsph_operators::{Particles, Renormalization};

    #[test]
    fn linear_data_are_reconstructed_exactly_by_every_limiter() {
        // ∇u_i is exact for linear u (D_h with B_i), so a = (x_j − x_i)·∇u_i equals the jump
        // b = u_j − u_i, every limiter returns a, and both sides reach u(x_ij): the jump the
        // viscosity sees is zero. Closed box, jittered set; pairs of interior particles only
        // (their neighbourhoods surround them, so the local bound is inactive too). Tolerance 1e-12 on
        // values of order 1.
        let domain = Domain::new(DVec2::ZERO, DVec2::ONE, [false, false, false]).unwrap();
        let set = Distribution::Jittered {
            amplitude: 0.3,
            seed: 11,
        }
        .generate(&domain, &[20, 20])
        .unwrap();
        let kernel = Kernel::new(KernelKind::WendlandC2, 2, 1.5 * set.spacing()).unwrap();
        let neighbors =
            NeighborList::build(&domain, set.positions(), kernel.support_radius()).unwrap();
        let p = Particles::new(&domain, set.positions(), set.volumes(), &neighbors, &kernel);
        let renorm = Renormalization::compute(&p, Default::default()).unwrap();
        let pairs = Pairs::new(p, &renorm);
        let f = |x: DVec2| [0.3 + 2.0 * x.x - 1.5 * x.y, -x.x + 0.25 * x.y];
        let u: Vec<State<2>> = set.positions().iter().map(|&x| f(x)).collect();
        let margin = kernel.support_radius();
        let inside = |x: DVec2| x.min_element() > margin && x.max_element() < 1.0 - margin;
        for limiter in Limiter::ALL {
            for bounded in [false, true] {
                let mut slopes = Slopes::<DVec2, 2>::new(set.len(), limiter, bounded);
                slopes.compute(&pairs, (&u, None));
                let mut pairs = 0;
                for i in (0..set.len()).filter(|&i| inside(set.positions()[i])) {
                    let xi = set.positions()[i];
                    for &j in neighbors.neighbors(i) {
                        let j = j as usize;
                        if !inside(set.positions()[j]) {
                            continue;
                        }
                        let r = domain.displacement(xi, set.positions()[j]);
                        let (ul, ur) = slopes.states(i, j, r, &u[i], &u[j]);
                        let mid = f(set.positions()[j] + r * 0.5);
                        for k in 0..2 {
                            assert!(
                                (ul[k] - mid[k]).abs() < 1e-12 && (ur[k] - mid[k]).abs() < 1e-12,
                                "{limiter}, bounded {bounded}: pair ({i}, {j}) component {k}: \
                                 {} / {} against {}",
                                ul[k],
                                ur[k],
                                mid[k]
                            );
                        }
                        pairs += 1;
                    }
                }
                assert!(pairs > 1000, "{pairs} interior pairs checked");
            }
        }
    }

    #[test]
    fn halved_limiters_are_bitwise_half_the_textbook_formulas() {
        // The hot loops use ½φ directly; compare with φ written as in the literature, on
        // values of both signs and of mixed magnitude, including zeros and a = −b.
        let textbook = |l: Limiter, a: f64, b: f64| -> f64 {
            let minmod = |x: f64, y: f64| {
                if x * y > 0.0 {
                    x.signum() * x.abs().min(y.abs())
                } else {
                    0.0
                }
            };
            match l {
                Limiter::Unlimited => a,
                Limiter::Minmod => minmod(a, b),
                Limiter::VanLeer => {
                    if a * b > 0.0 {
                        2.0 * a * b / (a + b)
                    } else {
                        0.0
                    }
                }
                Limiter::Mc => minmod(minmod(2.0 * a, 2.0 * b), 0.5 * (a + b)),
                Limiter::ThirdOrder => (2.0 * a + b) / 3.0,
                Limiter::Koren => minmod(minmod(2.0 * a, 2.0 * b), (2.0 * a + b) / 3.0),
            }
        };
        let values = [0.0, 1e-9, 0.3, 1.0 / 3.0, 1.0, 2.5, 7.1e3];
        let signed: Vec<f64> = values.iter().flat_map(|&v| [v, -v]).collect();
        for l in Limiter::ALL {
            let half = l.half();
            for &a in &signed {
                for &b in &signed {
                    let want = 0.5 * textbook(l, a, b);
                    assert!(
                        half(a, b) == want,
                        "{l}: ({a}, {b}): {} against {want}",
                        half(a, b)
                    );
                    assert!(l.apply(a, b) == 2.0 * want, "{l}: ({a}, {b})");
                }
            }
        }
    }

    #[test]
    fn limiters_match_their_formulas() {
        // Hand values: a = 1, b = 3 (same sign) and a = 1, b = −2 (opposite signs).
        assert_eq!(Limiter::Unlimited.apply(1.0, 3.0), 1.0);
        assert_eq!(Limiter::Minmod.apply(1.0, 3.0), 1.0);
        assert_eq!(Limiter::Minmod.apply(-3.0, -1.0), -1.0);
        assert_eq!(Limiter::VanLeer.apply(1.0, 3.0), 1.5);
        assert_eq!(Limiter::Mc.apply(1.0, 3.0), 2.0);
        assert_eq!(Limiter::Mc.apply(1.0, 1.2), 1.1);
        // κ = 1/3: (2a + b)/3 = 5/3, which `koren` caps at 2a = 2 only when it is smaller.
        assert_eq!(Limiter::ThirdOrder.apply(1.0, 3.0), 5.0 / 3.0);
        assert_eq!(Limiter::ThirdOrder.apply(1.0, -2.0), 0.0);
        assert_eq!(Limiter::Koren.apply(1.0, 3.0), 5.0 / 3.0);
        assert_eq!(Limiter::Koren.apply(1.0, 7.0), 2.0);
        assert_eq!(Limiter::Koren.apply(3.0, 0.5), 1.0);
        for l in [
            Limiter::Minmod,
            Limiter::VanLeer,
            Limiter::Mc,
            Limiter::Koren,
        ] {
            assert_eq!(l.apply(1.0, -2.0), 0.0, "{l}");
            assert_eq!(l.apply(0.0, 2.0), 0.0, "{l}");
            // ½ φ never exceeds the jump: the reconstructed state stays between u_i and u_j.
            for (a, b) in [(5.0, 1.0), (0.1, 1.0), (-4.0, -0.5)] {
                assert!(
                    0.5 * l.apply(a, b).abs() <= b.abs() + 1e-15,
                    "{l}: ({a}, {b})"
                );
            }
        }
    }
}
