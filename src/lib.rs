//! zubov: certified safe robust regions of attraction for discrete-time uncertain systems.

// `!(a < b)` is written on purpose throughout: it is true when a value is NaN, and a NaN
// must fail every check rather than pass it.
#![allow(clippy::neg_cmp_op_on_partial_ord)]
pub mod embed;
pub mod levels;
pub mod lyapunov;
pub mod nn;
pub mod num;
pub mod pipeline;
pub mod problem;
pub mod progress;
pub mod report;
pub mod sim;
pub mod system;
pub mod verify;
