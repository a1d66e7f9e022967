//! The live progress display (indicatif, on a terminal only) and the logs (tracing),
//! which print above the display without tearing it.

use std::io::{IsTerminal, Write};
use std::time::Duration;

use indicatif::{MultiProgress, ProgressBar, ProgressDrawTarget, ProgressStyle};

/// One island's line.
#[derive(Debug, Clone)]
pub struct IslandLine {
    /// Island id.
    pub id: u32,
    /// Algorithm name.
    pub algorithm: &'static str,
    /// Generations done.
    pub generation: u64,
    /// Best Mbit (feasible) or None.
    pub best_mbit: Option<f64>,
    /// Share of feasible members.
    pub feasible_fraction: f64,
    /// Migrants accepted / sent.
    pub migrants: (u64, u64),
    /// Status word.
    pub status: &'static str,
}

/// The display; inert when stderr is no terminal or `--quiet` was given.
#[derive(Debug, Clone)]
pub struct Display {
    multi: Option<MultiProgress>,
    header: Option<ProgressBar>,
    lines: Vec<ProgressBar>,
}

impl Display {
    /// A display on stderr if it is a terminal and not `quiet`.
    pub fn new(quiet: bool) -> Self {
        let multi = (!quiet && std::io::stderr().is_terminal())
            .then(|| MultiProgress::with_draw_target(ProgressDrawTarget::stderr_with_hz(10)));
        Self { multi, header: None, lines: Vec::new() }
    }

    /// Installs the tracing subscriber: INFO by default, WARN with `quiet`, `RUST_LOG`
    /// overriding; log lines are printed above the display.
    pub fn init_logging(&self, quiet: bool) {
        let filter = tracing_subscriber::EnvFilter::try_from_default_env()
            // zenoh's own info lines (its id, its addresses) say nothing a user acts on.
            .unwrap_or_else(|_| tracing_subscriber::EnvFilter::new(if quiet { "warn" } else { "info,zenoh=warn" }));
        let multi = self.multi.clone();
        let _ = tracing_subscriber::fmt()
            .with_env_filter(filter)
            .with_target(false)
            .with_ansi(multi.is_some())
            .with_writer(move || LogWriter { multi: multi.clone(), buf: Vec::new() })
            // The writer ignores a full or closed stderr; nothing may report that with
            // eprintln!, which would panic.
            .log_internal_errors(false)
            .try_init();
    }

    /// Creates the header and one line per island.
    pub fn start(&mut self, islands: usize) {
        let Some(multi) = &self.multi else { return };
        let style =
            ProgressStyle::with_template("{spinner} {msg}").unwrap_or_else(|_| ProgressStyle::default_spinner());
        let header = multi.add(ProgressBar::new_spinner().with_style(style.clone()));
        header.enable_steady_tick(Duration::from_millis(200));
        self.header = Some(header);
        let plain = ProgressStyle::with_template("  {msg}").unwrap_or_else(|_| ProgressStyle::default_spinner());
        self.lines = (0..islands).map(|_| multi.add(ProgressBar::new_spinner().with_style(plain.clone()))).collect();
    }

    /// Redraws the header and the island lines.
    pub fn update(&self, header: String, lines: &[IslandLine]) {
        let Some(h) = &self.header else { return };
        h.set_message(header);
        for (bar, l) in self.lines.iter().zip(lines) {
            let best = l.best_mbit.map_or("infeasible".to_string(), |m| format!("{m:.6} Mbit"));
            bar.set_message(format!(
                "island {:>2} {:<4} gen {:>6}  best {best:<16} feasible {:>5.1}%  migrants in {} out {}  {}",
                l.id,
                l.algorithm,
                l.generation,
                100.0 * l.feasible_fraction,
                l.migrants.0,
                l.migrants.1,
                l.status
            ));
        }
    }

    /// Stops the display, its last frame left on the terminal (each island's last line
    /// stays above the run's summary).
    pub fn finish(&self) {
        if let Some(h) = &self.header {
            h.finish();
        }
        for l in &self.lines {
            l.finish();
        }
    }
}

/// `text`'s lines wrapped at spaces to `width` visible columns (escape codes take none),
/// the continuations indented by four: a terminal would break them mid-word. A word
/// longer than a line stays whole.
fn wrap(text: &str, width: usize) -> String {
    const INDENT: &str = "    ";
    let mut out = String::with_capacity(text.len() + 16);
    for (k, line) in text.split('\n').enumerate() {
        if k > 0 {
            out.push('\n');
        }
        let mut used = 0;
        for (j, word) in line.split(' ').enumerate() {
            let w = console::measure_text_width(word);
            if j > 0 {
                if used > INDENT.len() && used + 1 + w > width {
                    out.push('\n');
                    out.push_str(INDENT);
                    used = INDENT.len();
                } else {
                    out.push(' ');
                    used += 1;
                }
            }
            out.push_str(word);
            used += w;
        }
    }
    out
}

/// A log line's writer: collects the line, then prints it above the display.
struct LogWriter {
    multi: Option<MultiProgress>,
    buf: Vec<u8>,
}

impl Write for LogWriter {
    fn write(&mut self, data: &[u8]) -> std::io::Result<usize> {
        self.buf.extend_from_slice(data);
        Ok(data.len())
    }

    fn flush(&mut self) -> std::io::Result<()> {
        Ok(())
    }
}

impl Drop for LogWriter {
    fn drop(&mut self) {
        let mut buf = std::mem::take(&mut self.buf);
        // On a terminal (the display's), lines wrap at its width between words.
        if self.multi.is_some()
            && let Some((_, cols)) = console::Term::stderr().size_checked()
            && let Ok(text) = std::str::from_utf8(&buf)
        {
            buf = wrap(text, usize::from(cols).max(40)).into_bytes();
        }
        let print = || {
            let _ = std::io::stderr().write_all(&buf);
        };
        match &self.multi {
            Some(m) => m.suspend(print),
            None => print(),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::wrap;

    #[test]
    fn log_lines_wrap_between_words_and_escape_codes_take_no_width() {
        let line = "INFO run finished mbit=73.060016 feasible=true \x1b[2mstop=\x1b[0m\"stagnation\" generations=230\n";
        let wrapped = wrap(line, 30);
        let lines: Vec<&str> = wrapped.lines().collect();
        assert!(lines.len() >= 3, "{wrapped:?}");
        for l in &lines {
            assert!(console::measure_text_width(l) <= 30, "{l:?} in {wrapped:?}");
        }
        assert!(lines[1..].iter().all(|l| l.starts_with("    ")), "{wrapped:?}");
        // Nothing lost or reordered: the words are the line's.
        let words = |s: &str| s.split_whitespace().map(str::to_string).collect::<Vec<_>>();
        assert_eq!(words(&wrapped), words(line));
        assert!(wrapped.ends_with('\n'));
        // A short line, and a word wider than the line, stay as they are.
        assert_eq!(wrap("short\n", 30), "short\n");
        let long = "x".repeat(50);
        assert_eq!(wrap(&long, 30), long);
    }
}
