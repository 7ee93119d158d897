//! Writing results on stdout.

use anyhow::Result;
use std::io::Write;

/// Writes `text` and a newline to stdout and flushes it (a closed pipe is an error the caller
/// can recognise: `std::io::ErrorKind::BrokenPipe`).
pub fn write_stdout(text: &str) -> Result<()> {
    let mut out = std::io::stdout().lock();
    out.write_all(text.as_bytes())?;
    out.write_all(b"\n")?;
    out.flush()?;
    Ok(())
}
