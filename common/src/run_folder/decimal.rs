//! Numbers as `trajectory.csv` writes them: exactly what Rust's `Display` prints for an `f64`
//! (the shortest decimal that reads back as the same number, never in exponent form: `0.0001`,
//! `1e21` as `1000000000000000000000`, `-0` for negative zero), produced several times faster.
//!
//! The digits come from [`ryu`], which finds the same shortest, closest decimal as `Display`;
//! they are then laid out the way `Display` lays them out. The two differ only on an exact tie
//! between two shortest candidates (ryu rounds it to even, `Display` up). A tie needs a number
//! whose exact decimal expansion is the candidates' length plus one digit, ending in 5, and two
//! candidates of that length within its rounding interval, which takes at least 16 significant
//! digits. An `f64` m·2^e (m odd) has an exact expansion of about 0.7·|e| digits or more when
//! e < 0, so 18 digits or fewer only when e ≥ −25: the number times 2^25 is an integer. Numbers
//! that could tie (16 digits or more, and an integer times 2^−25, which includes every number of
//! magnitude 2^27 and above) are handed to `Display` itself; the UAVs' states, wrenches and
//! set-points in a room almost never are.

use std::io::Write;

/// 2^25: a number times this that is an integer has an exact decimal expansion short enough
/// to tie.
const TIE_SCALE: f64 = 33_554_432.0;

/// Appends `v` to `out` as `format!("{v}")` would.
pub fn push_f64(out: &mut Vec<u8>, v: f64, digits: &mut ryu::Buffer) {
    if !v.is_finite() {
        let _ = write!(out, "{v}");
        return;
    }
    let shortest = digits.format_finite(v).as_bytes();
    let (negative, digit_count, decimal_point, buf) = parse(shortest);
    let digits = &buf[..digit_count];
    if digit_count >= 16 {
        let scaled = v * TIE_SCALE;
        if !scaled.is_finite() || scaled.fract() == 0.0 {
            let _ = write!(out, "{v}");
            return;
        }
    }
    if negative {
        out.push(b'-');
    }
    if digits.is_empty() {
        out.push(b'0');
    } else if decimal_point <= 0 {
        out.extend_from_slice(b"0.");
        out.resize(out.len() + (-decimal_point) as usize, b'0');
        out.extend_from_slice(digits);
    } else if decimal_point as usize >= digits.len() {
        out.extend_from_slice(digits);
        out.resize(out.len() + decimal_point as usize - digits.len(), b'0');
    } else {
        let (int, frac) = digits.split_at(decimal_point as usize);
        out.extend_from_slice(int);
        out.push(b'.');
        out.extend_from_slice(frac);
    }
}

/// ryu's form (`-`? digits, `.` digits?, `e` exponent?) as (negative, significant digit count,
/// where the decimal point falls among them, the digits with no leading or trailing zeros).
fn parse(text: &[u8]) -> (bool, usize, i32, [u8; 24]) {
    let negative = text.first() == Some(&b'-');
    let mut buf = [0u8; 24];
    let mut count = 0usize;
    let mut point: Option<i32> = None;
    let mut exponent = 0i32;
    let mut rest = &text[negative as usize..];
    while let Some((&c, tail)) = rest.split_first() {
        match c {
            b'0'..=b'9' => {
                // Leading zeros only move the point.
                if count == 0 && c == b'0' {
                    point = point.map(|p| p - 1);
                } else {
                    buf[count] = c;
                    count += 1;
                }
            }
            b'.' => point = Some(count as i32),
            b'e' => {
                let (minus, digits) = match tail.split_first() {
                    Some((b'-', d)) => (true, d),
                    _ => (false, tail),
                };
                let e = digits.iter().fold(0i32, |e, &d| e * 10 + i32::from(d - b'0'));
                exponent = if minus { -e } else { e };
                break;
            }
            _ => {}
        }
        rest = tail;
    }
    // No point (`1e16`): every digit is before it. Leading zeros were not kept, and each one
    // after the point moved it left.
    let decimal_point = point.unwrap_or(count as i32);
    while count > 0 && buf[count - 1] == b'0' {
        count -= 1;
    }
    (negative, count, decimal_point + exponent, buf)
}

#[cfg(test)]
mod tests {
    use proptest::prelude::*;
    use rand::{Rng, SeedableRng};

    use super::*;

    fn fast(v: f64) -> String {
        let mut out = Vec::new();
        push_f64(&mut out, v, &mut ryu::Buffer::new());
        String::from_utf8(out).unwrap()
    }

    #[test]
    fn edge_values_print_as_display_does() {
        let values = [
            0.0,
            -0.0,
            1.0,
            -1.0,
            0.1,
            0.5,
            1e-7,
            1.5e-7,
            1e15,
            1e16,
            1e21,
            1e22,
            1.25e23,
            123456.789,
            42.5754,
            f64::MAX,
            f64::MIN,
            f64::MIN_POSITIVE,
            f64::EPSILON,
            5e-324,
            -5e-324,
            2.2250738585072009e-308,
            9007199254740993.0,
            // Exact ties, where ryu alone would print ...301.2 and ...535.2.
            -820602622663301.25,
            2188818075414535.25,
            0.3,
            2.0 / 3.0,
            f64::INFINITY,
            f64::NEG_INFINITY,
            f64::NAN,
        ];
        for v in values {
            assert_eq!(fast(v), format!("{v}"), "{v:e}");
        }
    }

    #[test]
    fn a_million_numbers_of_every_magnitude_print_as_display_does() {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(11);
        for i in 0..1_000_000u32 {
            let v = match i % 4 {
                0 => f64::from_bits(rng.gen()),
                1 => rng.gen_range(-20.0..20.0),
                2 => rng.gen_range(-1.0..1.0) * 10f64.powi(rng.gen_range(-12..18)),
                // Numbers with few fractional bits, near and past 2^50, where ties live.
                _ => (rng.gen_range(-1e6..1e6f64)).round() / 4.0 * 2f64.powi(rng.gen_range(0..40)),
            };
            assert_eq!(fast(v), format!("{v}"), "{v:e} (bits {:#x})", v.to_bits());
        }
    }

    proptest! {
        #[test]
        fn any_f64_prints_as_display_does(bits in any::<u64>()) {
            let v = f64::from_bits(bits);
            prop_assert_eq!(fast(v), format!("{v}"));
        }
    }
}
