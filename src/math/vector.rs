//! Allocation-free vector kernels for the samplers' inner loops.

/// `‖a − b‖²` without allocating, summed in the order of nalgebra's `norm_squared` (eight
/// interleaved accumulators, then the tail), so it equals `(a - b).norm_squared()` bit for
/// bit and swapping one for the other changes no result.
pub fn squared_distance(a: &[f64], b: &[f64]) -> f64 {
    assert_eq!(
        a.len(),
        b.len(),
        "squared_distance of vectors of unequal length"
    );
    squared_distance_to(a, |k| b[k])
}

/// `‖a − b‖²` with `b_k = b(k)` computed on the fly (nothing stored), in the summation order
/// of [`squared_distance`], so it equals `squared_distance(a, b)` bit for bit.
pub fn squared_distance_to(a: &[f64], b: impl Fn(usize) -> f64) -> f64 {
    let n = a.len();
    let diff = |k: usize| {
        let v = a[k] - b(k);
        v * v
    };
    let mut acc = [0.0f64; 8];
    let mut i = 0;
    while n - i >= 8 {
        for (lane, slot) in acc.iter_mut().enumerate() {
            *slot += diff(i + lane);
        }
        i += 8;
    }
    let mut res = 0.0;
    res += acc[0] + acc[4];
    res += acc[1] + acc[5];
    res += acc[2] + acc[6];
    res += acc[3] + acc[7];
    for k in i..n {
        res += diff(k);
    }
    res
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::DVector;
    use rand::{Rng, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    #[test]
    fn equals_nalgebra_bit_for_bit_at_every_length() {
        let mut rng = ChaCha8Rng::seed_from_u64(5);
        for n in 0..40 {
            for _ in 0..20 {
                let a = DVector::from_fn(n, |_, _| rng.random_range(-1e3..1e3));
                let b = DVector::from_fn(n, |_, _| rng.random_range(-1e3..1e3));
                let expected = (&a - &b).norm_squared();
                let got = squared_distance(a.as_slice(), b.as_slice());
                assert_eq!(got.to_bits(), expected.to_bits(), "n = {n}");
                let on_the_fly = squared_distance_to(a.as_slice(), |k| b[k]);
                assert_eq!(on_the_fly.to_bits(), expected.to_bits(), "n = {n}");
            }
        }
    }
}
