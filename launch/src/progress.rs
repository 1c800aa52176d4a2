//! Progress of `arm launch`, `arm compare` and `arm bench`: an `indicatif` bar on a terminal,
//! plain lines (or nothing) when the output is not one — tests, CI and pipes see the lines
//! they always saw.
//!
//! While a bar is shown, lines that other threads print (the children's logs the supervisor
//! streams) go through [`echo`], which prints them above the bar instead of through it.

use indicatif::{ProgressBar, ProgressDrawTarget, ProgressStyle};
use std::io::IsTerminal;
use std::sync::Mutex;

/// The bar being drawn, if any (for [`echo`]).
static ACTIVE: Mutex<Option<ProgressBar>> = Mutex::new(None);

/// True if stderr, where progress goes, is a terminal.
pub fn stderr_is_terminal() -> bool {
    std::io::stderr().is_terminal()
}

/// Prints a line to stderr, above the progress bar if one is drawn.
pub fn echo(line: &str) {
    let active = ACTIVE.lock().ok().and_then(|a| a.clone());
    match active {
        Some(bar) => bar.println(line),
        None => eprintln!("{line}"),
    }
}

/// Prints a child's log line as `name | line` (the name right-aligned in 10 columns, in a
/// colour of its own when stderr is a terminal), above the progress bar if one is drawn.
pub fn echo_named(name: &str, line: &str) {
    if stderr_is_terminal() {
        // Bold cyan, green, yellow, magenta, blue, red: the same name, the same colour.
        const COLOURS: [u8; 6] = [36, 32, 33, 35, 34, 31];
        let c = COLOURS[name.bytes().map(usize::from).sum::<usize>() % COLOURS.len()];
        echo(&format!("\x1b[1;{c}m{name:>10}\x1b[0m | {line}"));
    } else {
        echo(&format!("{name:>10} | {line}"));
    }
}

/// One command's progress: `total` steps, a bar on a terminal, plain lines otherwise.
pub struct Progress {
    bar: Option<ProgressBar>,
    prefix: &'static str,
    plain: bool,
}

impl Progress {
    /// A bar of `total` steps labelled `prefix` when `bar` (a terminal); otherwise
    /// [`Self::step`] prints `prefix: line` when `plain_lines`, and nothing else is printed.
    /// While another bar is drawn (`arm compare --verbose` around each run's `arm launch`)
    /// no second one is: the outer bar stays, the inner progress is silent.
    pub fn new(prefix: &'static str, total: u64, bar: bool, plain_lines: bool) -> Self {
        let outer = ACTIVE.lock().map(|a| a.is_some()).unwrap_or(false);
        if bar && outer {
            return Progress {
                bar: None,
                prefix,
                plain: false,
            };
        }
        let bar = bar.then(|| {
            let b = ProgressBar::with_draw_target(Some(total), ProgressDrawTarget::stderr());
            let style = ProgressStyle::with_template(
                "{prefix:>12.cyan.bold} [{elapsed_precise}] [{bar:30.green/blue}] {pos:>4}/{len:4} {wide_msg}",
            )
            .unwrap_or_else(|_| ProgressStyle::default_bar())
            .progress_chars("=> ");
            b.set_style(style);
            b.set_prefix(prefix);
            b.enable_steady_tick(std::time::Duration::from_millis(200));
            if let Ok(mut a) = ACTIVE.lock() {
                *a = Some(b.clone());
            }
            b
        });
        Progress {
            bar,
            prefix,
            plain: plain_lines,
        }
    }

    /// True if a bar is drawn.
    pub fn is_bar(&self) -> bool {
        self.bar.is_some()
    }

    /// The next step begins: the bar advances by one and shows `line`; without a bar,
    /// `prefix: line` is printed (if plain lines were asked for).
    pub fn step(&self, line: &str) {
        match &self.bar {
            Some(b) => {
                if b.position() > 0 || !b.message().is_empty() {
                    b.inc(1);
                }
                b.set_message(line.to_string());
            }
            None if self.plain => eprintln!("{}: {line}", self.prefix),
            None => {}
        }
    }

    /// Sets the bar to `pos` of its steps with `message` (nothing without a bar).
    pub fn set(&self, pos: u64, message: String) {
        if let Some(b) = &self.bar {
            b.set_position(pos);
            b.set_message(message);
        }
    }

    /// Removes the bar (the lines printed above it stay).
    pub fn finish(&self) {
        if let Some(b) = &self.bar {
            b.finish_and_clear();
            if let Ok(mut a) = ACTIVE.lock() {
                *a = None;
            }
        }
    }
}

impl Drop for Progress {
    fn drop(&mut self) {
        self.finish();
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn without_a_terminal_no_bar_is_drawn_and_steps_are_plain_lines() {
        let p = Progress::new("arm test", 3, false, true);
        assert!(!p.is_bar());
        p.step("one");
        p.set(2, "two".into());
        p.finish();
        echo("a line with no bar");
    }

    #[test]
    fn a_bar_counts_its_steps_from_the_first_and_an_inner_one_is_not_drawn() {
        let p = Progress::new("arm test", 3, true, false);
        assert!(p.is_bar());
        p.step("one");
        p.step("two");
        assert_eq!(p.bar.as_ref().unwrap().position(), 1);
        let inner = Progress::new("arm inner", 10, true, true);
        assert!(!inner.is_bar());
        inner.finish();
        assert!(
            ACTIVE.lock().unwrap().is_some(),
            "the outer bar is still the one"
        );
        p.finish();
        assert!(ACTIVE.lock().unwrap().is_none());
    }
}
