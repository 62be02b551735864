//! Orders of convergence: the experimental order between two levels and the least-squares slope
//! of `log e` against `log h` over all levels.

/// The experimental order of convergence between two levels,
/// `log(e_coarse / e_fine) / log(h_coarse / h_fine)`; `None` when an error or a spacing is not a
/// finite positive number or the two spacings are equal.
pub fn eoc(h_coarse: f64, e_coarse: f64, h_fine: f64, e_fine: f64) -> Option<f64> {
    let ok = |v: f64| v.is_finite() && v > 0.0;
    if !(ok(h_coarse) && ok(e_coarse) && ok(h_fine) && ok(e_fine)) || h_coarse == h_fine {
        return None;
    }
    let order = (e_coarse / e_fine).ln() / (h_coarse / h_fine).ln();
    order.is_finite().then_some(order)
}

/// The EOC of every level against the previous one: `None` for the first level.
pub fn eocs(h: &[f64], e: &[f64]) -> Vec<Option<f64>> {
    (0..h.len().min(e.len()))
        .map(|k| {
            if k == 0 {
                None
            } else {
                eoc(h[k - 1], e[k - 1], h[k], e[k])
            }
        })
        .collect()
}

/// The slope `p` of the least-squares line `log e = log C + p log h` through all levels: the
/// fitted order. `None` with fewer than two usable levels (finite positive `h` and `e`) or when
/// all usable spacings are equal.
pub fn fitted_order(h: &[f64], e: &[f64]) -> Option<f64> {
    let points: Vec<(f64, f64)> = h
        .iter()
        .zip(e)
        .filter(|(h, e)| h.is_finite() && **h > 0.0 && e.is_finite() && **e > 0.0)
        .map(|(h, e)| (h.ln(), e.ln()))
        .collect();
    if points.len() < 2 {
        return None;
    }
    let n = points.len() as f64;
    let mx = points.iter().map(|p| p.0).sum::<f64>() / n;
    let my = points.iter().map(|p| p.1).sum::<f64>() / n;
    let sxx: f64 = points.iter().map(|p| (p.0 - mx) * (p.0 - mx)).sum();
    let sxy: f64 = points.iter().map(|p| (p.0 - mx) * (p.1 - my)).sum();
    if !(sxx > 0.0) {
        return None;
    }
    let slope = sxy / sxx;
    slope.is_finite().then_some(slope)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn close(a: f64, b: f64) -> bool {
        (a - b).abs() <= 1e-12 * b.abs().max(1.0)
    }

    #[test]
    fn eoc_of_exact_powers() {
        // e = h²: halving h divides the error by 4.
        assert!(close(eoc(0.1, 0.01, 0.05, 0.0025).unwrap(), 2.0));
        // e = h^½ with a ratio of 4 between the spacings: 0.5.
        assert!(close(
            eoc(0.4, 0.4f64.sqrt(), 0.1, 0.1f64.sqrt()).unwrap(),
            0.5
        ));
        // An error that does not change: order 0; one that grows: negative.
        assert!(close(eoc(0.1, 0.3, 0.05, 0.3).unwrap(), 0.0));
        assert!(close(eoc(0.1, 0.1, 0.05, 0.2).unwrap(), -1.0));
    }

    #[test]
    fn eoc_rejects_unusable_levels() {
        assert_eq!(eoc(0.1, 0.0, 0.05, 0.01), None);
        assert_eq!(eoc(0.1, f64::NAN, 0.05, 0.01), None);
        assert_eq!(eoc(0.1, 0.02, 0.1, 0.01), None);
        assert_eq!(eoc(-0.1, 0.02, 0.05, 0.01), None);
    }

    #[test]
    fn eocs_leave_the_first_level_empty() {
        // h = 1, 1/2, 1/4 with e = 1, 1/2, 1/8: orders 1 then 2.
        let v = eocs(&[1.0, 0.5, 0.25], &[1.0, 0.5, 0.125]);
        assert_eq!(v.len(), 3);
        assert_eq!(v[0], None);
        assert!(close(v[1].unwrap(), 1.0));
        assert!(close(v[2].unwrap(), 2.0));
    }

    #[test]
    fn least_squares_order_by_hand() {
        // x = ln h = (0, −l, −2l), y = ln e = (0, −l, −3l) with l = ln 2: x̄ = −l, ȳ = −4l/3,
        // Σ dx dy = l²(4/3 + 5/3) = 3l², Σ dx² = 2l²: slope 3/2.
        assert!(close(
            fitted_order(&[1.0, 0.5, 0.25], &[1.0, 0.5, 0.125]).unwrap(),
            1.5
        ));
        // Exact power law e = 3 h: slope 1 whatever the constant.
        let h = [0.1, 0.05, 0.02, 0.01];
        let e: Vec<f64> = h.iter().map(|h| 3.0 * h).collect();
        assert!(close(fitted_order(&h, &e).unwrap(), 1.0));
        // Four points h = 1, 1/2, 1/4, 1/8 with e = 1, 1, 1/4, 1/4 (x = 0, −l, −2l, −3l and
        // y = 0, 0, −2l, −2l): x̄ = −3l/2, ȳ = −l, Σ dx dy = l²(3/2 + 1/2 + 1/2 + 3/2) = 4l²,
        // Σ dx² = l²(9/4 + 1/4 + 1/4 + 9/4) = 5l²: slope 4/5.
        assert!(close(
            fitted_order(&[1.0, 0.5, 0.25, 0.125], &[1.0, 1.0, 0.25, 0.25]).unwrap(),
            0.8
        ));
        // Two points: the slope is their EOC.
        assert!(close(
            fitted_order(&[0.2, 0.1], &[0.3, 0.2]).unwrap(),
            eoc(0.2, 0.3, 0.1, 0.2).unwrap()
        ));
    }

    #[test]
    fn least_squares_skips_unusable_levels() {
        assert_eq!(fitted_order(&[0.1], &[0.01]), None);
        assert_eq!(fitted_order(&[0.1, 0.1], &[0.01, 0.02]), None);
        assert_eq!(fitted_order(&[0.1, 0.05], &[0.0, 0.02]), None);
        assert!(close(
            fitted_order(&[0.1, 0.05, 0.025], &[0.01, f64::NAN, 0.000625]).unwrap(),
            2.0
        ));
    }
}
