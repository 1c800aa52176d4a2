//! [`FileLoadError`]: the one error for an input file — robot, task, scenario or cabinet — that
//! could not be loaded, with the file's kind and path and the cause kept as a typed source.
//!
//! It lives in `arm-model` because that is the lowest crate every loader can reach: the robot
//! loader is here, the task loader (`arm-planner`), the scenario reader (`arm-runtime`,
//! re-exported as `arm_runtime::FileLoadError`) and the cabinet loader (`arm-bridge`) all
//! depend on it.
//!
//! # Examples
//!
//! ```
//! use arm_model::{FileKind, FileLoadError};
//! let err = FileLoadError::read(FileKind::Task, "/nonexistent/task.toml", std::io::ErrorKind::NotFound.into());
//! assert_eq!(err.kind, FileKind::Task);
//! assert!(err.to_string().starts_with("cannot read task file '/nonexistent/task.toml'"));
//! ```

use std::path::{Path, PathBuf};

/// What an input file describes.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum FileKind {
    /// A robot description (`model/robots/*.toml` or a user file).
    Robot,
    /// A task (`launch/tasks/*.toml`).
    Task,
    /// A scenario (`launch/scenarios/*.toml`, or a run's resolved `scenario.toml`).
    Scenario,
    /// A cabinet (`launch/cabinets/*.toml`).
    Cabinet,
}

impl FileKind {
    /// The lower-case word used in messages (`robot`, `task`, `scenario`, `cabinet`).
    pub fn name(self) -> &'static str {
        match self {
            FileKind::Robot => "robot",
            FileKind::Task => "task",
            FileKind::Scenario => "scenario",
            FileKind::Cabinet => "cabinet",
        }
    }
}

impl std::fmt::Display for FileKind {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

/// Why the file could not be loaded.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum FileLoadCause {
    /// The file could not be read (missing, unreadable, a directory, …).
    #[error(transparent)]
    Io(#[from] std::io::Error),
    /// Malformed TOML, an unknown key, a missing field or a value of the wrong type; `table`
    /// names the table the parser was reading (`plant` for `[plant]`), if not the top level.
    #[error("{}{}", table.as_deref().map(|t| format!("[{t}]: ")).unwrap_or_default(), trimmed(source))]
    Syntax {
        /// The table, e.g. `controller`; `None` for the whole file.
        table: Option<String>,
        /// The parser's error (names the key and line).
        #[source]
        source: Box<toml::de::Error>,
    },
    /// The file parses but a value is refused: the loader's own typed error (e.g.
    /// `arm_model::RobotLoadError`, `arm_planner::TaskLoadError`), which names the field;
    /// reach it with [`FileLoadError::invalid`].
    #[error("{0}")]
    Invalid(#[source] Box<dyn std::error::Error + Send + Sync + 'static>),
}

fn trimmed(e: &toml::de::Error) -> String {
    e.to_string().trim_end().to_string()
}

/// A robot, task, scenario or cabinet file that could not be loaded. The message names the
/// file; [`Self::kind`] and [`Self::path`] say which, [`Self::cause`] why.
#[derive(Debug, thiserror::Error)]
#[error("{}", self.message())]
pub struct FileLoadError {
    /// What the file describes.
    pub kind: FileKind,
    /// The file (or, for a robot, the name or path as given).
    pub path: PathBuf,
    /// Why it was refused.
    #[source]
    pub cause: FileLoadCause,
}

impl FileLoadError {
    /// A file of `kind` at `path` could not be read.
    pub fn read(kind: FileKind, path: impl Into<PathBuf>, source: std::io::Error) -> Self {
        FileLoadError {
            kind,
            path: path.into(),
            cause: FileLoadCause::Io(source),
        }
    }

    /// A file of `kind` at `path` is not valid TOML or does not have the expected layout
    /// (`table`: the table being read, `None` for the top level).
    pub fn syntax(
        kind: FileKind,
        path: impl Into<PathBuf>,
        table: Option<&str>,
        source: toml::de::Error,
    ) -> Self {
        FileLoadError {
            kind,
            path: path.into(),
            cause: FileLoadCause::Syntax {
                table: table.map(str::to_string),
                source: Box::new(source),
            },
        }
    }

    /// A file of `kind` at `path` has a refused value; `source` is the loader's typed error
    /// and should name the file and the field.
    pub fn invalid(
        kind: FileKind,
        path: impl Into<PathBuf>,
        source: impl std::error::Error + Send + Sync + 'static,
    ) -> Self {
        FileLoadError {
            kind,
            path: path.into(),
            cause: FileLoadCause::Invalid(Box::new(source)),
        }
    }

    /// The loader's typed error, if the cause is [`FileLoadCause::Invalid`] with an `E`.
    pub fn invalid_as<E: std::error::Error + 'static>(&self) -> Option<&E> {
        match &self.cause {
            FileLoadCause::Invalid(e) => e.downcast_ref::<E>(),
            _ => None,
        }
    }

    /// The file, for messages.
    pub fn path(&self) -> &Path {
        &self.path
    }

    fn message(&self) -> String {
        let path = self.path.display();
        match &self.cause {
            FileLoadCause::Io(e) => format!("cannot read {} file '{path}': {e}", self.kind),
            FileLoadCause::Syntax { .. } => format!("{path}: {}", self.cause),
            // The loader's error names the file itself.
            FileLoadCause::Invalid(e) => e.to_string(),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::error::Error as _;

    #[test]
    fn each_cause_names_the_file_and_keeps_its_source() {
        let io = FileLoadError::read(
            FileKind::Cabinet,
            "c.toml",
            std::io::ErrorKind::NotFound.into(),
        );
        assert!(io
            .to_string()
            .starts_with("cannot read cabinet file 'c.toml': "));
        assert!(io
            .source()
            .unwrap()
            .downcast_ref::<FileLoadCause>()
            .is_some());
        let parse = toml::from_str::<toml::Table>("x = ").unwrap_err();
        let syntax = FileLoadError::syntax(FileKind::Scenario, "s.toml", Some("plant"), parse);
        assert!(
            syntax.to_string().starts_with("s.toml: [plant]: "),
            "{syntax}"
        );
        let invalid = FileLoadError::invalid(FileKind::Robot, "r.toml", std::fmt::Error);
        assert!(invalid.invalid_as::<std::fmt::Error>().is_some());
        assert!(syntax.invalid_as::<std::fmt::Error>().is_none());
    }
}
