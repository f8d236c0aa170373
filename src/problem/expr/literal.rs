//! Decimal literals and whether the nearest f64 is the number itself. A literal that is not
//! exact (such as `0.1`) is enclosed by the two neighbouring floats in interval evaluation.

/// The nearest f64 to a decimal literal and whether it equals the literal exactly.
/// Returns `None` for text that is not a finite decimal number.
pub fn parse_literal(text: &str) -> Option<(f64, bool)> {
    let clean: String = text.chars().filter(|&c| c != '_').collect();
    let value: f64 = clean.parse().ok()?;
    if !value.is_finite() {
        return None;
    }
    Some((value, decimal_is_exact(&clean)))
}

/// True when the decimal number is a dyadic rational that f64 holds exactly. Conservative:
/// it may answer false for some exact values with very many digits, never true wrongly.
fn decimal_is_exact(text: &str) -> bool {
    let body = text.trim_start_matches(['+', '-']);
    let (mantissa, exponent) = match body.find(['e', 'E']) {
        Some(i) => match body[i + 1..].parse::<i32>() {
            Ok(e) => (&body[..i], e),
            Err(_) => return false,
        },
        None => (body, 0),
    };
    let (int_part, frac_part) = mantissa.split_once('.').unwrap_or((mantissa, ""));
    let digits: String = format!("{int_part}{frac_part}");
    let digits = digits.trim_start_matches('0');
    if digits.is_empty() {
        return true; // zero
    }
    if digits.len() > 36 {
        return false;
    }
    let Ok(mut d) = digits.parse::<u128>() else {
        return false;
    };
    // value = d * 10^e10
    let mut e10 = exponent - frac_part.len() as i32;
    while d % 10 == 0 && e10 < 0 {
        d /= 10;
        e10 += 1;
    }
    if e10 >= 0 {
        for _ in 0..e10 {
            d = match d.checked_mul(10) {
                Some(v) => v,
                None => return false,
            };
        }
        return d < (1u128 << 53);
    }
    // d / 10^k = (d / 5^k) / 2^k: exact iff 5^k divides d and the quotient fits 53 bits
    // (k is small enough here that 2^-k is a normal double).
    let k = (-e10) as u32;
    if k > 1000 {
        return false;
    }
    for _ in 0..k {
        if d % 5 != 0 {
            return false;
        }
        d /= 5;
    }
    d < (1u128 << 53)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn exact_and_inexact_decimals() {
        assert_eq!(parse_literal("0.5"), Some((0.5, true)));
        assert_eq!(parse_literal("0.25"), Some((0.25, true)));
        assert_eq!(parse_literal("1e3"), Some((1000.0, true)));
        assert_eq!(parse_literal("0.1"), Some((0.1, false)));
        assert_eq!(parse_literal("9.81"), Some((9.81, false)));
        assert_eq!(parse_literal("2.5e-1"), Some((0.25, true)));
        assert_eq!(
            parse_literal("0.10000000149011612"),
            Some((0.10000000149011612, false))
        );
        assert_eq!(parse_literal("1_000"), Some((1000.0, true)));
        assert_eq!(parse_literal("abc"), None);
        assert_eq!(parse_literal("inf"), None);
    }
}
