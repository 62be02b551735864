//! The damage the fuzzing of the readers does to valid files, shared by the fuzzing of the
//! particle and checkpoint readers (this crate) and of the configuration reader (`rsph`, which
//! includes this file): bit flips, overwritten bytes, truncations, deletions, repeats and
//! insertions of bytes or of tokens the format gives meaning to.

use proptest::prelude::*;

/// A damage done to a valid file. Positions are taken modulo the length.
#[derive(Clone, Debug)]
pub enum Mutation {
    /// Flip bit `bit` of the byte at the position.
    Flip(usize, u8),
    /// Overwrite the byte at the position.
    Set(usize, u8),
    /// Keep only the first bytes.
    Truncate(usize),
    /// Remove up to `len` bytes from the position.
    Delete(usize, usize),
    /// Repeat up to `len` bytes from the position.
    Repeat(usize, usize),
    /// Insert bytes at the position.
    Insert(usize, Vec<u8>),
    /// Insert the token of that index at the position.
    Token(usize, usize),
}

/// Any mutation, with token indices below `tokens`.
pub fn mutation(tokens: usize) -> impl Strategy<Value = Mutation> {
    prop_oneof![
        (any::<usize>(), 0u8..8).prop_map(|(at, bit)| Mutation::Flip(at, bit)),
        (any::<usize>(), any::<u8>()).prop_map(|(at, b)| Mutation::Set(at, b)),
        any::<usize>().prop_map(Mutation::Truncate),
        (any::<usize>(), 1usize..64).prop_map(|(at, len)| Mutation::Delete(at, len)),
        (any::<usize>(), 1usize..64).prop_map(|(at, len)| Mutation::Repeat(at, len)),
        (any::<usize>(), prop::collection::vec(any::<u8>(), 1..16))
            .prop_map(|(at, b)| Mutation::Insert(at, b)),
        (any::<usize>(), 0..tokens).prop_map(|(at, k)| Mutation::Token(at, k)),
    ]
}

/// `seed` with `mutations` applied in turn, tokens taken from `tokens`.
pub fn apply(seed: &[u8], mutations: &[Mutation], tokens: &[&str]) -> Vec<u8> {
    let mut b = seed.to_vec();
    for m in mutations {
        let at = |p: usize, b: &Vec<u8>| p % (b.len() + 1);
        match m {
            Mutation::Flip(p, bit) if !b.is_empty() => {
                let k = p % b.len();
                b[k] ^= 1 << bit;
            }
            Mutation::Set(p, v) if !b.is_empty() => {
                let k = p % b.len();
                b[k] = *v;
            }
            Mutation::Truncate(p) => {
                let k = at(*p, &b);
                b.truncate(k);
            }
            Mutation::Delete(p, len) => {
                let k = at(*p, &b);
                let end = (k + len).min(b.len());
                b.drain(k..end);
            }
            Mutation::Repeat(p, len) => {
                let k = at(*p, &b);
                let end = (k + len).min(b.len());
                let piece = b[k..end].to_vec();
                b.splice(k..k, piece);
            }
            Mutation::Insert(p, bytes) => {
                let k = at(*p, &b);
                b.splice(k..k, bytes.iter().copied());
            }
            Mutation::Token(p, t) => {
                let k = at(*p, &b);
                b.splice(k..k, tokens[*t].bytes());
            }
            _ => {}
        }
    }
    b
}
