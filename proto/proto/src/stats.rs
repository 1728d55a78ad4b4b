//! Quantiles, computed one way everywhere the fleet reports a median or a p99 (status,
//! telemetry, benches, load tests): the nearest rank, `v[round((n - 1) q)]` of the sorted
//! values.

/// The `q` quantile (0 to 1) of values already sorted ascending (integers, or floats sorted
/// by [`f64::total_cmp`]); 0 when there are none.
pub fn quantile_sorted<T: Copy + Default>(sorted: &[T], q: f64) -> T {
    if sorted.is_empty() {
        return T::default();
    }
    let rank = ((sorted.len() - 1) as f64 * q.clamp(0.0, 1.0)).round() as usize;
    sorted[rank]
}

/// The `q` quantile of `v`, sorting it in place; 0 when empty.
pub fn quantile(v: &mut [u64], q: f64) -> u64 {
    v.sort_unstable();
    quantile_sorted(v, q)
}

/// `(p50, p99, max)` of `values`, in any order; zeros when there are none.
pub fn p50_p99_max(values: impl IntoIterator<Item = u64>) -> (u64, u64, u64) {
    let mut v: Vec<u64> = values.into_iter().collect();
    v.sort_unstable();
    (
        quantile_sorted(&v, 0.5),
        quantile_sorted(&v, 0.99),
        v.last().copied().unwrap_or(0),
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn quantiles_are_nearest_rank() {
        let mut v: Vec<u64> = (1..=100).rev().collect();
        assert_eq!(quantile(&mut v, 0.5), 51);
        assert_eq!(quantile_sorted(&v, 0.99), 99);
        assert_eq!(quantile_sorted(&v, 1.0), 100);
        assert_eq!(quantile_sorted::<u64>(&[], 0.5), 0);
        assert_eq!(quantile_sorted(&[0.5, 1.5, 2.5], 0.5), 1.5);
        assert_eq!(p50_p99_max([3, 1, 2]), (2, 3, 3));
        assert_eq!(p50_p99_max([]), (0, 0, 0));
    }
}
