//! The `rsph` command line: `rsph run`, `rsph check`, `rsph models`.

use anyhow::{Context, Result};
use clap::{Parser, Subcommand};
use rsph::config::RunConfig;
use rsph::run::{self, RunOptions};
use std::path::PathBuf;

/// The renormalized weak particle scheme (Lanson & Vila 2005) for Friedrichs systems.
#[derive(Parser)]
#[command(name = "rsph", version, about)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Run a configuration: frames (.vtu + .pvd), diagnostics.csv, summary.json, checkpoint.
    Run {
        /// The TOML configuration.
        config: PathBuf,
        /// Output directory (default: out/<config name>/).
        #[arg(long)]
        out: Option<PathBuf>,
        /// Number of threads, from 1 to 4 per core (default: one per core).
        #[arg(long, value_name = "N")]
        threads: Option<usize>,
        /// Override a key, e.g. --set kernel.eta=2 --set particles.per_side=256.
        #[arg(long = "set", value_name = "KEY=VALUE")]
        overrides: Vec<String>,
        /// Continue from a checkpoint written by an earlier run of the same configuration
        /// (only time.final and the output.* keys may differ).
        #[arg(long)]
        restart: Option<PathBuf>,
        /// Replace the files of another run found in the output directory (rsph's files only)
        /// instead of refusing to run there.
        #[arg(long, visible_alias = "force")]
        overwrite: bool,
        /// Stop after this many steps, writing a checkpoint (for restarts).
        #[arg(long, value_name = "N")]
        stop_after: Option<usize>,
    },
    /// Validate a configuration and build its particles, neighbours and model without running;
    /// prints what was built and the memory estimate.
    Check {
        /// The TOML configuration.
        config: PathBuf,
        /// Override a key.
        #[arg(long = "set", value_name = "KEY=VALUE")]
        overrides: Vec<String>,
    },
    /// List the built-in models, their parameters and exact solutions.
    Models,
}

fn main() {
    let cli = Cli::parse();
    #[cfg(feature = "mpi")]
    if matches!(cli.command, Command::Run { .. }) {
        // One rank per process under `mpirun`; a single process runs serially.
        let env = match rsph::mpi::initialize() {
            Ok(env) => env,
            Err(e) => {
                eprintln!("error: {e:#}");
                std::process::exit(1);
            }
        };
        let world = env.world.clone();
        let size = rsph::solver::Communicator::size(&*world);
        let ranks = (size > 1).then(|| run::Ranks(world.clone()));
        if let Err(e) = real_main(cli, ranks) {
            if size > 1 {
                // The other ranks may be waiting for this one: end them all.
                let rank = rsph::solver::Communicator::rank(&*world);
                eprintln!("error (rank {rank} of {size}): {e:#}");
                world.abort(1);
            }
            eprintln!("error: {e:#}");
            drop(env);
            std::process::exit(1);
        }
        return;
    }
    if let Err(e) = real_main(cli, None) {
        eprintln!("error: {e:#}");
        std::process::exit(1);
    }
}

fn real_main(cli: Cli, ranks: Option<run::Ranks>) -> Result<()> {
    let root = ranks.as_ref().is_none_or(|r| r.0.rank() == 0);
    match cli.command {
        Command::Run {
            config,
            out,
            threads,
            overrides,
            restart,
            overwrite,
            stop_after,
        } => {
            if let Some(n) = threads {
                let cores = std::thread::available_parallelism().map_or(1, |n| n.get());
                let n = run::check_threads(n, cores)?;
                rayon::ThreadPoolBuilder::new()
                    .num_threads(n)
                    .build_global()
                    .with_context(|| format!("--threads {n}"))?;
            }
            let cfg = RunConfig::from_file(&config, &overrides)?;
            let stem = config
                .file_stem()
                .map_or_else(|| "run".into(), |s| s.to_string_lossy().into_owned());
            let out = out.unwrap_or_else(|| PathBuf::from("out").join(stem));
            let options = RunOptions {
                out_dir: Some(out.clone()),
                restart,
                overwrite,
                stop_after_steps: stop_after,
                progress: true,
                warn: Some(print_warning),
                ranks,
            };
            let r = run::run(&cfg, &options)
                .with_context(|| format!("running {}", config.display()))?;
            if !root {
                return Ok(());
            }
            let s = &r.summary;
            println!(
                "{} {}D: {} particles, {} steps to t = {}, {:.2} s ({:.3e} particle-steps/s)",
                s.model,
                s.dimension,
                s.particles,
                s.steps,
                s.final_time,
                s.wall_seconds,
                s.particle_steps_per_second
            );
            println!(
                "mass drift {:.3e}, energy ratio {:.6}",
                s.mass_relative_drift, s.energy_ratio
            );
            if let Some(d) = &s.distributed {
                println!(
                    "{} ranks: imbalance {:.3}, halo {:.1} % of the particles, {} messages and \
                     {:.3e} bytes per exchange, {:.2} s in {} exchanges",
                    d.ranks,
                    d.imbalance,
                    100.0 * d.halo_per_particle,
                    d.messages_per_exchange,
                    d.bytes_per_exchange as f64,
                    d.exchange_seconds,
                    d.exchanges
                );
                if d.redistributions > 0 {
                    println!(
                        "moving particles: {} redistributions ({:.2} s), {} of them cut the \
                         ranges again",
                        d.redistributions, d.redistribution_seconds, d.repartitions
                    );
                }
            }
            if let Some(e) = s.l2_error {
                println!(
                    "L2 error at T: {e:.6e}; space-time L2 error: {:.6e}",
                    s.spacetime_l2_error.unwrap_or(f64::NAN)
                );
            }
            println!("output in {}", out.display());
        }
        Command::Check { config, overrides } => {
            let cfg = RunConfig::from_file(&config, &overrides)?;
            let msg = run::check(&cfg, Some(print_warning))
                .with_context(|| format!("checking {}", config.display()))?;
            println!("{}: ok\n{msg}", config.display());
        }
        Command::Models => print!("{}", models_text()),
    }
    Ok(())
}

/// Warnings go to standard error, one line each.
fn print_warning(message: &str) {
    eprintln!("warning: {message}");
}

fn models_text() -> String {
    use rsph::models::catalogue::ParameterDefault;
    use rsph::models::registry::catalogue;
    let mut s = String::new();
    for m in catalogue() {
        s.push_str(&format!(
            "{}  ({}D)\n  {}\n  unknowns: {}\n",
            m.name,
            dims(m.dimensions),
            m.pde,
            m.unknowns
        ));
        for p in m.parameters {
            let default = match p.default {
                ParameterDefault::Scalar(v) => format!("{v}"),
                ParameterDefault::Vector(v) => format!("{v:?} (first d entries)"),
                ParameterDefault::Choice { default, options } => {
                    format!("{default} (one of {})", options.join(", "))
                }
                ParameterDefault::Required => "required".to_owned(),
                ParameterDefault::Optional => "optional".to_owned(),
            };
            s.push_str(&format!(
                "  model.{} = {default}\n      {}\n",
                p.name, p.meaning
            ));
        }
        let exact: Vec<&str> = m.exact_solutions.iter().map(|e| e.name).collect();
        s.push_str(&format!(
            "  exact solutions (initial.solution): {}\n",
            exact.join(", ")
        ));
        let conditions: Vec<&str> = m.boundary_conditions().iter().map(|c| c.name()).collect();
        s.push_str(&format!(
            "  boundary conditions ([[boundary]] condition): {}\n\n",
            conditions.join(", ")
        ));
    }
    s.push_str("Any model also accepts initial.solution = \"formula\" with initial.formula = [\"...\", ...].\n");
    s.push_str("Faces of the axes that are not periodic (domain.periodic) each need a condition:\n  [[boundary]] faces = [\"x-\", \"x+\"], condition = \"...\"; \"characteristic\" takes data = \"exact\" or one formula per unknown.\n");
    s
}

fn dims(d: &[usize]) -> String {
    d.iter()
        .map(|x| x.to_string())
        .collect::<Vec<_>>()
        .join("/")
}
