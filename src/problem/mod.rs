//! What the user states: the problem file and the typed `Problem` built from it.
pub mod expr;
