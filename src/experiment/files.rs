//! Atomic file writes, shared by the dashboard's snapshot and figure exports and the
//! `reproduce` reports: a reader sees the old file or the new one, never a partial file.

use std::io::Write;
use std::path::{Path, PathBuf};

use crate::error::{Error, Result};
use crate::figures::{self, Figure};

/// Writes `contents` to `path` through a temporary file in the same directory, flushed and
/// then renamed over `path`; a failure leaves no temporary file behind.
pub fn write_atomic(path: &Path, contents: &[u8]) -> std::io::Result<()> {
    let name = path.file_name().ok_or_else(|| {
        std::io::Error::new(std::io::ErrorKind::InvalidInput, "the path names no file")
    })?;
    let temp = path.with_file_name(format!(
        ".{}.tmp-{}",
        name.to_string_lossy(),
        std::process::id()
    ));
    let write = || -> std::io::Result<()> {
        let mut file = std::fs::File::create(&temp)?;
        file.write_all(contents)?;
        file.sync_all()?;
        std::fs::rename(&temp, path)
    };
    write().inspect_err(|_| {
        // The temporary file may not exist (creation failed); nothing else to clean.
        let _ = std::fs::remove_file(&temp);
    })
}

/// Renders `figure` and writes it as `dir/<stem>.svg` and `dir/<stem>.png`, each through
/// [`write_atomic`]; returns the two paths. A failure names the file.
pub fn write_figure(dir: &Path, stem: &str, figure: &Figure) -> Result<[PathBuf; 2]> {
    let svg = dir.join(format!("{stem}.svg"));
    let png = dir.join(format!("{stem}.png"));
    write_atomic(&svg, figures::svg(figure)?.as_bytes())
        .map_err(|e| Error::io(svg.display(), &e))?;
    write_atomic(&png, &figures::png(figure)?).map_err(|e| Error::io(png.display(), &e))?;
    Ok([svg, png])
}
