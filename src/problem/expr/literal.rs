//! Decimal literals and whether the nearest f64 is the number itself. A literal that is not
//! exact (such as `0.1`) is enclosed by the two neighbouring floats in interval evaluation.

/// The nearest f64 to a decimal literal and whether it equals the literal exactly.
/// Returns `None` for text that is not a finite decimal number.
pub fn parse_literal(text: &str) -> Option<(f64, bool)> {
    let clean: String = text.chars().filter(|&c| c != '_').collect();
    if clean.chars().any(|c| c.is_ascii_alphabetic() && c != 'e' && c != 'E') {
        return None;
    }
    let value: f64 = clean.parse().ok()?;
    if !value.is_finite() {
        return None;
    }
    let exact = match (canonical(&clean), canonical(&exact_digits(value))) {
        (Some(a), Some(b)) => a == b && (value == 0.0 || clean.starts_with('-') == (value < 0.0)),
        _ => false,
    };
    Some((value, exact))
}

/// Every f64 is a dyadic rational with a finite decimal expansion of at most 767
/// significant digits; Rust's exact formatting writes all of them.
fn exact_digits(v: f64) -> String {
    format!("{:.800e}", v.abs())
}

/// A decimal number as (significant digits without leading or trailing zeros, exponent of
/// the last digit); zero is ("", 0).
fn canonical(text: &str) -> Option<(String, i64)> {
    let body = text.trim_start_matches(['+', '-']);
    let (mantissa, exponent) = match body.find(['e', 'E']) {
        Some(i) => (&body[..i], body[i + 1..].parse::<i64>().ok()?),
        None => (body, 0),
    };
    let (int_part, frac_part) = mantissa.split_once('.').unwrap_or((mantissa, ""));
    if !(int_part.chars().chain(frac_part.chars()).all(|c| c.is_ascii_digit())) {
        return None;
    }
    let all = format!("{int_part}{frac_part}");
    let mut exp = exponent - frac_part.len() as i64;
    let trimmed_end = all.trim_end_matches('0');
    exp += (all.len() - trimmed_end.len()) as i64;
    let digits = trimmed_end.trim_start_matches('0');
    if digits.is_empty() {
        return Some((String::new(), 0));
    }
    Some((digits.to_string(), exp))
}

/// Text that parses back to exactly `v` and is recognised as exact by `parse_literal`:
/// the shortest round-trip form when that is the exact value, else all exact digits.
pub fn exact_literal(v: f64) -> String {
    let shortest = format!("{v:?}");
    if canonical(&shortest) == canonical(&exact_digits(v)) {
        return shortest;
    }
    let (digits, exp) = canonical(&exact_digits(v)).unwrap_or_default();
    let sign = if v < 0.0 { "-" } else { "" };
    format!("{sign}{}.{}e{}", &digits[..1], &digits[1..], exp + digits.len() as i64 - 1)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn exact_and_inexact_decimals() {
        assert_eq!(parse_literal("0.5"), Some((0.5, true)));
        assert_eq!(parse_literal("0.25"), Some((0.25, true)));
        assert_eq!(parse_literal("1e3"), Some((1000.0, true)));
        assert_eq!(parse_literal("-2.5e-1"), Some((-0.25, true)));
        assert_eq!(parse_literal("0.1"), Some((0.1, false)));
        assert_eq!(parse_literal("9.81"), Some((9.81, false)));
        assert_eq!(parse_literal("0.10000000149011612"), Some((0.10000000149011612, false)));
        assert_eq!(parse_literal("0.100000001490116119384765625"), Some((0.10000000149011612, true)));
        assert_eq!(parse_literal("1_000"), Some((1000.0, true)));
        assert_eq!(parse_literal("abc"), None);
        assert_eq!(parse_literal("inf"), None);
    }

    #[test]
    fn exact_literals_round_trip_as_exact() {
        for v in [0.1, -3.7026212215423584, 1e-300, 5e-324, 123456789.0, 0.0, -0.5, 2f64.powi(80)] {
            let text = exact_literal(v);
            assert_eq!(parse_literal(&text), Some((v, true)), "{v} -> {text}");
        }
        assert_eq!(exact_literal(0.5), "0.5");
    }
}
