//! The error type of the OpenFOAM file layer.

use std::path::PathBuf;

/// Everything that can go wrong reading, interpreting or writing an
/// OpenFOAM file. Messages start with `file:line:col:` where a place is known.
#[derive(Debug, thiserror::Error)]
pub enum FoamError {
    /// The file could not be read or written.
    #[error("{}: {source}", path.display())]
    Io {
        path: PathBuf,
        source: std::io::Error,
    },

    /// The text is not a valid dictionary: `expected` names what was wanted.
    #[error("{}:{line}:{col}: {msg}", file.display())]
    Syntax {
        file: PathBuf,
        line: u32,
        col: u32,
        msg: String,
    },

    /// An `#include`-like directive could not be resolved.
    #[error("{}:{line}:{col}: cannot include '{name}': {reason}", file.display())]
    Include {
        file: PathBuf,
        line: u32,
        col: u32,
        name: String,
        reason: String,
    },

    /// The file is written in OpenFOAM's binary format.
    #[error("{}: binary format files are not supported (convert with foamFormatConvert)", file.display())]
    Binary { file: PathBuf },

    /// A value does not fit what the reader expected (serde, fields); `key`
    /// is the slash-separated path of the entry (`beams/fibre/material/E`).
    #[error("{}:{line}:{col}: {key}: {msg}", file.display())]
    Value {
        file: PathBuf,
        line: u32,
        col: u32,
        key: String,
        msg: String,
    },
}

impl FoamError {
    /// A [`FoamError::Value`] at `span` of `file` for the entry `key`.
    pub fn at(file: &std::path::Path, span: crate::foam::Span, key: &str, msg: impl Into<String>) -> FoamError {
        FoamError::Value { file: file.to_path_buf(), line: span.line, col: span.col, key: key.to_string(), msg: msg.into() }
    }
}

impl FoamError {
    /// The file the error refers to.
    pub fn file(&self) -> &std::path::Path {
        match self {
            FoamError::Io { path, .. } => path,
            FoamError::Syntax { file, .. }
            | FoamError::Include { file, .. }
            | FoamError::Binary { file }
            | FoamError::Value { file, .. } => file,
        }
    }

    /// Line and column, where known.
    pub fn position(&self) -> Option<(u32, u32)> {
        match self {
            FoamError::Syntax { line, col, .. }
            | FoamError::Include { line, col, .. }
            | FoamError::Value { line, col, .. } => Some((*line, *col)),
            _ => None,
        }
    }
}
