//! A recursive-descent parser: `+ -` < `* /` < unary minus < `^` (right-associative, so
//! `-x^2 = -(x^2)` and `2^-1` works), numbers, names, calls and parentheses.

use super::ast::{Expr, Func};
use super::literal::parse_literal;
use std::fmt;

#[derive(Debug, Clone, PartialEq)]
pub struct ParseError {
    /// Byte offset in the expression text.
    pub pos: usize,
    pub message: String,
}

impl fmt::Display for ParseError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{} (at character {})", self.message, self.pos + 1)
    }
}

#[derive(Debug, Clone, PartialEq)]
enum Tok {
    Num(f64, bool),
    Name(String),
    Op(char),
    End,
}

/// A caller-defined function: `None` if the name is not one, else the call's expression or
/// why the arguments do not fit.
pub type FunctionHook<'a> = &'a dyn Fn(&str, Vec<Expr>) -> Option<Result<Expr, String>>;

struct Parser<'a> {
    toks: Vec<(Tok, usize)>,
    at: usize,
    resolve: &'a dyn Fn(&str) -> Option<Expr>,
    functions: FunctionHook<'a>,
}

/// Parse `text`; `resolve` maps each name (variables, constants) to its expression.
pub fn parse(text: &str, resolve: &dyn Fn(&str) -> Option<Expr>) -> Result<Expr, ParseError> {
    parse_with(text, resolve, &|_, _| None)
}

/// `parse` with extra functions (certificates name the network `V(…)`).
pub fn parse_with(
    text: &str,
    resolve: &dyn Fn(&str) -> Option<Expr>,
    functions: FunctionHook,
) -> Result<Expr, ParseError> {
    let toks = lex(text)?;
    let mut p = Parser { toks, at: 0, resolve, functions };
    let e = p.sum()?;
    match p.peek() {
        Tok::End => Ok(e),
        t => Err(p.error(format!("unexpected {}", describe(t)))),
    }
}

fn describe(t: &Tok) -> String {
    match t {
        Tok::Num(v, _) => format!("number {v}"),
        Tok::Name(n) => format!("name `{n}`"),
        Tok::Op(c) => format!("`{c}`"),
        Tok::End => "end of expression".into(),
    }
}

fn lex(text: &str) -> Result<Vec<(Tok, usize)>, ParseError> {
    let bytes = text.as_bytes();
    let mut toks = Vec::new();
    let mut i = 0;
    while i < bytes.len() {
        let c = bytes[i] as char;
        if c.is_ascii_whitespace() {
            i += 1;
        } else if c.is_ascii_digit() || (c == '.' && i + 1 < bytes.len() && bytes[i + 1].is_ascii_digit()) {
            let start = i;
            while i < bytes.len() && (bytes[i].is_ascii_digit() || bytes[i] == b'.' || bytes[i] == b'_') {
                i += 1;
            }
            if i < bytes.len() && (bytes[i] == b'e' || bytes[i] == b'E') {
                let mut j = i + 1;
                if j < bytes.len() && (bytes[j] == b'+' || bytes[j] == b'-') {
                    j += 1;
                }
                if j < bytes.len() && bytes[j].is_ascii_digit() {
                    i = j;
                    while i < bytes.len() && bytes[i].is_ascii_digit() {
                        i += 1;
                    }
                }
            }
            let lit = &text[start..i];
            let (v, exact) = parse_literal(lit)
                .ok_or_else(|| ParseError { pos: start, message: format!("malformed number `{lit}`") })?;
            toks.push((Tok::Num(v, exact), start));
        } else if c.is_ascii_alphabetic() || c == '_' {
            let start = i;
            while i < bytes.len() && (bytes[i].is_ascii_alphanumeric() || bytes[i] == b'_') {
                i += 1;
            }
            toks.push((Tok::Name(text[start..i].to_string()), start));
        } else if "+-*/^(),".contains(c) {
            toks.push((Tok::Op(c), i));
            i += 1;
        } else {
            let ch = text[i..].chars().next().unwrap_or('?');
            return Err(ParseError { pos: i, message: format!("unexpected character `{ch}`") });
        }
    }
    toks.push((Tok::End, text.len()));
    Ok(toks)
}

impl Parser<'_> {
    fn peek(&self) -> &Tok {
        &self.toks[self.at].0
    }

    fn pos(&self) -> usize {
        self.toks[self.at].1
    }

    fn bump(&mut self) -> Tok {
        let t = self.toks[self.at].0.clone();
        if self.at + 1 < self.toks.len() {
            self.at += 1;
        }
        t
    }

    fn error(&self, message: String) -> ParseError {
        ParseError { pos: self.pos(), message }
    }

    fn eat(&mut self, c: char) -> bool {
        if *self.peek() == Tok::Op(c) {
            self.bump();
            true
        } else {
            false
        }
    }

    fn expect(&mut self, c: char) -> Result<(), ParseError> {
        if self.eat(c) {
            Ok(())
        } else {
            Err(self.error(format!("expected `{c}`, found {}", describe(self.peek()))))
        }
    }

    fn sum(&mut self) -> Result<Expr, ParseError> {
        let mut e = self.product()?;
        loop {
            if self.eat('+') {
                e = Expr::add(e, self.product()?);
            } else if self.eat('-') {
                e = Expr::sub(e, self.product()?);
            } else {
                return Ok(e);
            }
        }
    }

    fn product(&mut self) -> Result<Expr, ParseError> {
        let mut e = self.unary()?;
        loop {
            if self.eat('*') {
                e = Expr::mul(e, self.unary()?);
            } else if self.eat('/') {
                e = Expr::div(e, self.unary()?);
            } else {
                return Ok(e);
            }
        }
    }

    fn unary(&mut self) -> Result<Expr, ParseError> {
        if self.eat('-') {
            return Ok(Expr::neg(self.unary()?));
        }
        if self.eat('+') {
            return self.unary();
        }
        self.power()
    }

    fn power(&mut self) -> Result<Expr, ParseError> {
        let base = self.primary()?;
        if self.eat('^') {
            let exponent = self.unary()?;
            return Ok(Expr::pow(base, exponent));
        }
        Ok(base)
    }

    fn primary(&mut self) -> Result<Expr, ParseError> {
        let pos = self.pos();
        match self.bump() {
            Tok::Num(value, exact) => Ok(Expr::Const { value, exact }),
            Tok::Op('(') => {
                let e = self.sum()?;
                self.expect(')')?;
                Ok(e)
            }
            Tok::Name(name) => {
                if *self.peek() == Tok::Op('(') {
                    self.bump();
                    let args = self.arguments()?;
                    let result = match (self.functions)(&name, args.clone()) {
                        Some(r) => r,
                        None => call(&name, args),
                    };
                    return result.map_err(|message| ParseError { pos, message });
                }
                if let Some(e) = builtin_constant(&name) {
                    return Ok(e);
                }
                (self.resolve)(&name).ok_or_else(|| ParseError { pos, message: format!("undeclared name `{name}`") })
            }
            t => Err(ParseError { pos, message: format!("expected a value, found {}", describe(&t)) }),
        }
    }

    fn arguments(&mut self) -> Result<Vec<Expr>, ParseError> {
        let mut args = Vec::new();
        if self.eat(')') {
            return Ok(args);
        }
        loop {
            args.push(self.sum()?);
            if self.eat(')') {
                return Ok(args);
            }
            self.expect(',')?;
        }
    }
}

fn builtin_constant(name: &str) -> Option<Expr> {
    match name {
        "pi" => Some(Expr::Const { value: std::f64::consts::PI, exact: false }),
        "e" => Some(Expr::Const { value: std::f64::consts::E, exact: false }),
        _ => None,
    }
}

fn call(name: &str, args: Vec<Expr>) -> Result<Expr, String> {
    let unary = |f: Func, args: Vec<Expr>| -> Result<Expr, String> {
        match <[Expr; 1]>::try_from(args) {
            Ok([a]) => Ok(Expr::call(f, a)),
            Err(v) => Err(format!("`{name}` takes 1 argument, {} given", v.len())),
        }
    };
    let fold = |args: Vec<Expr>, k: fn(Expr, Expr) -> Expr| -> Result<Expr, String> {
        if args.len() < 2 {
            return Err(format!("`{name}` takes at least 2 arguments, {} given", args.len()));
        }
        let mut it = args.into_iter();
        let first = it.next().unwrap_or_else(Expr::zero);
        Ok(it.fold(first, k))
    };
    match name {
        "sin" => unary(Func::Sin, args),
        "cos" => unary(Func::Cos, args),
        "tan" => unary(Func::Tan, args),
        "exp" => unary(Func::Exp, args),
        "log" | "ln" => unary(Func::Ln, args),
        "sqrt" => unary(Func::Sqrt, args),
        "tanh" => unary(Func::Tanh, args),
        "abs" => unary(Func::Abs, args),
        "sign" => unary(Func::Sign, args),
        "step" => unary(Func::Step, args),
        "min" => fold(args, Expr::min),
        "max" => fold(args, Expr::max),
        "norm2" => {
            if args.is_empty() {
                return Err("`norm2` takes at least 1 argument, 0 given".into());
            }
            let squares = args.into_iter().map(|a| Expr::pow(a, Expr::num(2.0)));
            Ok(squares.reduce(Expr::add).unwrap_or_else(Expr::zero))
        }
        _ => Err(format!("unknown function `{name}` (known: sin cos tan exp log sqrt tanh abs min max norm2)")),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn vars(name: &str) -> Option<Expr> {
        match name {
            "x" => Some(Expr::Var(0)),
            "y" => Some(Expr::Var(1)),
            _ => None,
        }
    }

    fn eval(text: &str, x: f64, y: f64) -> f64 {
        parse(text, &vars).unwrap().eval(&[x, y])
    }

    #[test]
    fn precedence_and_associativity() {
        assert_eq!(eval("1 + 2*3", 0.0, 0.0), 7.0);
        assert_eq!(eval("-x^2", 3.0, 0.0), -9.0);
        assert_eq!(eval("2^3^2", 0.0, 0.0), 512.0);
        assert_eq!(eval("2^-1", 0.0, 0.0), 0.5);
        assert_eq!(eval("(x - y)/2", 5.0, 1.0), 2.0);
        assert_eq!(eval("x - y - 1", 5.0, 1.0), 3.0);
        assert_eq!(eval("8/4/2", 0.0, 0.0), 1.0);
        assert_eq!(eval("x^0.5", 4.0, 0.0), 2.0);
        assert_eq!(eval("max(x, y, 3)", 1.0, 2.0), 3.0);
        assert_eq!(eval("norm2(x, y)", 3.0, 4.0), 25.0);
        assert_eq!(eval("1e-3 * 1E3", 0.0, 0.0), 1.0);
        assert!((eval("sin(pi/2) + cos(0) + log(e)", 0.0, 0.0) - 3.0).abs() < 1e-15);
    }

    #[test]
    fn printed_expressions_parse_back_to_themselves() {
        let names = |v: usize| ["x", "y"][v].to_string();
        for text in [
            "-x^2 + (x - y) - (x + y)",
            "(-x)^2/(x*y)",
            "x/(y/2)",
            "2^-1*sin(x + 0.1)",
            "min(x, max(y, -3))",
            "x - -y",
            "x^y^2",
            "abs(x)*sign(y) + step(x)",
        ] {
            let e = parse(text, &vars).unwrap();
            let printed = e.to_text(&names);
            let back = parse(&printed, &vars).unwrap();
            assert_eq!(back, e, "{text} -> {printed}");
        }
    }

    #[test]
    fn errors_name_the_position() {
        let e = parse("x + zz", &vars).unwrap_err();
        assert_eq!(e.pos, 4);
        assert!(e.message.contains("undeclared name `zz`"));
        let e = parse("sin(x, y)", &vars).unwrap_err();
        assert!(e.message.contains("takes 1 argument, 2 given"), "{}", e.message);
        assert!(parse("x +", &vars).is_err());
        assert!(parse("(x", &vars).is_err());
        assert!(parse("x $ y", &vars).unwrap_err().message.contains("unexpected character"));
        assert!(parse("foo(x)", &vars).unwrap_err().message.contains("unknown function"));
    }
}
