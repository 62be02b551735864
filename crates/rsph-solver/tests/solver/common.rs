//! Test models shared by the solver tests.

use rsph_geometry::Vector;
use rsph_models::{Mat, Model, State, Variable, VariableKind};

/// `∂t u + c·∇u = 0`, Eulerian (`F̃ = c`) or Lagrangian (`a = c`, `F̃ = 0`), written here from the
/// PDE so the solver tests do not depend on the built-in models.
#[derive(Clone, Copy)]
pub struct Advection<V> {
    pub c: V,
    pub lagrangian: bool,
}

impl<V: Vector> Model<V, 1> for Advection<V> {
    fn name(&self) -> &'static str {
        "test-advection"
    }
    fn variables(&self) -> Vec<Variable> {
        vec![Variable {
            name: "u",
            offset: 0,
            len: 1,
            kind: VariableKind::Scalar,
        }]
    }
    fn flux_matrix(&self, axis: usize, _x: V, _t: f64) -> Mat<1> {
        [[if self.lagrangian {
            0.0
        } else {
            self.c.get(axis)
        }]]
    }
    fn normal_flux(&self, _x: V, _t: f64, n: V, u: &State<1>) -> State<1> {
        [if self.lagrangian {
            0.0
        } else {
            self.c.dot(n) * u[0]
        }]
    }
    fn normal_flux_abs(&self, _x: V, _t: f64, n: V, u: &State<1>) -> State<1> {
        [if self.lagrangian {
            0.0
        } else {
            self.c.dot(n).abs() * u[0]
        }]
    }
    fn max_speed(&self, _x: V, _t: f64, n: V) -> f64 {
        if self.lagrangian {
            0.0
        } else {
            self.c.dot(n).abs()
        }
    }
    fn has_transport(&self) -> bool {
        self.lagrangian
    }
    fn transport(&self, _x: V, _t: f64) -> Option<(V, f64)> {
        self.lagrangian.then_some((self.c, 0.0))
    }
}
