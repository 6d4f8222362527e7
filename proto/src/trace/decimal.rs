//! An `f64` in the form `format!("{x}")` gives it, without the formatting machinery: the trace
//! writes about 25 numbers per row and peer, and `{}` was most of the cost of writing them.
//!
//! Rust's `{}` prints the shortest digits that read back as the same number (of two equally
//! close, the greater), in plain decimal notation: no exponent, no trailing `.0`, `-0` for
//! negative zero. Ryu (the `ryu` crate) finds the same shortest digits and writes them in its own
//! layout (`1e-7`, `1.0`, `1.2345e20`), which is laid out here as `{}` lays it out. The two part
//! on a tie only: where `x` is exactly halfway between two shortest candidates, Ryu takes the even
//! last digit. A tie needs `x = (10 D + 5) 10^(L - 1)` exactly, with `D 10^L` Ryu's digits, so the
//! power of two in `x` must be `L - 1`; where it is and the last digit is even, `{}` itself writes
//! the number (about never: the tests meet it on purpose). The tests hold it to `format!` byte
//! for byte.

use std::io::Write;

/// Appends `x` exactly as `write!(out, "{x}")` would.
pub fn push_f64(out: &mut Vec<u8>, x: f64) {
    if !x.is_finite() || x == 0.0 {
        write!(out, "{x}").expect("a Vec takes every byte");
        return;
    }
    let start = out.len();
    let mut buf = ryu::Buffer::new();
    let mut s = buf.format_finite(x).as_bytes();
    if let [b'-', rest @ ..] = s {
        out.push(b'-');
        s = rest;
    }
    let e = s.iter().position(|&c| c == b'e');
    let (last, power) = match e {
        None => plain(out, s),
        Some(e) => scientific(out, &s[..e], parse_exponent(&s[e + 1..])),
    };
    if last % 2 == 0 && two_adic(x) == power - 1 {
        out.truncate(start);
        write!(out, "{x}").expect("a Vec takes every byte");
    }
}

/// The exponent k of `x = m 2^k` with m odd (`x` finite and not zero).
fn two_adic(x: f64) -> i32 {
    let bits = x.to_bits();
    let (field, fraction) = ((bits >> 52) as i32 & 0x7ff, bits & ((1 << 52) - 1));
    let (m, k) = if field == 0 { (fraction, -1074) } else { (fraction | 1 << 52, field - 1075) };
    k + m.trailing_zeros() as i32
}

/// Writes Ryu's `123.0`, `12.34` or `0.00123` as `{}` does (`123`, `12.34`, `0.00123`), and
/// returns the last significant digit and the power of ten it stands for.
fn plain(out: &mut Vec<u8>, s: &[u8]) -> (u8, i32) {
    let dot = s.iter().position(|&c| c == b'.').expect("ryu writes a point without an exponent");
    let (int, frac) = (&s[..dot], &s[dot + 1..]);
    if frac == b"0" {
        out.extend_from_slice(int);
        let zeros = int.iter().rev().take_while(|&&c| c == b'0').count();
        (int[int.len() - 1 - zeros] - b'0', zeros as i32)
    } else {
        out.extend_from_slice(s);
        (frac[frac.len() - 1] - b'0', -(frac.len() as i32))
    }
}

/// Writes Ryu's `d.ddde<exp>` or `de<exp>` in plain decimals, and returns the last digit and the
/// power of ten it stands for.
fn scientific(out: &mut Vec<u8>, mantissa: &[u8], exp: i32) -> (u8, i32) {
    let (lead, rest) = match mantissa {
        [d, b'.', rest @ ..] => (*d, rest),
        [d] => (*d, &[][..]),
        _ => unreachable!("ryu's mantissa is one digit, then maybe a point and more"),
    };
    let n = 1 + rest.len() as i32;
    let digit = |i: i32| if i == 0 { lead } else { rest[i as usize - 1] };
    if exp < 0 {
        out.extend_from_slice(b"0.");
        out.extend(std::iter::repeat_n(b'0', (-exp - 1) as usize));
        out.push(lead);
        out.extend_from_slice(rest);
    } else if exp + 1 >= n {
        out.push(lead);
        out.extend_from_slice(rest);
        out.extend(std::iter::repeat_n(b'0', (exp + 1 - n) as usize));
    } else {
        out.extend((0..=exp).map(digit));
        out.push(b'.');
        out.extend((exp + 1..n).map(digit));
    }
    (digit(n - 1) - b'0', exp - (n - 1))
}

fn parse_exponent(s: &[u8]) -> i32 {
    let (neg, s) = match s {
        [b'-', rest @ ..] => (true, rest),
        _ => (false, s),
    };
    let e = s.iter().fold(0i32, |e, &c| e * 10 + (c - b'0') as i32);
    if neg { -e } else { e }
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;
    use rand::{RngExt, SeedableRng};

    fn same_as_format(x: f64) {
        let mut out = Vec::new();
        push_f64(&mut out, x);
        assert_eq!(String::from_utf8(out).unwrap(), format!("{x}"), "bits {:#x}", x.to_bits());
    }

    #[test]
    // The midpoints are written exactly, as the values they are (clippy would round them).
    #[allow(clippy::excessive_precision)]
    fn the_edges_are_written_as_format_writes_them() {
        let edges = [
            0.0,
            -0.0,
            1.0,
            -1.0,
            0.1,
            0.3,
            1e-7,
            1e-300,
            1e300,
            1e16,
            1e15,
            123456789012345680.0,
            f64::MIN_POSITIVE,
            f64::MIN_POSITIVE / 3.0,
            5e-324,
            f64::MAX,
            f64::MIN,
            f64::EPSILON,
            f64::NAN,
            f64::INFINITY,
            f64::NEG_INFINITY,
            311.7822666833087,
            -0.00000003105744195153193,
            2.5,
            100.0,
            0.001,
            9007199254740993.0,
            // Exact midpoints between two shortest candidates: `{}` takes the greater.
            2086845729129147.25,
            2086845729129147.75,
            -2086845729129147.25,
            4503599627370496.5,
        ];
        for x in edges {
            same_as_format(x);
        }
    }

    #[test]
    fn a_million_random_bit_patterns_are_written_as_format_writes_them() {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(7);
        for _ in 0..1_000_000 {
            same_as_format(f64::from_bits(rng.random::<u64>()));
        }
    }

    #[test]
    fn decimal_fractions_and_integers_are_written_as_format_writes_them() {
        // Short decimals are where a layout slip (a point, a zero) would show.
        for k in -20_000i64..=20_000 {
            for e in [-12, -7, -3, -1, 0, 1, 3, 15, 16, 17, 22] {
                same_as_format(k as f64 * 10f64.powi(e));
            }
        }
    }

    #[test]
    fn numbers_of_few_fraction_bits_are_written_as_format_writes_them() {
        // Their exact expansions are short, so the shortest digits often tie.
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(11);
        for _ in 0..200_000 {
            let m = rng.random::<u64>() >> rng.random_range(11..64);
            let e = rng.random_range(-12..12);
            same_as_format(m as f64 * 2f64.powi(e));
            same_as_format(-(m as f64) * 2f64.powi(e));
        }
    }

    proptest! {
        #[test]
        fn any_number_in_the_traces_range_is_written_as_format_writes_it(x in -1e6..1e6f64) {
            let mut out = Vec::new();
            push_f64(&mut out, x);
            prop_assert_eq!(String::from_utf8(out).unwrap(), format!("{x}"));
        }
    }
}
