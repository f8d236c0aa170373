//! Progress on stderr, hidden when stderr is not a terminal. Every bar and spinner joins one
//! `MultiProgress`, so that stages running at once (the nominal and the robust training,
//! a restart's verification beside the other mode's training) draw on lines of their own
//! instead of over each other.

use indicatif::{MultiProgress, ProgressBar, ProgressStyle};
use std::sync::OnceLock;

fn shown(bar: ProgressBar, template: &str, label: &str) -> ProgressBar {
    static BARS: OnceLock<MultiProgress> = OnceLock::new();
    let style = ProgressStyle::with_template(template).unwrap_or_else(|_| ProgressStyle::default_bar());
    bar.set_style(style.progress_chars("=> "));
    bar.set_prefix(label.to_string());
    BARS.get_or_init(MultiProgress::new).add(bar)
}

/// A bar of `len` steps.
pub fn bar(len: usize, label: &str) -> ProgressBar {
    shown(ProgressBar::new(len as u64), "{prefix:>14} [{bar:40}] {pos}/{len} {elapsed_precise} eta {eta}", label)
}

/// A spinner with a message, for work of unknown length.
pub fn spinner(label: &str) -> ProgressBar {
    shown(ProgressBar::new_spinner(), "{prefix:>14} {spinner} {msg} {elapsed_precise}", label)
}
