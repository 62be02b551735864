//! The zero-order term in the time step, and the growth guard (`docs/theory.md` §7, "Damping
//! and the time step").

use rsph_geometry::{Distribution, Domain};
use rsph_kernels::{Kernel, KernelKind};
use rsph_models::{Mat, Model, State, Variable, VariableKind};
use rsph_solver::{GROWTH_LIMIT, Integrator, Simulation, SolverError, SolverOptions};

/// `∂t u + c ∂x u + B0 u = 0` for two unknowns advected at speed `c`, with the zero-order
/// matrix `b0`, whose norm comes from the trait's default (`B0` applied to the unit vectors).
struct Damped {
    c: f64,
    b0: Mat<2>,
}

impl Model<f64, 2> for Damped {
    fn name(&self) -> &'static str {
        "damped"
    }
    fn variables(&self) -> Vec<Variable> {
        let v = |name, offset| Variable {
            name,
            offset,
            len: 1,
            kind: VariableKind::Scalar,
        };
        vec![v("a", 0), v("b", 1)]
    }
    fn flux_matrix(&self, _axis: usize, _x: f64, _t: f64) -> Mat<2> {
        [[self.c, 0.0], [0.0, self.c]]
    }
    fn damping(&self, _x: f64, _t: f64, u: &State<2>) -> Option<State<2>> {
        let b = &self.b0;
        Some([
            b[0][0] * u[0] + b[0][1] * u[1],
            b[1][0] * u[0] + b[1][1] * u[1],
        ])
    }
}

fn simulation(model: Damped, integrator: Integrator) -> Simulation<f64, Damped, 2> {
    let domain = Domain::<f64>::unit_periodic();
    let set = Distribution::Lattice.generate(&domain, &[100]).unwrap();
    let kernel = Kernel::new(KernelKind::WendlandC2, 1, 1.5 * set.spacing()).unwrap();
    let options = SolverOptions {
        integrator,
        ..Default::default()
    };
    let u0 = |_x: f64| [1.0, 0.0];
    Simulation::new(model, domain, kernel, set, u0, options).unwrap()
}

/// `B0 = [[3, 1], [1, 3]]` (eigenvalues 2 and 4, so `‖B0‖ = 4`) times `σ`: the step is
/// `CFL · min(Δx/c, 2/(4σ))`, and a uniform state decays as `exp(−B0 t)` at the rate the
/// integrator gives, stable where the CFL step alone (`Δt σ ‖B0‖ = 40` here) was not.
#[test]
fn the_time_step_resolves_the_zero_order_term() {
    let sigma = 1e3;
    let b0 = [[3.0 * sigma, sigma], [sigma, 3.0 * sigma]];
    for integrator in [Integrator::Euler, Integrator::SspRk2, Integrator::SspRk3] {
        let mut sim = simulation(Damped { c: 0.0, b0 }, integrator);
        let b = sim.time_step_bounds();
        assert!((b.damping_norm - 4.0 * sigma).abs() < 1e-9 * sigma, "{b:?}");
        assert_eq!(b.propagation, f64::INFINITY);
        let expected = 0.5 * 2.0 / (4.0 * sigma);
        assert!((sim.stable_time_step() / expected - 1.0).abs() < 1e-12);
        let advected = simulation(Damped { c: 1.0, b0 }, integrator);
        let b = advected.time_step_bounds();
        // The CFL bound of a 100-particle lattice at speed 1 is about 0.5 h = 5e-3, 20 times
        // the damping bound 2.5e-4: the step is the smaller.
        assert!(b.propagation > 10.0 * b.damping, "{b:?}");
        assert_eq!(advected.stable_time_step(), b.damping);
        // A uniform state: no transport, u' = −B0 u exactly; one step of Euler multiplies the
        // component along (1, 1) by 1 − 4σΔt = 0 and along (1, −1) by 1 − 2σΔt = 1/2.
        sim.advance_to(0.01, |_| {}).unwrap();
        let u = sim.states()[0];
        assert!(
            u[0].abs() < 1.0 && u[1].abs() < 1.0,
            "{integrator:?}: {u:?}"
        );
    }
    let mut euler = simulation(Damped { c: 0.0, b0 }, Integrator::Euler);
    euler.step(euler.stable_time_step()).unwrap();
    let u = euler.states()[0];
    // u0 = (1, 0) = ½(1, 1) + ½(1, −1) → ½ · 0 · (1, 1) + ½ · ½ · (1, −1).
    assert!(
        (u[0] - 0.25).abs() < 1e-12 && (u[1] + 0.25).abs() < 1e-12,
        "{u:?}"
    );
}

/// A rotation `B0 = ω [[0, 1], [−1, 0]]` is no damping: Euler multiplies `|u|` by
/// `√(1 + (Δt ω)²) = √2` per step at the step `Δt ω = CFL · 2 = 1`. The guard stops the run at
/// the first step past 1e8 (`2^{n/2} > 1e8` first at n = 54), keeps step 53 and says why.
#[test]
fn the_growth_guard_stops_an_unstable_run_before_it_overflows() {
    let omega = 50.0;
    let mut sim = simulation(
        Damped {
            c: 0.0,
            b0: [[0.0, omega], [-omega, 0.0]],
        },
        Integrator::Euler,
    );
    let e = sim.advance_to(10.0, |_| {}).unwrap_err();
    let n = (GROWTH_LIMIT.log2() * 2.0).floor() as usize + 1;
    assert_eq!(n, 54);
    match &e {
        SolverError::Growth {
            step,
            magnitude,
            reference,
            ..
        } => {
            assert_eq!(*step, n);
            assert_eq!(*reference, 1.0);
            assert!((magnitude / 2f64.powf(n as f64 / 2.0) - 1.0).abs() < 1e-9);
        }
        other => panic!("{other}"),
    }
    assert_eq!(sim.steps(), n - 1);
    let message = e.to_string();
    assert!(
        message.contains("step 54")
            && message.contains("kept at step 53")
            && message.contains("Δt‖B0‖ = 1.000")
            && message.contains("set by the zero-order term B0"),
        "{message}"
    );
    // The state it keeps is finite and below the limit.
    let m = sim
        .states()
        .iter()
        .map(|u| u[0].hypot(u[1]))
        .fold(0.0, f64::max);
    assert!(m.is_finite() && m <= GROWTH_LIMIT);
}
