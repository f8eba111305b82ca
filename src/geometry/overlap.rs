//! Overlaps to full relative precision.
//!
//! An overlap h = r_i + r_j - |x_i - x_j| of 1e-11 m between centres 1e-4 m
//! apart loses five digits if |x_i - x_j| is rounded to a double first
//! (its spacing there is 1.4e-20 m): the force then carries round-off of
//! ~1e-9 relative that keeps a resting stack trembling. Here the distance
//! is formed in double-double arithmetic (Dekker's exact products, Knuth's
//! exact sums) from the separation and the centres' low-order parts, and
//! the radius sum is subtracted from its high part first, which is exact.
//! Overlaps larger than 1e-5 of the radius sum lose nothing that matters
//! in plain doubles and skip this.

use crate::geometry::Vec3;

/// Splits a into two halves with 26 significant bits each (Dekker 1971).
#[inline(always)]
fn split(a: f64) -> (f64, f64) {
    let c = 134_217_729.0 * a;
    let hi = c - (c - a);
    (hi, a - hi)
}

/// a * a as an unevaluated sum p + e, exactly.
#[inline(always)]
fn exact_square(a: f64) -> (f64, f64) {
    let p = a * a;
    let (h, l) = split(a);
    (p, ((h * h - p) + 2.0 * h * l) + l * l)
}

/// a + b as an unevaluated sum s + e, exactly (Knuth's TwoSum).
#[inline(always)]
fn exact_sum(a: f64, b: f64) -> (f64, f64) {
    let s = a + b;
    let bb = s - a;
    (s, (a - (s - bb)) + (b - bb))
}

/// Overlaps above this fraction of the radius sum keep at least 11 digits
/// in plain doubles, and take the plain path.
const PLAIN_ENOUGH: f64 = 1e-5;

/// The overlap `radius_sum - |high + low|` (m), where `high` is the rounded
/// separation of the centres and `low` the difference of their low-order
/// parts; and the distance |high + low| rounded to a double (m).
#[inline(always)]
pub fn pair_overlap(high: &Vec3, low: &Vec3, radius_sum: f64) -> (f64, f64) {
    let dist = (high + low).norm();
    if radius_sum - dist > PLAIN_ENOUGH * radius_sum {
        return (radius_sum - dist, dist);
    }
    let (mut s, mut s_err) = (0.0, 0.0);
    for a in 0..3 {
        let (p, e) = exact_square(high[a]);
        let (t, t_err) = exact_sum(s, p);
        s = t;
        s_err += t_err + e + 2.0 * high[a] * low[a];
    }
    let r = s.sqrt();
    let (rr, rr_err) = exact_square(r);
    let r_low = ((s - rr) - rr_err + s_err) / (2.0 * r);
    ((radius_sum - r) - r_low, r + r_low)
}

/// The overlap `radius - (distance + low)` (m) of a sphere on a wall, with
/// `distance` the rounded centre-to-plane distance and `low` the low-order
/// part of the centre along the wall normal.
#[inline(always)]
pub fn wall_overlap(distance: f64, low: f64, radius: f64) -> f64 {
    (radius - distance) - low
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Against exact integer arithmetic in units of 2^-80 m: centres 1e-4 m
    /// apart, overlaps of 9e-12 to 4e-11 m, relative error below 1e-12
    /// (plain doubles are off by up to ~1e-9 here).
    #[test]
    fn pair_overlap_is_precise_where_plain_doubles_lose_digits() {
        let unit = (2.0f64).powi(-80);
        let r_sum = 1.0e-4;
        for (k, dz) in [1.0e-4 - 3.7e-11, 1.0e-4 - 8.7e-12, 1.0e-4 - 2.5e-11].into_iter().enumerate() {
            let low = Vec3::new(0.0, 0.0, (k as f64 + 1.0) * 3.0e-21);
            let high = Vec3::new(0.0, 0.0, dz);
            let h_units = (r_sum / unit) as i128 - (dz / unit) as i128 - (low.z / unit).round() as i128;
            let exact = h_units as f64 * unit;
            let (h, _) = pair_overlap(&high, &low, r_sum);
            assert!((h / exact - 1.0).abs() < 1e-12, "precise {h:e} vs {exact:e}");
        }
    }
}
