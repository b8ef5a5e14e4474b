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

/// The files a run writes, committed together ("all or nothing"): each is first written to a
/// temporary sibling of its path ([`Outputs::stage`]), and only when every one is written are
/// they renamed to their names ([`Outputs::commit`]). If a run fails before the commit, the
/// staged files are deleted (on drop) and nothing is left under any requested name. (A rename
/// failing during the commit itself, after the others, is the one case that can leave part.)
#[derive(Debug, Default)]
pub struct Outputs {
    staged: Vec<(PathBuf, tempfile::TempPath)>,
}

/// A staged output that could not be created or written.
#[derive(Debug, thiserror::Error)]
#[error("{path}: {what}")]
pub struct OutputError {
    pub path: PathBuf,
    pub what: String,
}

impl Outputs {
    pub fn new() -> Self {
        Self::default()
    }

    /// A temporary path beside `path` (whose directory must exist) for a writer to write the
    /// output to; it becomes `path` at [`Outputs::commit`].
    pub fn stage(&mut self, path: &Path) -> Result<PathBuf, OutputError> {
        if path.is_dir() {
            return Err(OutputError {
                path: path.to_path_buf(),
                what: "is a directory; expected a file path".into(),
            });
        }
        let (_, tmp) = crate::log::temporary_sibling(path).map_err(|e| OutputError {
            path: path.to_path_buf(),
            what: format!(
                "cannot create it ({}; does the directory exist?); no output file was written",
                std::error::Error::source(&e).map_or_else(|| e.to_string(), |s| s.to_string())
            ),
        })?;
        let staged = tmp.to_path_buf();
        self.staged.push((path.to_path_buf(), tmp));
        Ok(staged)
    }

    /// Renames every staged file to its name; returns the names.
    pub fn commit(self) -> Result<Vec<PathBuf>, OutputError> {
        let mut done = Vec::with_capacity(self.staged.len());
        for (path, tmp) in self.staged {
            tmp.persist(&path).map_err(|e| OutputError {
                path: path.clone(),
                what: format!("cannot rename the finished file into place ({})", e.error),
            })?;
            done.push(path);
        }
        Ok(done)
    }
}

/// Stages the Foxglove layout of the log that will be committed as `log` (with messages on
/// `topics` and a sweep of `modes`): the shipped `template` cut to what the log holds
/// ([`crate::log::layout::cut`]; `Template::of(visual)` for a model's logs), as
/// `run.layout.json` beside `run.mcap`. Returns the layout's final path, or `None` when the
/// log has nothing a layout shows.
pub fn stage_layout(
    outputs: &mut Outputs,
    log: &Path,
    template: crate::log::layout::Template,
    topics: &[String],
    modes: &[String],
) -> Result<Option<PathBuf>, OutputError> {
    let path = crate::log::layout::path_beside(log);
    let failed = |what: String| OutputError {
        path: path.clone(),
        what,
    };
    let Some(layout) = template
        .cut(topics, modes)
        .map_err(|e| failed(e.to_string()))?
    else {
        return Ok(None);
    };
    let tmp = outputs.stage(&path)?;
    let text = serde_json::to_string_pretty(&layout).map_err(|e| failed(e.to_string()))? + "\n";
    crate::log::write_atomically(&tmp, text.as_bytes()).map_err(|e| failed(e.to_string()))?;
    Ok(Some(path))
}

/// A bad `--density` / `--altitude`.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum AirError {
    #[error("--density and --altitude: give one of them (the altitude sets the ISA density)")]
    Both,
    #[error(
        "--altitude {value}: expected an altitude from 0 to 20000 m (65617 ft) in the model's \
         length unit for the standard atmosphere (a nondimensional model has none; give \
         --density)"
    )]
    Altitude { value: f64 },
    #[error(transparent)]
    System(#[from] crate::error::SystemError),
}

/// The model file at `path`, its warnings printed on stderr (`warning: ...`), as every binary
/// loads it.
pub fn load_model(path: &Path) -> Result<crate::Model, crate::error::ModelError> {
    let model = crate::Model::from_path(path)?;
    for w in model.warnings() {
        eprintln!("warning: {w}");
    }
    Ok(model)
}

/// `model` at the air density of `--density RHO` (model units) or of the ISA at `--altitude H`
/// (model length units), and a line saying which; the model itself when neither is given.
pub fn with_air(
    model: &crate::Model,
    density: Option<f64>,
    altitude: Option<f64>,
) -> Result<(crate::Model, Option<String>), AirError> {
    let units = model.system().units();
    let (rho, note) = match (density, altitude) {
        (Some(_), Some(_)) => return Err(AirError::Both),
        (None, None) => return Ok((model.clone(), None)),
        (Some(rho), None) => (
            rho,
            format!("density {rho} {} (--density)", units.density()),
        ),
        (None, Some(h)) => {
            let rho =
                crate::atmosphere::isa_density(units, h).ok_or(AirError::Altitude { value: h })?;
            (
                rho,
                format!(
                    "density {rho:.6} {} (ISA at {h} {})",
                    units.density(),
                    units.length()
                ),
            )
        }
    };
    let system = model.system().with_density(rho)?;
    Ok((model.with_system(system), Some(note)))
}

/// A `--initial NAME=VALUE` argument that is not one.
#[derive(Debug, thiserror::Error)]
#[error("--initial {item}: expected {expected}")]
pub struct InitialValueError {
    /// The argument as given.
    pub item: String,
    /// What was expected instead.
    pub expected: &'static str,
}

/// `--initial NAME=VALUE` arguments (`simulate`, `lco`) as (name, value), names and values
/// trimmed.
pub fn parse_initial(items: &[String]) -> Result<Vec<(String, f64)>, InitialValueError> {
    items
        .iter()
        .map(|t| {
            let refused = |expected| InitialValueError {
                item: t.clone(),
                expected,
            };
            let (name, value) = t
                .split_once('=')
                .ok_or_else(|| refused("NAME=VALUE, e.g. theta=0.05"))?;
            let v: f64 = value
                .trim()
                .parse()
                .map_err(|_| refused("a number after `=`"))?;
            Ok((name.trim().to_string(), v))
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn initial_values_parse_and_refuse_with_the_argument_named() {
        let ok = parse_initial(&[" theta = 0.05".into(), "h=-1e-3".into()]).unwrap();
        assert_eq!(ok, vec![("theta".into(), 0.05), ("h".into(), -1e-3)]);
        let no_equals = parse_initial(&["theta".into()]).unwrap_err();
        assert_eq!(
            no_equals.to_string(),
            "--initial theta: expected NAME=VALUE, e.g. theta=0.05"
        );
        let not_a_number = parse_initial(&["theta=abc".into()]).unwrap_err();
        assert_eq!(
            not_a_number.to_string(),
            "--initial theta=abc: expected a number after `=`"
        );
    }
}
