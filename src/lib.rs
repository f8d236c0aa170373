//! zubov: certified safe robust regions of attraction for discrete-time uncertain systems.
pub mod num;
pub mod problem;
pub mod lyapunov;
pub mod sim;
