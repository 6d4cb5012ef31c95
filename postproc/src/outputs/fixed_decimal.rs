//! Fixed-point decimal text of a number with a given count of decimals, appended to a reused
//! buffer: the same text as `format!("{v:.decimals$}")`, by integer arithmetic where that is
//! provably the same (the CSV writers format millions of numbers; the core formatter's exact
//! decimal expansion dominated their time).
//!
//! Fast path: `k = round(v * 10^d)` is the printed digit string when `v * 10^d` lies within a
//! quarter of the integer `k` (the floating-point product is within half an ulp of the exact
//! one, far less than the quarter for `|k| < 2^50`, so the exact decimal expansion of `v` rounds
//! to `k` as well, whatever the rule at ties). Every number the writers pass is already rounded
//! to its decimals ([`crate::outputs::tidy`]), so the fast path is the rule; anything else
//! (halfway cases, huge values, NaN, infinities) goes to the core formatter.

use std::fmt::Write as _;

/// `10^d` for `d` = 0..=9.
const POW10: [f64; 10] = [1.0, 1e1, 1e2, 1e3, 1e4, 1e5, 1e6, 1e7, 1e8, 1e9];

/// Largest `|k|` the fast path prints (below 2^50: the product's rounding error stays far
/// below a quarter).
const MAX_SCALED: f64 = 1e15;

/// Appends `v` with `decimals` (0..=9) digits after the point to `out`, the text of
/// `format!("{v:.decimals$}")` (sign of a negative zero included).
pub fn push_fixed(out: &mut String, v: f64, decimals: usize) {
    let Some(&scale) = POW10.get(decimals) else {
        let _ = write!(out, "{v:.decimals$}");
        return;
    };
    let x = v * scale;
    let k = x.round();
    if !(k.abs() < MAX_SCALED && (x - k).abs() < 0.25) {
        let _ = write!(out, "{v:.decimals$}");
        return;
    }
    if v.is_sign_negative() {
        out.push('-');
    }
    // Digits of |k|, least significant first, padded to decimals + 1 digits (a leading 0 before
    // the point).
    let mut n = k.abs() as u64;
    let mut buf = [0u8; 24];
    let mut len = 0;
    while n > 0 || len <= decimals {
        buf[len] = b'0' + (n % 10) as u8;
        n /= 10;
        len += 1;
    }
    for i in (0..len).rev() {
        out.push(buf[i] as char);
        if i == decimals && decimals > 0 {
            out.push('.');
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    fn fast(v: f64, d: usize) -> String {
        let mut s = String::new();
        push_fixed(&mut s, v, d);
        s
    }

    #[test]
    fn edge_values_print_as_the_core_formatter() {
        for v in [
            0.0,
            -0.0,
            1.0,
            -1.0,
            0.5,
            -0.5,
            1e-7,
            -1e-7,
            0.0000005,
            0.0000015,
            2.5e-6,
            123456.789012,
            -0.000001,
            999999.9999995,
            1e9,
            1e14,
            -3.7e15,
            1e300,
            f64::NAN,
            f64::INFINITY,
            f64::NEG_INFINITY,
            f64::MIN_POSITIVE,
        ] {
            for d in [0, 1, 3, 6, 9, 12] {
                assert_eq!(fast(v, d), format!("{v:.d$}"), "{v:e} with {d} decimals");
            }
        }
    }

    proptest! {
        #[test]
        fn same_text_as_the_core_formatter(m in -1e7..1e7f64, e in -12i32..6, d in 0usize..10) {
            let v = m * 10f64.powi(e);
            prop_assert_eq!(fast(v, d), format!("{v:.d$}"));
            // The writers pass values already rounded to their decimals: the fast path.
            let t = crate::outputs::tidy(v, d as i32);
            prop_assert_eq!(fast(t, d), format!("{t:.d$}"));
        }
    }
}
