//! The operator's secret: where `rcp` takes it from (a file, a prompt with echo off, or `--secret`), and how
//! it is kept out of what `rcp` writes down (the history file, the batch echo).
//!
//! [`redact`] (from `rcp_protocol`, which the gateway uses for its transcript too) hides what follows the
//! profile of any line that looks like a CONNECT.

use std::path::{Path, PathBuf};

pub use rcp_protocol::redact::{redact, REDACTED};

/// A secret that could not be read.
#[derive(Debug, thiserror::Error)]
pub enum SecretError {
    #[error("reading the secret file {path}: {source}")]
    File {
        path: PathBuf,
        #[source]
        source: std::io::Error,
    },
    #[error("the secret file {path} has no secret on its first line")]
    Empty { path: PathBuf },
    #[error("reading the secret from the terminal: {source}")]
    Prompt {
        #[source]
        source: std::io::Error,
    },
}

/// The secret in `path`: its first line, blanks around it trimmed (a trailing newline or CRLF is no part of it).
pub fn read_secret_file(path: &Path) -> Result<String, SecretError> {
    let text = std::fs::read_to_string(path).map_err(|source| SecretError::File { path: path.to_path_buf(), source })?;
    let secret = text.lines().next().unwrap_or("").trim();
    if secret.is_empty() {
        return Err(SecretError::Empty { path: path.to_path_buf() });
    }
    Ok(secret.to_owned())
}

/// Asks for the secret of `profile` on the terminal, echo off. An empty answer is no secret (a profile that
/// needs none).
pub fn prompt_secret(profile: &str) -> Result<Option<String>, SecretError> {
    let answer = rpassword::prompt_password(format!("secret for {profile} (Enter: none): "))
        .map_err(|source| SecretError::Prompt { source })?;
    let answer = answer.trim();
    Ok((!answer.is_empty()).then(|| answer.to_owned()))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_secret_file_gives_its_first_line_trimmed() {
        let dir = tempfile::tempdir().expect("tempdir");
        let path = dir.path().join("secret");
        for (text, secret) in [("moon\n", "moon"), ("  moon \r\nsecond line\n", "moon"), ("moon", "moon")] {
            std::fs::write(&path, text).expect("write");
            assert_eq!(read_secret_file(&path).expect("read"), secret, "{text:?}");
        }
        for text in ["", "\n", "   \nmoon\n"] {
            std::fs::write(&path, text).expect("write");
            assert!(matches!(read_secret_file(&path), Err(SecretError::Empty { .. })), "{text:?}");
        }
        let missing = read_secret_file(&dir.path().join("missing")).expect_err("missing file");
        assert!(missing.to_string().contains("missing"), "{missing}");
    }
}
