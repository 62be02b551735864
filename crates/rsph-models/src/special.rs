//! Special functions for exact solutions in curved domains (`docs/theory.md` §13): the Bessel
//! functions of the first kind `J_n`, whose zeros give the modes of disk cavities and
//! waveguides.

/// `J_n(x)` for an integer order `n ≥ 0` and any real `x`, by Miller's backward recurrence
/// `J_{k−1} = (2k/x) J_k − J_{k+1}` from an order well above `max(n, |x|)`, normalised by
/// `J_0 + 2 Σ_{k ≥ 1} J_{2k} = 1` (Abramowitz & Stegun 9.1.27 and 9.1.46); relative accuracy
/// about 1e-15 where `J_n` is not near a zero, `J_n(−x) = (−1)^n J_n(x)`.
///
/// ```
/// use rsph_models::special::bessel_j;
/// // Abramowitz & Stegun, Table 9.1.
/// assert!((bessel_j(0, 1.0) - 0.765_197_686_557_966_6).abs() < 1e-15);
/// assert!((bessel_j(1, 2.0) - 0.576_724_807_756_873_4).abs() < 1e-15);
/// ```
pub fn bessel_j(n: u32, x: f64) -> f64 {
    if x == 0.0 {
        return if n == 0 { 1.0 } else { 0.0 };
    }
    if x < 0.0 {
        let s = if n % 2 == 0 { 1.0 } else { -1.0 };
        return s * bessel_j(n, -x);
    }
    if !x.is_finite() {
        return if x.is_nan() { f64::NAN } else { 0.0 };
    }
    // Start high enough that the recurrence's dominant solution has swamped the rest.
    let top = (n as f64).max(x);
    let start = 2 * ((top + 16.0 + (40.0 * top).sqrt()) as usize / 2 + 1);
    let (mut above, mut here) = (0.0f64, 1e-300f64);
    let mut sum = 0.0;
    let mut wanted = 0.0;
    for k in (1..=start).rev() {
        let below = 2.0 * k as f64 / x * here - above;
        above = here;
        here = below;
        // `here` is now J_{k−1} (unnormalised).
        if k - 1 == n as usize {
            wanted = here;
        }
        if (k - 1) % 2 == 0 && k > 1 {
            sum += 2.0 * here;
        }
        // Rescale to keep the numbers finite.
        if here.abs() > 1e250 {
            here *= 1e-250;
            above *= 1e-250;
            sum *= 1e-250;
            wanted *= 1e-250;
        }
    }
    sum += here;
    wanted / sum
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn values_match_the_tables() {
        // Abramowitz & Stegun, Tables 9.1 and 9.2 (10 digits).
        let table = [
            (0, 0.5, 0.938_469_807_2),
            (0, 5.0, -0.177_596_771_3),
            (0, 10.0, -0.245_935_764_5),
            (1, 5.0, -0.327_579_137_6),
            (1, 10.0, 0.043_472_746_17),
            (2, 1.0, 0.114_903_484_9),
            (3, 10.0, 0.058_379_379_31),
        ];
        for (n, x, v) in table {
            let j = bessel_j(n, x);
            assert!((j - v).abs() < 1e-9, "J_{n}({x}) = {j}, table {v}");
        }
    }

    #[test]
    fn the_recurrence_and_the_zeros_hold() {
        // J_{n−1} + J_{n+1} = (2n/x) J_n (A&S 9.1.27) at orders and arguments the tables
        // do not hold, and the first zeros of J_0 and J_1 (A&S Table 9.5).
        for x in [0.3, 2.7, 13.1, 41.0] {
            for n in 1..6u32 {
                let lhs = bessel_j(n - 1, x) + bessel_j(n + 1, x);
                let rhs = 2.0 * f64::from(n) / x * bessel_j(n, x);
                assert!((lhs - rhs).abs() < 1e-13, "n {n} x {x}: {lhs} {rhs}");
            }
        }
        assert!(bessel_j(0, 2.404_825_557_695_773).abs() < 1e-15);
        assert!(bessel_j(1, 3.831_705_970_207_512).abs() < 1e-15);
        assert_eq!(bessel_j(1, -2.0), -bessel_j(1, 2.0));
    }
}
