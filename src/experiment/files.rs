//! Atomic file writes, shared by the dashboard's snapshot and figure exports and the
//! `reproduce` reports: a reader sees the old file or the new one, never a partial file; and
//! bounded reads of the JSON documents bmtl takes in (`fit` data, `--config`, `replay`
//! snapshots, class files, `results.json` of `reproduce merge`).

use std::io::{Read, Write};
use std::path::{Path, PathBuf};

use crate::figures::{self, Figure};

use crate::error::{Error, Result};

/// The largest JSON input read by default: 1 GiB.
pub const MAX_INPUT_BYTES: u64 = 1 << 30;

/// The environment variable that overrides [`MAX_INPUT_BYTES`] (a whole number of bytes).
pub const MAX_INPUT_ENV: &str = "BMTL_MAX_INPUT_BYTES";

/// The input limit: [`MAX_INPUT_ENV`] if set, else [`MAX_INPUT_BYTES`].
pub fn max_input_bytes() -> Result<u64> {
    match std::env::var(MAX_INPUT_ENV) {
        Err(std::env::VarError::NotPresent) => Ok(MAX_INPUT_BYTES),
        Ok(text) => match text.trim().parse::<u64>() {
            Ok(limit) if limit >= 1 => Ok(limit),
            _ => Err(Error::invalid(
                MAX_INPUT_ENV,
                format!("'{text}' is not a whole number of bytes ≥ 1"),
            )),
        },
        Err(std::env::VarError::NotUnicode(_)) => Err(Error::invalid(
            MAX_INPUT_ENV,
            "is not a whole number of bytes ≥ 1",
        )),
    }
}

/// Reads a JSON object from `reader` as text, at most `limit` bytes, and stops at the first
/// byte no JSON object can hold: one that is not UTF-8, a control byte other than tab, line
/// feed and carriage return, or anything but white space before the opening `{`. So neither
/// `/dev/zero`, `/dev/urandom` nor `yes` is read beyond its first bytes. Errors name
/// `origin` (the flag and file).
pub fn read_json_text(mut reader: impl Read, origin: &str, limit: u64) -> Result<String> {
    let mut bytes: Vec<u8> = Vec::new();
    let mut chunk = vec![0u8; 64 * 1024];
    // `bytes[..utf8_valid]` is known to be UTF-8; the rest is an incomplete sequence.
    let mut utf8_valid = 0;
    let mut opened = false;
    loop {
        let n = match reader.read(&mut chunk) {
            Ok(0) => break,
            Ok(n) => n,
            Err(e) if e.kind() == std::io::ErrorKind::Interrupted => continue,
            Err(e) => return Err(Error::invalid(origin, e.to_string())),
        };
        if bytes.len() as u64 + n as u64 > limit {
            return Err(Error::invalid(
                origin,
                format!(
                    "larger than the input limit of {limit} bytes (set {MAX_INPUT_ENV} to raise it)"
                ),
            ));
        }
        let start = bytes.len();
        bytes.extend_from_slice(&chunk[..n]);
        for (offset, &b) in bytes[start..].iter().enumerate() {
            let at = start + offset;
            let white = matches!(b, b' ' | b'\t' | b'\n' | b'\r');
            if b < 0x20 && !white {
                return Err(invalid_byte(origin, at, b, "a control byte"));
            }
            if !opened && !white {
                if b != b'{' {
                    return Err(invalid_byte(
                        origin,
                        at,
                        b,
                        "not the '{' that opens a JSON object",
                    ));
                }
                opened = true;
            }
        }
        match std::str::from_utf8(&bytes[utf8_valid..]) {
            Ok(_) => utf8_valid = bytes.len(),
            Err(e) => {
                let at = utf8_valid + e.valid_up_to();
                if e.error_len().is_some() {
                    return Err(invalid_byte(origin, at, bytes[at], "not UTF-8"));
                }
                utf8_valid = at;
            }
        }
    }
    String::from_utf8(bytes).map_err(|e| {
        let at = e.utf8_error().valid_up_to();
        invalid_byte(
            origin,
            at,
            e.as_bytes()[at],
            "not UTF-8 (the input ends inside a character)",
        )
    })
}

/// Reads the JSON file `path` with [`read_json_text`] up to [`max_input_bytes`]; errors name
/// `field` (a file that cannot be opened) or `<field> <path>` (its contents).
pub fn read_json_file(path: &Path, field: &str) -> Result<String> {
    let file = std::fs::File::open(path)
        .map_err(|e| Error::invalid(field, format!("cannot read {}: {e}", path.display())))?;
    read_json_text(
        file,
        &format!("{field} {}", path.display()),
        max_input_bytes()?,
    )
}

/// The error for byte `b` at offset `at`.
fn invalid_byte(origin: &str, at: usize, b: u8, why: &str) -> Error {
    Error::invalid(
        origin,
        format!("byte {at} (0x{b:02x}) is {why}: not a JSON document; reading stopped there"),
    )
}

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

#[cfg(test)]
mod tests {
    use super::*;

    fn problem(result: Result<String>) -> String {
        match result {
            Err(Error::Invalid(e)) => {
                assert_eq!(e.field, "--data x");
                e.problem
            }
            other => panic!("expected an input error, got {other:?}"),
        }
    }

    /// A reader that yields `byte` forever and counts what was taken from it.
    struct Endless {
        byte: u8,
        taken: u64,
    }

    impl Read for Endless {
        fn read(&mut self, buf: &mut [u8]) -> std::io::Result<usize> {
            buf.fill(self.byte);
            self.taken += buf.len() as u64;
            Ok(buf.len())
        }
    }

    #[test]
    fn endless_invalid_input_stops_at_the_first_chunk() {
        for (byte, why) in [(0u8, "control byte"), (b'y', "'{'"), (0xff, "'{'")] {
            let mut source = Endless { byte, taken: 0 };
            let p = problem(read_json_text(&mut source, "--data x", MAX_INPUT_BYTES));
            assert!(p.contains("byte 0 ") && p.contains(why), "{p}");
            assert_eq!(source.taken, 64 * 1024);
        }
    }

    #[test]
    fn valid_endless_input_stops_at_the_limit() {
        let mut source = Endless {
            byte: b' ',
            taken: 0,
        };
        let p = problem(read_json_text(&mut source, "--data x", 200_000));
        assert!(
            p.contains("limit of 200000 bytes") && p.contains(MAX_INPUT_ENV),
            "{p}"
        );
        assert!(source.taken <= 200_000 + 64 * 1024);
    }

    #[test]
    fn json_with_multibyte_text_is_read_whole() {
        // "τ" is two bytes; a 1-byte reader splits it across reads.
        let text = " {\"name\": \"τ\u{2192}\", \"x\":\t[1,\r\n2]}";
        let one_byte = std::io::BufReader::with_capacity(1, text.as_bytes());
        assert_eq!(read_json_text(one_byte, "--data x", 100).unwrap(), text);
        assert_eq!(
            read_json_text(text.as_bytes(), "--data x", text.len() as u64).unwrap(),
            text
        );
        let p = problem(read_json_text(
            text.as_bytes(),
            "--data x",
            text.len() as u64 - 1,
        ));
        assert!(p.contains("limit"), "{p}");
    }

    #[test]
    fn a_truncated_or_broken_character_is_named_by_offset() {
        let p = problem(read_json_text(&b"{\"a\": \"\xcf"[..], "--data x", 100));
        assert!(
            p.contains("byte 7 (0xcf)") && p.contains("ends inside"),
            "{p}"
        );
        let p = problem(read_json_text(&b"{\"a\": \"\xcf(\"}"[..], "--data x", 100));
        assert!(p.contains("byte 7 (0xcf) is not UTF-8"), "{p}");
    }
}
