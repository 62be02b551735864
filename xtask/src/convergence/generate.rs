//! Particle sets that the run configuration has no generator for, written as `x,volume` CSV
//! files for `particles.distribution = "file"`.

use super::study::Generator;
use anyhow::{Context, Result, bail};
use rsph::config::RunConfig;
use std::fmt::Write as _;
use std::path::Path;

/// SplitMix64: a small portable generator, so that a seed gives the same set everywhere.
struct SplitMix64(u64);

impl SplitMix64 {
    fn next_u64(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9e37_79b9_7f4a_7c15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
        z ^ (z >> 31)
    }

    /// Uniform in [0, 1) with 53 random bits.
    fn unit(&mut self) -> f64 {
        (self.next_u64() >> 11) as f64 * (1.0 / (1u64 << 53) as f64)
    }
}

/// Positions and volumes of a generated set in the configuration's box (1D).
pub fn points(g: &Generator, config: &RunConfig, n: usize) -> Result<(Vec<f64>, Vec<f64>)> {
    if config.domain.dimension != 1 {
        bail!("jittered-voronoi sets exist in 1D only");
    }
    if n < 3 {
        bail!("a jittered-voronoi set needs at least 3 particles, not {n}");
    }
    let Generator::JitteredVoronoi { jitter, seed } = *g;
    let lower = config.domain.lower()[0];
    let length = config.domain.length()[0];
    let h = length / n as f64;
    let mut rng = SplitMix64(seed);
    // Offsets from the lattice in units of h; |offset| < ½ keeps the order of the points.
    let offset: Vec<f64> = (0..n).map(|_| jitter * (2.0 * rng.unit() - 1.0)).collect();
    let u = |k: usize| (k as f64 + 0.5 + offset[k]) * h;
    // Beyond the ends: the neighbour across the seam on a periodic axis, the mirror image
    // across the face on a bounded one (the cell ends at the face).
    let periodic = config.domain.periodic()[0];
    let (before, after) = if periodic {
        (u(n - 1) - length, u(0) + length)
    } else {
        (-u(0), 2.0 * length - u(n - 1))
    };
    let mut x = Vec::with_capacity(n);
    let mut w = Vec::with_capacity(n);
    for k in 0..n {
        let right = if k + 1 == n { after } else { u(k + 1) };
        let left = if k == 0 { before } else { u(k - 1) };
        x.push(lower + u(k));
        w.push(0.5 * (right - left));
    }
    Ok((x, w))
}

/// Writes the set of `n` particles to `path` (creating its directory).
pub fn write(g: &Generator, config: &RunConfig, n: usize, path: &Path) -> Result<()> {
    let (x, w) = points(g, config, n)?;
    let mut text = String::with_capacity(48 * n + 16);
    text.push_str("x,volume\n");
    for (x, w) in x.iter().zip(&w) {
        let _ = writeln!(text, "{x:e},{w:e}");
    }
    if let Some(dir) = path.parent() {
        std::fs::create_dir_all(dir).with_context(|| format!("creating {}", dir.display()))?;
    }
    std::fs::write(path, text).with_context(|| format!("writing particle file {}", path.display()))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn voronoi_volumes_partition_the_box() {
        let text = "[domain]\ndimension = 1\nlower = [-1.0]\nlength = [2.0]\n[particles]\n\
                    distribution = \"lattice\"\nper_side = 10\n[model]\nname = \"advection\"\n\
                    [initial]\nsolution = \"plane-wave\"\n[time]\nfinal = 0.1\n";
        let c = RunConfig::from_toml(text, "t", &[]).unwrap();
        let g = Generator::JitteredVoronoi {
            jitter: 0.3,
            seed: 9,
        };
        let (x, w) = points(&g, &c, 50).unwrap();
        assert_eq!(x.len(), 50);
        assert!((w.iter().sum::<f64>() - 2.0).abs() < 1e-12);
        // In a closed box the end cells reach the faces: [−1, (x_0 + x_1)/2] at the lower one.
        let closed = RunConfig::from_toml(
            &text.replace("length = [2.0]", "length = [2.0]\nperiodic = [false]"),
            "t",
            &[],
        )
        .unwrap();
        let (xc, wc) = points(&g, &closed, 50).unwrap();
        assert_eq!(xc, x);
        assert!((wc.iter().sum::<f64>() - 2.0).abs() < 1e-12);
        assert!((wc[0] - (0.5 * (x[0] + x[1]) + 1.0)).abs() < 1e-14);
        assert!((wc[49] - (1.0 - 0.5 * (x[48] + x[49]))).abs() < 1e-14);
        assert_eq!(wc[1..49], w[1..49]);
        assert!(w.iter().all(|&w| w > 0.2 * 2.0 / 50.0));
        assert!(x.windows(2).all(|p| p[0] < p[1]));
        assert!(x[0] > -1.0 && x[49] < 1.0);
        // The same seed gives the same set; another seed another one.
        assert_eq!(points(&g, &c, 50).unwrap().0, x);
        let other = Generator::JitteredVoronoi {
            jitter: 0.3,
            seed: 10,
        };
        assert_ne!(points(&other, &c, 50).unwrap().0, x);
    }
}
