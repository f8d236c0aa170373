//! Progress on stderr. On a terminal, bars and spinners: every one joins one
//! `MultiProgress`, so that stages running at once (the nominal and the robust training,
//! a restart's verification beside the other mode's training) draw on lines of their own
//! instead of over each other. Elsewhere (a log file, a pipe, CI), where they would not show,
//! plain lines instead: a bar's stage says when it is done and how long it took, and a bar or
//! spinner still running says where it is every `REPORT_EVERY`, so that a long run's log
//! shows it moving.

use indicatif::{MultiProgress, ProgressBar, ProgressStyle};
use std::io::IsTerminal;
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::{Mutex, OnceLock};
use std::time::{Duration, Instant};

/// How often a running stage reports in plain lines.
pub const REPORT_EVERY: Duration = Duration::from_secs(30);

/// A bar or spinner on a terminal, or its plain lines elsewhere.
pub struct Progress {
    bar: ProgressBar,
    lines: Option<Lines>,
}

/// A bar of `len` steps; in plain lines, it reports when done.
pub fn bar(len: usize, label: &str) -> Progress {
    let template = "{prefix:>14} [{bar:40}] {pos}/{len} {elapsed_precise} eta {eta}";
    Progress::new(ProgressBar::new(len as u64), template, label, Steps::Of(len as u64))
}

/// A spinner with a message and the count of steps taken, `counted` naming them ("judged":
/// a search's boxes), for work of unknown length; in plain lines, it reports only while it
/// runs long.
pub fn spinner(label: &str, counted: &'static str) -> Progress {
    let template = format!("{{prefix:>14}} {{spinner}} {{msg}}, {{pos}} {counted} {{elapsed_precise}}");
    Progress::new(ProgressBar::new_spinner(), &template, label, Steps::Counted(counted))
}

/// What a stage's plain lines count: a bar's steps out of its length, or a spinner's steps.
#[derive(Clone, Copy)]
enum Steps {
    Of(u64),
    Counted(&'static str),
}

impl Progress {
    fn new(bar: ProgressBar, template: &str, label: &str, steps: Steps) -> Progress {
        if !std::io::stderr().is_terminal() {
            let lines = Lines {
                label: label.to_string(),
                steps,
                start: Instant::now(),
                next_report_ms: AtomicU64::new(REPORT_EVERY.as_millis() as u64),
                pos: AtomicU64::new(0),
                message: Mutex::new(String::new()),
            };
            return Progress { bar: ProgressBar::hidden(), lines: Some(lines) };
        }
        static BARS: OnceLock<MultiProgress> = OnceLock::new();
        let style = ProgressStyle::with_template(template).unwrap_or_else(|_| ProgressStyle::default_bar());
        bar.set_style(style.progress_chars("=> "));
        bar.set_prefix(label.to_string());
        Progress { bar: BARS.get_or_init(MultiProgress::new).add(bar), lines: None }
    }

    pub fn inc(&self, steps: u64) {
        self.bar.inc(steps);
        if let Some(lines) = &self.lines {
            lines.pos.fetch_add(steps, Ordering::Relaxed);
            lines.report_when_due();
        }
    }

    pub fn set_message(&self, message: String) {
        match &self.lines {
            Some(lines) => {
                *lines.message.lock().unwrap_or_else(|e| e.into_inner()) = message;
                lines.report_when_due();
            }
            None => self.bar.set_message(message),
        }
    }

    pub fn finish_and_clear(&self) {
        self.bar.finish_and_clear();
        if let Some(lines) = self.lines.as_ref().filter(|l| matches!(l.steps, Steps::Of(_))) {
            eprintln!("{}", lines.line(true));
        }
    }
}

/// The plain lines' state: shared by the threads that advance one stage.
struct Lines {
    label: String,
    steps: Steps,
    start: Instant,
    /// Milliseconds after `start` when the next report is due.
    next_report_ms: AtomicU64,
    pos: AtomicU64,
    message: Mutex<String>,
}

impl Lines {
    /// One report when it is due.
    fn report_when_due(&self) {
        if self.take_due_report() {
            eprintln!("{}", self.line(false));
        }
    }

    /// Whether a report is due, the next one then `REPORT_EVERY` from now: true for one
    /// caller only, whichever thread gets there first.
    fn take_due_report(&self) -> bool {
        let now = self.start.elapsed().as_millis() as u64;
        let due = self.next_report_ms.load(Ordering::Relaxed);
        let next = now + REPORT_EVERY.as_millis() as u64;
        now >= due && self.next_report_ms.compare_exchange(due, next, Ordering::Relaxed, Ordering::Relaxed).is_ok()
    }

    fn line(&self, done: bool) -> String {
        let message = self.message.lock().unwrap_or_else(|e| e.into_inner()).clone();
        let pos = self.pos.load(Ordering::Relaxed);
        line(&self.label, (pos, self.steps), &message, self.start.elapsed().as_secs_f64(), done)
    }
}

/// `label: done in 12.3 s (message)`, or while running `label: 40/100 (40 %), message, 30 s`
/// (counts only where a bar has more than one step), a spinner's `label: message, 40 judged,
/// 30 s`; the message only where there is one.
fn line(label: &str, (pos, steps): (u64, Steps), message: &str, seconds: f64, done: bool) -> String {
    if done {
        let detail = if message.is_empty() { String::new() } else { format!(" ({message})") };
        return format!("{label}: done in {seconds:.1} s{detail}");
    }
    let mut parts = Vec::new();
    if let Steps::Of(len @ 2..) = steps {
        parts.push(format!("{pos}/{len} ({:.0} %)", 100.0 * pos as f64 / len as f64));
    }
    if !message.is_empty() {
        parts.push(message.to_string());
    }
    if let Steps::Counted(counted) = steps {
        parts.push(format!("{pos} {counted}"));
    }
    parts.push(format!("{seconds:.0} s"));
    format!("{label}: {}", parts.join(", "))
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A report falls due once per `REPORT_EVERY`: the first call past the due time takes it,
    /// the calls after it wait for the next.
    #[test]
    fn a_running_stage_reports_once_per_period() {
        let lines = Lines {
            label: "train robust".into(),
            steps: Steps::Of(100),
            start: Instant::now(),
            next_report_ms: AtomicU64::new(0),
            pos: AtomicU64::new(40),
            message: Mutex::new("loss 1e-5".into()),
        };
        assert!(lines.take_due_report());
        assert!(!lines.take_due_report() && !lines.take_due_report());
        let next = lines.next_report_ms.load(Ordering::Relaxed);
        assert!(next >= REPORT_EVERY.as_millis() as u64, "{next}");
        assert!(lines.line(false).starts_with("train robust: 40/100 (40 %), loss 1e-5, "));
    }

    #[test]
    fn plain_lines_say_where_a_stage_is_and_when_it_is_done() {
        assert_eq!(line("value data", (5000, Steps::Of(5000)), "", 12.34, true), "value data: done in 12.3 s");
        assert_eq!(
            line("train robust", (300, Steps::Of(300)), "loss 2.5e-6", 3.0, true),
            "train robust: done in 3.0 s (loss 2.5e-6)"
        );
        assert_eq!(line("E_c2 robust", (0, Steps::Of(1)), "", 3.0, false), "E_c2 robust: 3 s");
        assert_eq!(
            line("train robust", (4200, Steps::Of(20100)), "loss 1.234e-5", 30.4, false),
            "train robust: 4200/20100 (21 %), loss 1.234e-5, 30 s"
        );
        assert_eq!(
            line("(dW)", (912, Steps::Counted("judged")), "depth 12: 30 open boxes", 61.0, false),
            "(dW): depth 12: 30 open boxes, 912 judged, 61 s"
        );
    }
}
