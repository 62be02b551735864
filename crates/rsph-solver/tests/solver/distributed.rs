//! Distributed runs (`docs/scaling.md`) on ranks played by threads: the states of every rank's
//! own particles are bitwise those of the serial run for 1–4 ranks, with first order and MUSCL,
//! every integrator, periodic seams, box faces and a curved region, in 1D, 2D and 3D; the
//! diagnostics agree to round-off; bad input is refused with a clear error.

use rsph_geometry::{DVec2, DVec3, Distribution, Domain, Face, ParticleSet, Region, Role, Vector};
use rsph_kernels::{Kernel, KernelKind};
use rsph_models::{
    Acoustics, Advection, CompressiveAdvection, Condition, Model, State, Transported,
};
use rsph_operators::{voronoi_volumes, voronoi_volumes_in};
use rsph_solver::{
    Boundary, Communicator, CorrectionOptions, Integrator, KernelWidth, Limiter, PairCorrection,
    Part, Reconstruction, Simulation, SolverOptions,
};
use std::collections::{HashMap, VecDeque};
use std::sync::{Arc, Barrier, Condvar, Mutex};

/// Messages from a sender to a receiver, first in first out.
type Mailboxes = HashMap<(usize, usize), VecDeque<Vec<f64>>>;

/// What the ranks of one run share: mailboxes per (sender, receiver), first in first out, and
/// one slot per rank for the reductions.
struct Hub {
    size: usize,
    mail: Mutex<Mailboxes>,
    arrived: Condvar,
    slots: Mutex<Vec<Vec<f64>>>,
    barrier: Barrier,
}

/// A [`Communicator`] between threads of one process.
struct Threads {
    rank: usize,
    hub: Arc<Hub>,
}

impl Threads {
    /// All ranks' values, in rank order, once every rank has given its own.
    fn all(&self, values: &[f64]) -> Vec<Vec<f64>> {
        self.hub.slots.lock().unwrap()[self.rank] = values.to_vec();
        self.hub.barrier.wait();
        let all = self.hub.slots.lock().unwrap().clone();
        // Nobody writes the slots again before everybody has read them.
        self.hub.barrier.wait();
        all
    }
    fn fold(&self, values: &mut [f64], f: fn(f64, f64) -> f64) {
        let all = self.all(values);
        for (k, v) in values.iter_mut().enumerate() {
            *v = all.iter().map(|r| r[k]).reduce(f).unwrap();
        }
    }
}

impl Communicator for Threads {
    fn rank(&self) -> usize {
        self.rank
    }
    fn size(&self) -> usize {
        self.hub.size
    }
    fn exchange(&self, send: &[(usize, &[f64])], receive: &mut [(usize, &mut [f64])]) {
        {
            let mut mail = self.hub.mail.lock().unwrap();
            for (to, data) in send {
                mail.entry((self.rank, *to))
                    .or_default()
                    .push_back(data.to_vec());
            }
        }
        self.hub.arrived.notify_all();
        for (from, buf) in receive.iter_mut() {
            let mut mail = self.hub.mail.lock().unwrap();
            loop {
                if let Some(m) = mail
                    .get_mut(&(*from, self.rank))
                    .and_then(|q| q.pop_front())
                {
                    assert_eq!(m.len(), buf.len(), "{from} → {}", self.rank);
                    buf.copy_from_slice(&m);
                    break;
                }
                mail = self.hub.arrived.wait(mail).unwrap();
            }
        }
    }
    fn sum(&self, values: &mut [f64]) {
        self.fold(values, |a, b| a + b);
    }
    fn min(&self, values: &mut [f64]) {
        self.fold(values, f64::min);
    }
    fn max(&self, values: &mut [f64]) {
        self.fold(values, f64::max);
    }
    fn gather(&self, values: &[f64]) -> Vec<f64> {
        let all = self.all(values);
        if self.rank == 0 {
            all.concat()
        } else {
            Vec::new()
        }
    }
}

fn communicators(size: usize) -> Vec<Arc<dyn Communicator>> {
    let hub = Arc::new(Hub {
        size,
        mail: Mutex::new(HashMap::new()),
        arrived: Condvar::new(),
        slots: Mutex::new(vec![Vec::new(); size]),
        barrier: Barrier::new(size),
    });
    (0..size)
        .map(|rank| {
            Arc::new(Threads {
                rank,
                hub: hub.clone(),
            }) as Arc<dyn Communicator>
        })
        .collect()
}

/// The states of the particles `sim` owns (every particle of a serial run), by global index.
fn owned_states<V: Vector, M: Model<V, P>, const P: usize>(
    sim: &Simulation<V, M, P>,
) -> Vec<(usize, State<P>)> {
    let part = sim.part();
    sim.states()
        .iter()
        .enumerate()
        .filter(|&(i, _)| part.is_none_or(|p| p.owned()[i]))
        .map(|(i, u)| (part.map_or(i, |p| p.global(i)), *u))
        .collect()
}

/// A problem: the whole particle set, the kernel, and how to make its simulation on a set
/// (with the rank's share, or serial).
struct Problem<V: Vector, M, const P: usize> {
    domain: Domain<V>,
    set: ParticleSet<V>,
    kernel: Kernel,
    model: M,
    u0: fn(V) -> State<P>,
    options: SolverOptions,
    boundary: Option<fn() -> Boundary<V, P>>,
    t_end: f64,
}

/// What a run ends with: steps, time, the states by global index, energy and mass.
struct Outcome<const P: usize> {
    steps: usize,
    time: f64,
    states: Vec<(usize, State<P>)>,
    energy: f64,
    mass: State<P>,
}

impl<V: Vector, M: Model<V, P> + Clone + Send + Sync, const P: usize> Problem<V, M, P> {
    fn finish(&self, mut sim: Simulation<V, M, P>) -> Outcome<P> {
        if let Some(b) = self.boundary {
            sim = sim.with_boundary(b()).unwrap();
        }
        sim.advance_to(self.t_end, |_| {}).unwrap();
        let states = owned_states(&sim);
        let d = sim.diagnostics();
        Outcome {
            steps: sim.steps(),
            time: sim.time(),
            states,
            energy: d.energy,
            mass: d.mass,
        }
    }

    /// The serial simulation at `t = 0`, without the boundary.
    fn serial_simulation(&self) -> Simulation<V, M, P> {
        Simulation::new(
            self.model.clone(),
            self.domain,
            self.kernel,
            self.set.clone(),
            self.u0,
            self.options,
        )
        .unwrap()
    }

    fn serial(&self) -> Outcome<P> {
        self.finish(self.serial_simulation())
    }

    /// This rank's simulation of a run over `comm`.
    fn share(&self, comm: Arc<dyn Communicator>) -> Simulation<V, M, P> {
        Simulation::new_distributed(
            self.model.clone(),
            self.domain,
            self.kernel,
            self.set.clone(),
            self.u0,
            self.options,
            comm,
        )
        .unwrap()
    }

    /// `run(rank's simulation)` on every rank of a run on `ranks` threads.
    fn on_ranks<T: Send>(
        &self,
        ranks: usize,
        run: impl Fn(Simulation<V, M, P>) -> T + Sync,
    ) -> Vec<T> {
        std::thread::scope(|s| {
            let runs: Vec<_> = communicators(ranks)
                .into_iter()
                .map(|comm| s.spawn(|| run(self.share(comm))))
                .collect();
            runs.into_iter().map(|r| r.join().unwrap()).collect()
        })
    }

    /// The outcomes of every rank of a run on `ranks` threads.
    fn distributed(&self, ranks: usize) -> Vec<Outcome<P>> {
        self.on_ranks(ranks, |sim| self.finish(sim))
    }

    /// Runs serially and on 1–4 ranks and compares.
    fn check(&self, what: &str) {
        let serial = self.serial();
        assert!(serial.steps > 10, "{what}: {} steps", serial.steps);
        let scale = serial
            .states
            .iter()
            .flat_map(|(_, u)| u.iter())
            .fold(0.0, |m: f64, c| m.max(c.abs()));
        let mass_scale: f64 = self.set.total_volume() * scale;
        for ranks in 1..=4 {
            let runs = self.distributed(ranks);
            let mut seen = vec![false; self.set.len()];
            for (r, run) in runs.iter().enumerate() {
                assert_eq!(
                    run.steps, serial.steps,
                    "{what}, {ranks} ranks: rank {r} steps"
                );
                assert_eq!(run.time.to_bits(), serial.time.to_bits(), "{what}: time");
                for &(g, u) in &run.states {
                    assert!(!seen[g], "{what}: particle {g} owned twice");
                    seen[g] = true;
                    let want = serial.states[g].1;
                    assert!(
                        (0..P).all(|k| u[k].to_bits() == want[k].to_bits()),
                        "{what}, {ranks} ranks: particle {g} on rank {r}: {u:?} against {want:?}"
                    );
                }
                // Round-off of sums in another order: relative 1e-13 for the energy (a sum
                // of positive terms, N < 1e4 of them), 1e-14 of Σ w |u| for the mass.
                assert!(
                    (run.energy - serial.energy).abs() <= 1e-13 * serial.energy,
                    "{what}, {ranks} ranks: energy {} against {}",
                    run.energy,
                    serial.energy
                );
                for k in 0..P {
                    assert!(
                        (run.mass[k] - serial.mass[k]).abs() <= 1e-14 * mass_scale,
                        "{what}, {ranks} ranks: mass[{k}] {} against {}",
                        run.mass[k],
                        serial.mass[k]
                    );
                }
            }
            assert!(
                seen.iter().all(|&s| s),
                "{what}, {ranks} ranks: a particle has no owner"
            );
        }
    }
}

fn pulse(x: DVec2) -> [f64; 3] {
    let r2 = (x - DVec2::new(0.35, 0.6)).length_squared();
    let g = (-r2 / 0.02).exp();
    [g, 0.4 * g, -0.2 * g]
}

fn muscl(integrator: Integrator) -> SolverOptions {
    SolverOptions {
        integrator,
        reconstruction: Reconstruction::Muscl {
            limiter: Limiter::Mc,
            bounded: true,
        },
        ..SolverOptions::default()
    }
}

fn acoustics_2d(
    dist: Distribution,
    periodic: bool,
    options: SolverOptions,
    boundary: Option<fn() -> Boundary<DVec2, 3>>,
) -> Problem<DVec2, Acoustics, 3> {
    let domain = Domain::new(DVec2::ZERO, DVec2::ONE, [periodic; 3]).unwrap();
    let set = dist.generate(&domain, &[24, 24]).unwrap();
    let kernel = Kernel::new(KernelKind::WendlandC2, 2, 1.5 * set.spacing()).unwrap();
    Problem {
        domain,
        set,
        kernel,
        model: Acoustics::new(1.0).unwrap(),
        u0: pulse,
        options,
        boundary,
        t_end: 0.3,
    }
}

#[test]
fn periodic_runs_are_bitwise_the_serial_run_on_every_rank_count() {
    let jitter = Distribution::Jittered {
        amplitude: 0.3,
        seed: 7,
    };
    for (what, options) in [
        ("euler", SolverOptions::default()),
        ("muscl ssp-rk3", muscl(Integrator::SspRk3)),
        (
            "ssp-rk2 without stored pairs",
            SolverOptions {
                integrator: Integrator::SspRk2,
                store_pairs: false,
                ..SolverOptions::default()
            },
        ),
    ] {
        acoustics_2d(jitter, true, options, None).check(what);
    }
}

/// The set of `dist` with Voronoi volumes (the cells partition the box).
fn with_voronoi_volumes(mut problem: Problem<DVec2, Acoustics, 3>) -> Problem<DVec2, Acoustics, 3> {
    let x = problem.set.positions().to_vec();
    let w = voronoi_volumes(&problem.domain, &x).unwrap();
    problem.set = ParticleSet::new(x, w).unwrap();
    problem
}

#[test]
fn consistent_coefficients_and_voronoi_widths_are_bitwise_the_serial_run() {
    // What depends on the whole set is computed on the whole set by every rank; the lists with
    // Voronoi widths hold pairs longer than the uniform support, which the halo must follow.
    let consistent = SolverOptions {
        pair_correction: PairCorrection::Consistent(CorrectionOptions::default()),
        ..muscl(Integrator::SspRk3)
    };
    let both = SolverOptions {
        kernel_width: KernelWidth::Voronoi,
        ..SolverOptions {
            integrator: Integrator::SspRk2,
            ..consistent
        }
    };
    let jitter = Distribution::Jittered {
        amplitude: 0.3,
        seed: 5,
    };
    let random = Distribution::Random { seed: 2 };
    for (what, dist, options) in [
        ("consistent, jittered", jitter, consistent),
        ("consistent with voronoi widths, random", random, both),
    ] {
        let problem = with_voronoi_volumes(acoustics_2d(dist, true, options, None));
        if options.kernel_width == KernelWidth::Voronoi {
            // The check is only worth something if some support is wider than the uniform one.
            let s = rsph_operators::voronoi_widths(&problem.domain, problem.set.positions());
            assert!(s.unwrap().iter().any(|&s| s > 1.2), "{what}");
        }
        problem.check(what);
    }
}

#[test]
fn consistent_coefficients_with_boundaries_are_bitwise_the_serial_run() {
    // The whole set's solve with the boundary's terms: the mirror images of a box's faces
    // (their vectors restricted to a rank's share as the interior pairs are) and a curved
    // region's constraints.
    let consistent = SolverOptions {
        pair_correction: PairCorrection::Consistent(CorrectionOptions::default()),
        ..muscl(Integrator::SspRk2)
    };
    let jitter = Distribution::Jittered {
        amplitude: 0.25,
        seed: 9,
    };
    let boxed = with_voronoi_volumes(acoustics_2d(
        jitter,
        false,
        consistent,
        Some(walls_and_absorbing),
    ));
    boxed.check("consistent, walls and absorbing faces");
    let mut disk = disk_problem(consistent);
    disk.t_end = 0.25;
    disk.check("consistent, disk");
}

fn walls_and_absorbing() -> Boundary<DVec2, 3> {
    Boundary::new()
        .with(Face::parse("x-", 2).unwrap(), Condition::Absorbing, None)
        .with(Face::parse("x+", 2).unwrap(), Condition::Wall, None)
        .with(Face::parse("y-", 2).unwrap(), Condition::Wall, None)
        .with(Face::parse("y+", 2).unwrap(), Condition::Absorbing, None)
}

#[test]
fn runs_in_a_box_with_walls_and_absorbing_faces_are_bitwise_the_serial_run() {
    let options = [SolverOptions::default(), muscl(Integrator::SspRk2)];
    for (what, options) in ["euler", "muscl ssp-rk2"].into_iter().zip(options) {
        acoustics_2d(
            Distribution::Lattice,
            false,
            options,
            Some(walls_and_absorbing),
        )
        .check(what);
    }
}

fn disk() -> Region<DVec2> {
    crate::curved::disk_region(Role::Inside, 0.9)
}

fn rigid_disk() -> Boundary<DVec2, 3> {
    Boundary::new()
        .in_region(disk())
        .with_tag("wall", Condition::Wall, None)
}

/// The MUSCL pulse in the disk of radius 0.9 with a rigid wall, on a jittered fill.
fn disk_problem(options: SolverOptions) -> Problem<DVec2, Acoustics, 3> {
    let region = disk();
    let set = Distribution::Jittered {
        amplitude: 0.25,
        seed: 3,
    }
    .generate(region.domain(), &[26, 26])
    .unwrap();
    let h = set.spacing();
    let set = region.clip(set, 0.25 * h).unwrap();
    let w = voronoi_volumes_in(&region, set.positions()).unwrap();
    let set = ParticleSet::new(set.positions().to_vec(), w).unwrap();
    Problem {
        domain: *region.domain(),
        set,
        kernel: Kernel::new(KernelKind::WendlandC2, 2, 1.5 * h).unwrap(),
        model: Acoustics::new(1.0).unwrap(),
        u0: |x: DVec2| pulse(x * 0.5 + DVec2::splat(0.5)),
        options,
        boundary: Some(rigid_disk),
        t_end: 0.4,
    }
}

#[test]
fn runs_in_a_curved_region_are_bitwise_the_serial_run() {
    disk_problem(muscl(Integrator::SspRk3)).check("disk, muscl ssp-rk3");
}

#[test]
fn runs_in_1d_and_3d_are_bitwise_the_serial_run() {
    let domain = Domain::<f64>::unit_periodic();
    let set = Distribution::Jittered {
        amplitude: 0.4,
        seed: 11,
    }
    .generate(&domain, &[300])
    .unwrap();
    let line = Problem {
        domain,
        kernel: Kernel::new(KernelKind::WendlandC2, 1, 2.0 * set.spacing()).unwrap(),
        set,
        model: Advection::new(1.0f64).unwrap(),
        u0: |x: f64| [(std::f64::consts::TAU * x).sin()],
        options: muscl(Integrator::SspRk3),
        boundary: None,
        t_end: 0.2,
    };
    line.check("1d advection, muscl");
    let domain = Domain::<DVec3>::unit_periodic();
    let set = Distribution::Lattice
        .generate(&domain, &[10, 10, 10])
        .unwrap();
    let space = Problem {
        domain,
        kernel: Kernel::new(KernelKind::WendlandC2, 3, 1.5 * set.spacing()).unwrap(),
        set,
        model: Acoustics::new(1.0).unwrap(),
        u0: |x: DVec3| {
            let g = (-(x - DVec3::splat(0.4)).length_squared() / 0.03).exp();
            [g, 0.0, 0.3 * g, 0.0]
        },
        options: SolverOptions::default(),
        boundary: None,
        t_end: 0.5,
    };
    space.check("3d acoustics");
}

#[test]
fn what_cannot_be_distributed_is_refused_clearly() {
    let problem = acoustics_2d(Distribution::Lattice, true, SolverOptions::default(), None);
    let comm = communicators(1).pop().unwrap();
    let tiny =
        ParticleSet::new(vec![DVec2::splat(0.5), DVec2::splat(0.25)], vec![0.5, 0.5]).unwrap();
    let e = Part::split(
        &problem.domain,
        &problem.kernel,
        &tiny,
        communicators(3).pop().unwrap(),
    )
    .unwrap_err();
    assert!(
        e.to_string()
            .contains("2 particles cannot be shared by 3 ranks"),
        "{e}"
    );
    // The consistent coefficients of moving particles.
    let moving = rsph_models::LagrangianAdvection::new(DVec2::new(1.0, 0.5)).unwrap();
    let e = Simulation::new_distributed(
        moving,
        problem.domain,
        problem.kernel,
        problem.set.clone(),
        |_| [0.0],
        SolverOptions {
            pair_correction: PairCorrection::Consistent(CorrectionOptions::default()),
            ..SolverOptions::default()
        },
        comm.clone(),
    )
    .err()
    .unwrap();
    assert!(
        e.to_string().contains(
            "`pair_correction`: the consistent pair coefficients of moving particles are not \
             available in distributed runs yet"
        ),
        "{e}"
    );
}

/// Scalar advection on particles that move with the compressive field `a = 0.2 sin(2π x)`
/// (spacings change by up to `e^{±0.4π t}`): the lists are rebuilt as they go.
fn compressive(options: SolverOptions) -> Problem<DVec2, CompressiveAdvection<DVec2>, 1> {
    let domain = Domain::<DVec2>::unit_periodic();
    let set = Distribution::Jittered {
        amplitude: 0.3,
        seed: 11,
    }
    .generate(&domain, &[24, 24])
    .unwrap();
    let kernel = Kernel::new(KernelKind::WendlandC2, 2, 1.5 * set.spacing()).unwrap();
    let model = CompressiveAdvection::new(
        DVec2::new(1.0, 0.5),
        0.2,
        DVec2::splat(std::f64::consts::TAU),
    )
    .unwrap();
    Problem {
        domain,
        set,
        kernel,
        model,
        u0: |x| [pulse(x)[0]],
        options,
        boundary: None,
        t_end: 0.5,
    }
}

/// Moving particles: the particles migrate between the ranks and the halo follows them at
/// every rebuild of the lists, and the states stay bitwise the serial run's.
#[test]
fn moving_particles_are_bitwise_the_serial_run() {
    let options = [SolverOptions::default(), muscl(Integrator::SspRk3)];
    for (what, options) in ["euler", "muscl ssp-rk3"].into_iter().zip(options) {
        compressive(options).check(&format!("compressive transport, {what}"));
    }
    // A uniform flow through a box with walls along it: every particle crosses the seam.
    let mut problem = acoustics_2d(
        Distribution::Lattice,
        false,
        muscl(Integrator::SspRk2),
        None,
    );
    problem.domain = Domain::new(DVec2::ZERO, DVec2::ONE, [true, false, false]).unwrap();
    let flow = Transported::new(problem.model, DVec2::new(1.5, 0.0), "moving");
    let problem = Problem {
        domain: problem.domain,
        set: problem.set,
        kernel: problem.kernel,
        model: flow.unwrap(),
        u0: problem.u0,
        options: problem.options,
        boundary: Some(|| {
            Boundary::new()
                .with(Face::parse("y-", 2).unwrap(), Condition::Wall, None)
                .with(Face::parse("y+", 2).unwrap(), Condition::Absorbing, None)
        }),
        t_end: problem.t_end,
    };
    problem.check("transported acoustics between a wall and an absorbing face");
}

/// What the shares of a moving run do: the lists are rebuilt, owned particles change ranks,
/// the ranges are cut again when the work drifts apart, and every particle keeps one owner.
#[test]
fn moving_particles_migrate_between_the_ranks() {
    let problem = compressive(muscl(Integrator::SspRk3));
    let runs = problem.on_ranks(3, |mut sim| {
        let owned = |sim: &Simulation<DVec2, _, 1>| -> Vec<usize> {
            let part = sim.part().unwrap();
            (0..sim.len())
                .filter(|&i| part.owned()[i])
                .map(|i| part.global(i))
                .collect()
        };
        let before = owned(&sim);
        sim.advance_to(problem.t_end, |_| {}).unwrap();
        let part = sim.part().unwrap();
        (
            before,
            owned(&sim),
            part.redistributions(),
            part.imbalance(),
        )
    });
    let mut owners = vec![0; problem.set.len()];
    for (r, (before, after, (rebuilds, recuts, _), imbalance)) in runs.iter().enumerate() {
        assert!(*rebuilds >= 3, "rank {r}: {rebuilds} redistributions");
        assert!(*recuts >= 1, "rank {r}: the ranges were never cut again");
        assert!(
            *imbalance <= rsph_solver::REPARTITION_IMBALANCE,
            "rank {r}: imbalance {imbalance}"
        );
        assert_ne!(before, after, "rank {r}: no particle changed ranks");
        for &g in after {
            owners[g] += 1;
        }
    }
    assert!(
        owners.iter().all(|&c| c == 1),
        "every particle has one owner"
    );
}

/// A run stopped on some number of ranks continues on another (or serially) bitwise: the
/// snapshot holds the whole run in global order.
#[test]
fn snapshots_continue_on_another_number_of_ranks_bitwise() {
    let problem = acoustics_2d(
        Distribution::Lattice,
        false,
        muscl(Integrator::SspRk3),
        Some(walls_and_absorbing),
    );
    let half = 0.5 * problem.t_end;
    // The serial run stops at the same time (the step sizes depend on where a run stops).
    let mut serial = problem
        .serial_simulation()
        .with_boundary(walls_and_absorbing())
        .unwrap();
    serial.advance_to(half, |_| {}).unwrap();
    serial.advance_to(problem.t_end, |_| {}).unwrap();
    for (first, second) in [(3, 2), (2, 4), (4, 1)] {
        let snaps = problem.on_ranks(first, |mut sim| {
            sim = sim.with_boundary(walls_and_absorbing()).unwrap();
            sim.advance_to(half, |_| {}).unwrap();
            sim.snapshot()
        });
        // Rank 0 holds the whole run, the others none of it.
        assert_eq!(snaps[0].states.len(), problem.set.len());
        assert!(snaps[1..].iter().all(|s| s.states.is_empty()));
        let snap = &snaps[0];
        let runs = problem.on_ranks(second, |mut sim| {
            sim = sim.with_boundary(walls_and_absorbing()).unwrap();
            sim.restore(snap.clone()).unwrap();
            sim.advance_to(problem.t_end, |_| {}).unwrap();
            owned_states(&sim)
        });
        for (g, u) in runs.into_iter().flatten() {
            assert_eq!(
                u,
                serial.states()[g],
                "{first} then {second} ranks: particle {g}"
            );
        }
    }
}

/// A moving run stopped on some number of ranks continues on another bitwise: the snapshot
/// holds the positions of the last neighbour build, and the restored shares are formed again
/// around them.
#[test]
fn moving_snapshots_continue_on_another_number_of_ranks_bitwise() {
    let problem = compressive(muscl(Integrator::SspRk3));
    let half = 0.43 * problem.t_end;
    let mut serial = problem.serial_simulation();
    serial.advance_to(half, |_| {}).unwrap();
    serial.advance_to(problem.t_end, |_| {}).unwrap();
    for (first, second) in [(3, 2), (1, 4)] {
        let snaps = problem.on_ranks(first, |mut sim| {
            sim.advance_to(half, |_| {}).unwrap();
            sim.snapshot()
        });
        let snap = &snaps[0];
        // The last build was not at the stop: the reference positions are not the positions.
        assert_ne!(snap.reference_positions, snap.positions);
        let runs = problem.on_ranks(second, |mut sim| {
            sim.restore(snap.clone()).unwrap();
            sim.advance_to(problem.t_end, |_| {}).unwrap();
            owned_states(&sim)
        });
        let runs: Vec<_> = runs.into_iter().flatten().collect();
        assert_eq!(runs.len(), problem.set.len());
        for (g, u) in runs {
            assert_eq!(
                u[0].to_bits(),
                serial.states()[g][0].to_bits(),
                "{first} then {second} ranks: particle {g}"
            );
        }
    }
}

/// A 160 × 80 box with walls: the search for the mirror images coarsens its cells when it
/// sees few particles (a rank's share), and the lists must not depend on the cells.
#[test]
fn runs_whose_searches_use_other_cells_are_bitwise_the_serial_run() {
    let domain = Domain::new(DVec2::ZERO, DVec2::new(2.0, 1.0), [false; 3]).unwrap();
    let set = Distribution::Lattice.generate(&domain, &[160, 80]).unwrap();
    let kernel = Kernel::new(KernelKind::WendlandC2, 2, 1.5 * set.spacing()).unwrap();
    let problem = Problem {
        domain,
        set,
        kernel,
        model: Acoustics::new(1.0).unwrap(),
        u0: |x: DVec2| {
            let g = (-(x - DVec2::new(0.1, 0.1)).length_squared() / 0.002).exp();
            [g, 0.0, 0.0]
        },
        options: SolverOptions::default(),
        boundary: Some(|| {
            ["x-", "x+", "y-", "y+"]
                .into_iter()
                .fold(Boundary::new(), |b, f| {
                    b.with(Face::parse(f, 2).unwrap(), Condition::Wall, None)
                })
        }),
        t_end: 0.1,
    };
    problem.check("160 × 80 walls");
}
