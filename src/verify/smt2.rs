//! Export a certificate's conditions as SMT-LIB2 queries in the dialect dReal reads: each
//! asserts the domain, the premise and the negated conclusion, so `unsat` means the
//! condition holds.

use super::certificate::Certificate;
use super::{Atom, ConditionSpec};
use crate::problem::expr::{parse_with, Expr, Func};

/// One query per condition: (condition name, SMT-LIB2 text).
pub fn export(cert: &Certificate) -> Result<Vec<(String, String)>, String> {
    cert.conditions().map(|c| Ok((c.condition.name.clone(), query(&c.condition, cert)?))).collect()
}

fn query(spec: &ConditionSpec, cert: &Certificate) -> Result<String, String> {
    let functions = cert.functions()?;
    let resolve = |name: &str| spec.variables.iter().position(|v| v == name).map(Expr::Var);
    // V is expanded into plain terms (tanh, +, *), which dReal reads directly.
    let network_hook = |name: &str, args: Vec<Expr>| functions.call(name, args);
    let var = |v: usize| spec.variables[v].clone();
    let mut out = String::new();
    out.push_str(&format!(
        "; zubov condition `{}` of problem `{}`: unsat means it holds\n",
        spec.name, cert.problem.name
    ));
    out.push_str("(set-logic QF_NRA)\n");
    for (v, [lo, hi]) in spec.variables.iter().zip(&spec.domain) {
        out.push_str(&format!(
            "(declare-fun {v} () Real)\n(assert (<= {} {v}))\n(assert (<= {v} {}))\n",
            num(*lo),
            num(*hi)
        ));
    }
    let term = |a: &Atom| -> Result<String, String> {
        let e = parse_with(&a.expr, &resolve, &network_hook).map_err(|e| e.to_string())?;
        Ok(smt(&e, &var))
    };
    for a in &spec.premise {
        out.push_str(&format!("(assert {})\n", bounds(a, &term(a)?)));
    }
    let conclusion = |a: &Atom| -> Result<String, String> {
        let own = bounds(a, &term(a)?);
        Ok(match a.or.as_deref() {
            Some(alt) => format!("(or {own} {})", bounds(alt, &term(alt)?)),
            None => own,
        })
    };
    let conclusions = spec.conclusion.iter().map(conclusion).collect::<Result<Vec<_>, String>>()?;
    out.push_str(&format!("(assert (not (and {})))\n(check-sat)\n(exit)\n", conclusions.join(" ")));
    Ok(out)
}

fn bounds(a: &Atom, t: &str) -> String {
    let op = if a.strict { "<" } else { "<=" };
    let mut parts = Vec::new();
    if let Some(lo) = a.lo {
        parts.push(format!("({op} {} {t})", num(lo)));
    }
    if let Some(hi) = a.hi {
        parts.push(format!("({op} {t} {})", num(hi)));
    }
    match parts.len() {
        0 => "true".into(),
        1 => parts.remove(0),
        _ => format!("(and {})", parts.join(" ")),
    }
}

/// An f64 as an exact SMT-LIB decimal.
fn num(v: f64) -> String {
    let text = crate::problem::expr::exact_literal(v.abs());
    let plain = decimal_without_exponent(&text);
    if v < 0.0 {
        format!("(- {plain})")
    } else {
        plain
    }
}

/// SMT-LIB decimals have no exponent: expand `d.ddde±k`.
fn decimal_without_exponent(text: &str) -> String {
    let (mantissa, exp) = match text.split_once(['e', 'E']) {
        Some((m, e)) => (m, e.parse::<i64>().unwrap_or(0)),
        None => (text, 0),
    };
    let (int_part, frac_part) = mantissa.split_once('.').unwrap_or((mantissa, ""));
    let digits = format!("{int_part}{frac_part}");
    let point = int_part.len() as i64 + exp;
    let (int, frac) = if point <= 0 {
        ("0".to_string(), format!("{}{digits}", "0".repeat((-point) as usize)))
    } else if point as usize >= digits.len() {
        (format!("{digits}{}", "0".repeat(point as usize - digits.len())), String::new())
    } else {
        (digits[..point as usize].to_string(), digits[point as usize..].to_string())
    };
    let int = int.trim_start_matches('0');
    let int = if int.is_empty() { "0" } else { int };
    let frac = frac.trim_end_matches('0');
    format!("{int}.{}", if frac.is_empty() { "0" } else { frac })
}

fn smt(e: &Expr, var: &dyn Fn(usize) -> String) -> String {
    let s = |a: &Expr| smt(a, var);
    match e {
        Expr::Const { value, .. } => num(*value),
        Expr::Var(v) => var(*v),
        Expr::Neg(a) => format!("(- {})", s(a)),
        Expr::Add(a, b) => format!("(+ {} {})", s(a), s(b)),
        Expr::Sub(a, b) => format!("(- {} {})", s(a), s(b)),
        Expr::Mul(a, b) => format!("(* {} {})", s(a), s(b)),
        Expr::Div(a, b) => format!("(/ {} {})", s(a), s(b)),
        Expr::Pow(a, b) => format!("(^ {} {})", s(a), s(b)),
        Expr::Min(a, b) => format!("(min {} {})", s(a), s(b)),
        Expr::Max(a, b) => format!("(max {} {})", s(a), s(b)),
        Expr::Call(f, a) => {
            let name = match f {
                Func::Ln => "log",
                Func::Sign | Func::Step => "sign", // never produced by problem texts
                other => other.name(),
            };
            format!("({name} {})", s(a))
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn decimals_are_expanded_exactly() {
        assert_eq!(num(0.5), "0.5");
        assert_eq!(num(-2.0), "(- 2.0)");
        assert_eq!(num(1e-3), "0.001000000000000000020816681711721685132943093776702880859375");
        assert_eq!(num(1e20), "100000000000000000000.0");
        assert_eq!(num(0.0), "0.0");
    }
}
