//! Progress on stderr. On a terminal, bars and spinners: every one joins one
//! `MultiProgress`, so that stages running at once (the nominal and the robust training,
//! a restart's verification beside the other mode's training) draw on lines of their own
//! instead of over each other, and redraws itself while its stage has nothing to count.
//! Elsewhere (a log file, a pipe, CI), where they would not show, plain lines instead: a
//! bar's stage says where it is `FIRST_REPORT` after it starts (whether or not a step is
//! done), then every `REPORT_EVERY`, with an estimate of the time left, and when it is done
//! how long it took; a spinner still running says where it is every `REPORT_EVERY`, so that
//! a long run's log shows it moving.

use indicatif::{MultiProgress, ProgressBar, ProgressStyle};
use std::io::IsTerminal;
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::sync::{Arc, Mutex, OnceLock};
use std::time::{Duration, Instant};

/// How often a running stage reports in plain lines.
pub const REPORT_EVERY: Duration = Duration::from_secs(30);

/// When a stage (a bar) first reports in plain lines.
pub const FIRST_REPORT: Duration = Duration::from_secs(2);

/// A bar or spinner on a terminal, or its plain lines elsewhere.
pub struct Progress {
    bar: ProgressBar,
    lines: Option<Arc<Lines>>,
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
            let lines = Arc::new(Lines::new(label, steps, Instant::now()));
            if matches!(steps, Steps::Of(_)) {
                report_while_running(&lines);
            }
            return Progress { bar: ProgressBar::hidden(), lines: Some(lines) };
        }
        static BARS: OnceLock<MultiProgress> = OnceLock::new();
        let style = ProgressStyle::with_template(template).unwrap_or_else(|_| ProgressStyle::default_bar());
        bar.set_style(style.progress_chars("=> "));
        bar.set_prefix(label.to_string());
        let bar = BARS.get_or_init(MultiProgress::new).add(bar);
        bar.enable_steady_tick(Duration::from_millis(500));
        Progress { bar, lines: None }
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
        if let Some(lines) = &self.lines {
            if !lines.done.swap(true, Ordering::Relaxed) && matches!(lines.steps, Steps::Of(_)) {
                eprintln!("{}", lines.line(true));
            }
        }
    }
}

impl Drop for Progress {
    /// A stage dropped without finishing (an error) stops reporting, silently.
    fn drop(&mut self) {
        if let Some(lines) = &self.lines {
            lines.done.store(true, Ordering::Relaxed);
        }
    }
}

/// A thread that reports a stage's plain line when due while it runs, even where no step
/// completes (a stage whose first step is long, or that prepares before its first step).
fn report_while_running(lines: &Arc<Lines>) {
    let lines = Arc::clone(lines);
    let spawned = std::thread::Builder::new().name("progress".into()).spawn(move || {
        while !lines.done.load(Ordering::Relaxed) {
            std::thread::sleep(Duration::from_millis(100));
            if !lines.done.load(Ordering::Relaxed) {
                lines.report_when_due();
            }
        }
    });
    // Without a thread the stage still reports at its steps.
    drop(spawned);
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
    /// Set when the stage is done (or dropped): no more reports.
    done: AtomicBool,
}

impl Lines {
    /// A stage's plain lines from `start`: a bar's first report is due `FIRST_REPORT` after
    /// it, a spinner's `REPORT_EVERY`.
    fn new(label: &str, steps: Steps, start: Instant) -> Lines {
        let first = if matches!(steps, Steps::Of(_)) { FIRST_REPORT } else { REPORT_EVERY };
        Lines {
            label: label.to_string(),
            steps,
            start,
            next_report_ms: AtomicU64::new(first.as_millis() as u64),
            pos: AtomicU64::new(0),
            message: Mutex::new(String::new()),
            done: AtomicBool::new(false),
        }
    }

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

/// `label: done in 12.3 s (message)`, or while running
/// `label: 40/100 (40 %), message, 30 s, about 45 s left` (counts and the estimate only where
/// a bar has more than one step, the estimate once a step is done), a spinner's
/// `label: message, 40 judged, 30 s`; the message only where there is one.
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
    if let Steps::Of(len @ 2..) = steps {
        if pos > 0 && pos < len {
            let left = seconds * (len - pos) as f64 / pos as f64;
            parts.push(format!("about {left:.0} s left"));
        }
    }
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
            done: AtomicBool::new(false),
        };
        assert!(lines.take_due_report());
        assert!(!lines.take_due_report() && !lines.take_due_report());
        let next = lines.next_report_ms.load(Ordering::Relaxed);
        assert!(next >= REPORT_EVERY.as_millis() as u64, "{next}");
        assert!(lines.line(false).starts_with("train robust: 40/100 (40 %), loss 1e-5, "));
    }

    /// A stage's first plain line is due 2 s after it starts, whether or not a step is done;
    /// a spinner's (a search's) only after `REPORT_EVERY`.
    #[test]
    fn a_stage_reports_two_seconds_after_it_starts() {
        let started = |ago: u64| Instant::now().checked_sub(Duration::from_millis(ago)).expect("a past instant");
        assert!(!Lines::new("value data", Steps::Of(5000), started(0)).take_due_report());
        assert!(Lines::new("value data", Steps::Of(5000), started(2100)).take_due_report());
        assert!(!Lines::new("(dW)", Steps::Counted("judged"), started(2100)).take_due_report());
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
            "train robust: 4200/20100 (21 %), loss 1.234e-5, 30 s, about 115 s left"
        );
        assert_eq!(line("value data", (0, Steps::Of(5000)), "", 2.1, false), "value data: 0/5000 (0 %), 2 s");
        assert_eq!(
            line("(dW)", (912, Steps::Counted("judged")), "depth 12: 30 open boxes", 61.0, false),
            "(dW): depth 12: 30 open boxes, 912 judged, 61 s"
        );
    }
}
