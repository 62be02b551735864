//! The errors of the consistent pair coefficients.

/// Errors of [`crate::ConsistentPairs`].
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum CorrectionError {
    /// An out-of-range option, or a solver that needs the `sparse-cholesky` feature.
    #[error("invalid correction option: {0}")]
    InvalidOption(String),
    /// A field of [`crate::CorrectionOptions`]' solver out of range.
    #[error("correction option `{option}`: {message}")]
    BadOption {
        /// The field at fault (`tolerance`, `max_iterations`).
        option: &'static str,
        /// What is wrong.
        message: String,
    },
    /// A pair of a subset's neighbour lists that the whole set's lists do not hold
    /// ([`crate::ConsistentPairs::restrict`]).
    #[error(
        "particle {particle} has the neighbour {neighbour} in the subset's lists but not in the \
         lists the consistent pair coefficients were built on"
    )]
    PairNotInSet {
        /// The particle, by its index in the whole set.
        particle: usize,
        /// The neighbour, by its index in the whole set.
        neighbour: usize,
    },
    /// Consistent pair coefficients need a periodic box (`docs/theory.md` §11).
    #[error(
        "consistent pair coefficients need every axis periodic, but axis {axis} is not: in a closed \
         box exactness for constants and for linear functions contradict each other (docs/theory.md §11)"
    )]
    NonPeriodicAxis {
        /// The first non-periodic axis.
        axis: usize,
    },
    /// A particle whose weighted neighbours do not span R^d affinely: its correction
    /// constraints cannot be met.
    #[error(
        "particle {particle} at {position} ({neighbors} neighbours) has too few neighbours in the kernel \
         support for consistent pair coefficients: its constraints cannot be met (use a larger eta)"
    )]
    DegenerateNeighbourhood {
        /// The first particle at fault.
        particle: usize,
        /// Its position.
        position: String,
        /// Its neighbour count.
        neighbors: usize,
    },
    /// The pairs with a non-zero coefficient split the particles into several groups: within a
    /// group that does not wrap around the periodic box the two constraints contradict each
    /// other, as in a closed box.
    #[error(
        "consistent pair coefficients: the kernel supports split the particles into {components} \
         disconnected groups (particle {particle} at {position} is not connected to particle 0): \
         the constraints cannot be met on a group that does not wrap around the box \
         (docs/theory.md §11); use a larger eta or volumes from the positions"
    )]
    DisconnectedPairs {
        /// The number of groups.
        components: usize,
        /// A particle outside the group of particle 0.
        particle: usize,
        /// Its position.
        position: String,
    },
    /// The multiplier solve did not reach the tolerance.
    #[error(
        "consistent pair coefficients: the solver stopped after {iterations} iteration(s) with relative \
         constraint residual {residual:e} above the tolerance {tolerance:e} (raise max_iterations, \
         loosen the tolerance, or warm-start from the previous multipliers)"
    )]
    CorrectionNotConverged {
        /// Iterations done.
        iterations: usize,
        /// The relative constraint residual reached.
        residual: f64,
        /// The tolerance asked for.
        tolerance: f64,
    },
    /// The sparse Cholesky factorisation failed.
    #[error("consistent pair coefficients: sparse Cholesky failed: {0}")]
    CholeskyFailed(String),
}
