//! The expression language of problem files: parsing, the AST with symbolic derivatives, and
//! the compiled tape that the generic evaluator runs.

mod ast;
mod literal;
mod parse;
mod tape;

pub use ast::{Expr, Func};
pub use literal::{exact_literal, parse_literal};
pub use parse::{parse, parse_with, ParseError};
pub use tape::{Op, Registers, Tape};
