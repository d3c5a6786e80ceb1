//! Progress bars for long work: on a terminal only, never in a pipe or a log.

use indicatif::{ProgressBar, ProgressDrawTarget, ProgressStyle};
use std::io::IsTerminal;

/// Inputs smaller than this finish too fast for a bar to help.
const WORTH_A_BAR: u64 = 16 << 20;

/// A bar over `len` bytes of input, drawn on standard error when it is a
/// terminal and the input is large; otherwise hidden (and free).
pub fn bytes(len: u64, message: String) -> ProgressBar {
    if len < WORTH_A_BAR || !std::io::stderr().is_terminal() {
        return ProgressBar::hidden();
    }
    let bar = ProgressBar::with_draw_target(Some(len), ProgressDrawTarget::stderr());
    if let Ok(style) = ProgressStyle::with_template(
        "{msg} [{bar:40}] {bytes}/{total_bytes} {bytes_per_sec}, {eta} left",
    ) {
        bar.set_style(style.progress_chars("=> "));
    }
    bar.set_message(message);
    bar
}

/// Steps worth a bar: below this a run is over in a blink.
const WORTH_A_BAR_STEPS: u64 = 200_000;

/// A bar over `total` steps, on a terminal only.
pub fn steps(total: u64, message: String) -> ProgressBar {
    if total < WORTH_A_BAR_STEPS || !std::io::stderr().is_terminal() {
        return ProgressBar::hidden();
    }
    let bar = ProgressBar::with_draw_target(Some(total), ProgressDrawTarget::stderr());
    if let Ok(style) =
        ProgressStyle::with_template("{msg} [{bar:40}] {pos}/{len} steps, {eta} left")
    {
        bar.set_style(style.progress_chars("=> "));
    }
    bar.set_message(message);
    bar
}

/// A bar over the `stages` of a job on inputs of `len` bytes in all (a
/// report's passes, a calibration's reading and fitting): on a terminal,
/// for large inputs only. Each stage sets its message and moves it on.
pub fn stages(len: u64, stages: u64, message: String) -> ProgressBar {
    if len < WORTH_A_BAR || !std::io::stderr().is_terminal() {
        return ProgressBar::hidden();
    }
    let bar = ProgressBar::with_draw_target(Some(stages), ProgressDrawTarget::stderr());
    if let Ok(style) =
        ProgressStyle::with_template("{prefix} [{bar:20}] {pos}/{len}: {msg} ({elapsed})")
    {
        bar.set_style(style.progress_chars("=> "));
    }
    bar.set_prefix(message);
    bar.enable_steady_tick(std::time::Duration::from_millis(200));
    bar
}

/// The size of the files `paths` in all, bytes (0 for what cannot be read).
pub fn total_size(paths: &[&std::path::Path]) -> u64 {
    paths
        .iter()
        .map(|p| std::fs::metadata(p).map_or(0, |m| m.len()))
        .sum()
}
