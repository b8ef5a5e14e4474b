//! Small helpers shared by the binaries in `src/bin/` (argument handling stays in each binary).

use std::io::Write;
use std::path::{Path, PathBuf};
use std::process::ExitCode;

/// Exit code of a failed run (bad input or an error while running).
pub const EXIT_ERROR: u8 = 2;

/// Prints an error chain as one line `error: a: b: c` and returns [`EXIT_ERROR`].
pub fn report_error(e: &dyn std::error::Error) -> ExitCode {
    let mut line = e.to_string();
    let mut source = e.source();
    while let Some(s) = source {
        line.push_str(": ");
        line.push_str(&s.to_string());
        source = s.source();
    }
    eprintln!("error: {line}");
    ExitCode::from(EXIT_ERROR)
}

/// The exit code of a binary's `run`: success, or the error chain printed as one line and
/// [`EXIT_ERROR`].
pub fn exit<E: AsRef<dyn std::error::Error + Send + Sync + 'static>>(
    result: Result<(), E>,
) -> ExitCode {
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            let e: &(dyn std::error::Error + 'static) = e.as_ref();
            report_error(e)
        }
    }
}

/// Writes `text` to stdout; a closed pipe (`flutter | head`) is not an error.
pub fn emit(text: &str) -> std::io::Result<()> {
    let mut out = std::io::stdout().lock();
    match out.write_all(text.as_bytes()).and_then(|()| out.flush()) {
        Err(e) if e.kind() == std::io::ErrorKind::BrokenPipe => Ok(()),
        r => r,
    }
}

/// Why an output path cannot be used.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum OutputPathError {
    #[error("--out {0}: is a directory; expected a file path")]
    IsDirectory(PathBuf),
    #[error("cannot create the log directory {path}")]
    CreateDir {
        path: PathBuf,
        #[source]
        source: std::io::Error,
    },
}

/// The output path: `explicit` if given (its directory must exist), else `default`, whose
/// directory (e.g. `logs/`) is created.
pub fn output_path(explicit: Option<&Path>, default: PathBuf) -> Result<PathBuf, OutputPathError> {
    let path = match explicit {
        Some(p) => p.to_path_buf(),
        None => {
            if let Some(dir) = default.parent().filter(|d| !d.as_os_str().is_empty()) {
                std::fs::create_dir_all(dir).map_err(|source| OutputPathError::CreateDir {
                    path: dir.to_path_buf(),
                    source,
                })?;
            }
            default
        }
    };
    if path.is_dir() {
        return Err(OutputPathError::IsDirectory(path));
    }
    Ok(path)
}
