//! Special functions: ln Γ (Lanczos) and the multivariate ln Γ_d.

use std::f64::consts::PI;

/// Lanczos coefficients for g = 7, n = 9 (Numerical Recipes 3rd ed., §6.1; relative
/// error below 1e-15 for positive arguments).
const LANCZOS_G: f64 = 7.0;
const LANCZOS_COEF: [f64; 9] = [
    0.999_999_999_999_809_9,
    676.520_368_121_885_1,
    -1_259.139_216_722_402_8,
    771.323_428_777_653_1,
    -176.615_029_162_140_6,
    12.507_343_278_686_905,
    -0.138_571_095_265_720_12,
    9.984_369_578_019_572e-6,
    1.505_632_735_149_311_6e-7,
];

/// Below this, `ln Γ(x) = −ln x` to double precision (the next term, γx, is under 1e-17).
const TINY: f64 = 1e-17;

/// `ln Γ(x)` for `x > 0` (reflection formula below 0.5). Returns NaN for `x ≤ 0`.
pub fn ln_gamma(x: f64) -> f64 {
    if x <= 0.0 || x.is_nan() {
        return f64::NAN;
    }
    if x < TINY {
        // ln Γ(x) = −ln x − γx + O(x²): −ln x to double precision, where π / sin(πx) of the
        // reflection below would overflow (x below about 1e-308, e.g. τ = 1e-320).
        return -x.ln();
    }
    if x < 0.5 {
        // Γ(x) Γ(1−x) = π / sin(πx)
        return (PI / (PI * x).sin()).ln() - ln_gamma(1.0 - x);
    }
    let x = x - 1.0;
    let mut a = LANCZOS_COEF[0];
    let t = x + LANCZOS_G + 0.5;
    for (i, &c) in LANCZOS_COEF.iter().enumerate().skip(1) {
        a += c / (x + i as f64);
    }
    0.5 * (2.0 * PI).ln() + (x + 0.5) * t.ln() - t + a.ln()
}

/// Multivariate `ln Γ_d(a) = d(d−1)/4 · ln π + Σ_{j=1..d} ln Γ(a + (1−j)/2)`, for `a > (d−1)/2`.
pub fn ln_multigamma(a: f64, d: usize) -> f64 {
    let df = d as f64;
    df * (df - 1.0) / 4.0 * PI.ln()
        + (1..=d)
            .map(|j| ln_gamma(a + (1.0 - j as f64) / 2.0))
            .sum::<f64>()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ln_gamma_matches_known_values() {
        // Γ(n) = (n−1)!; Γ(1/2) = √π; Γ(0.1) = 9.513507698668732 (Abramowitz & Stegun 6.1).
        assert!((ln_gamma(1.0)).abs() < 1e-14);
        assert!((ln_gamma(2.0)).abs() < 1e-14);
        assert!((ln_gamma(5.0) - 24f64.ln()).abs() < 1e-13);
        assert!((ln_gamma(0.5) - PI.sqrt().ln()).abs() < 1e-14);
        assert!((ln_gamma(0.1) - 9.513_507_698_668_732_f64.ln()).abs() < 1e-13);
        let f170: f64 = (1..170).map(|k| (k as f64).ln()).sum();
        assert!((ln_gamma(170.0) - f170).abs() < 1e-9);
        assert!(ln_gamma(0.0).is_nan());
    }

    #[test]
    fn ln_gamma_of_tiny_arguments_is_finite_and_continuous() {
        // Γ(x) ≈ 1/x − γ near 0; at 1e-320 the reflection formula overflowed to +∞.
        for x in [1e-320f64, 5e-324, 1e-200] {
            let v = ln_gamma(x);
            assert!(v.is_finite() && (v + x.ln()).abs() < 1e-12, "{x}: {v}");
        }
        let euler_gamma = 0.577_215_664_901_532_9;
        for x in [1e-16f64, 1e-12, 1e-8] {
            let series = -x.ln() - euler_gamma * x;
            assert!((ln_gamma(x) - series).abs() < 1e-12, "{x}");
        }
        assert!((ln_gamma(TINY * 0.999) - ln_gamma(TINY * 1.001)).abs() < 1e-2);
    }

    #[test]
    fn ln_gamma_recurrence_holds() {
        for &x in &[0.3, 1.7, 4.2, 33.3, 250.5] {
            assert!((ln_gamma(x + 1.0) - ln_gamma(x) - f64::ln(x)).abs() < 1e-11);
        }
    }

    #[test]
    fn multigamma_reduces_to_gamma_and_recurs() {
        assert!((ln_multigamma(2.3, 1) - ln_gamma(2.3)).abs() < 1e-14);
        // Γ_d(a) = π^{(d−1)/2} Γ(a) Γ_{d−1}(a − 1/2)
        let (a, d) = (7.2, 5);
        let rhs = (d as f64 - 1.0) / 2.0 * PI.ln() + ln_gamma(a) + ln_multigamma(a - 0.5, d - 1);
        assert!((ln_multigamma(a, d) - rhs).abs() < 1e-11);
    }
}
