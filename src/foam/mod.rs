//! OpenFOAM file formats: dictionaries (nom parser -> [`dict`] AST, serde
//! Deserializer over it), `constant/polyMesh`, volume fields, and
//! `system/blockMeshDict` -> native hex mesh.
//!
//! Invariant: everything read from a file either becomes a typed value or a
//! [`FoamError`] naming file, line and column; no input makes it panic.
//!
//! Entry points:
//! - [`read_file`] / [`read_file_with`] / [`parse_str`] / [`parse_bytes`]:
//!   text (or `.gz`) -> [`FoamFile`] (`header`, `body` [`Dict`], `data` for
//!   list files such as `points`), with includes, macros and directives
//!   applied as OpenFOAM v1912 does;
//! - [`from_dict`] / [`from_sub_dict`]: a [`Dict`] -> any `Deserialize` type
//!   (mapping in [`de`]);
//! - [`read_vol_field`], [`VolField`]: `0/U`, `0/p` and written fields;
//! - [`write_foam_file`] / [`write_file`] / [`header`]: AST -> OpenFOAM text;
//! - [`check::parse_check`]: the `fbi foam parse-check` walk.

pub mod blockmesh;
pub mod check;
pub mod de;
pub mod dict;
pub mod error;
mod expr;
mod fastlist;
pub mod field;
mod lexer;
mod parser;
pub mod polymesh;
pub mod write;

use std::path::Path;

pub use de::{from_dict, from_sub_dict};
pub use dict::{Dict, Entry, FoamFile, NumList, NumShape, Span, Tok, Token, Value};
pub use error::FoamError;
/// OpenFOAM's `Switch` reading of a word (yes/no, on/off, true/false, ...).
pub(crate) use expr::truth;
pub use field::{read_vol_field, Dimensions, FieldData, FieldValue, PatchField, VolField};
pub use parser::{find_header, parse_bytes, parse_bytes_lenient, parse_header, ParseOptions};
pub use write::{header, write_dict, write_file, write_foam_file};

/// Reads and parses a dictionary or list file (gzip-compressed files are
/// decompressed; `path` that does not exist is tried as `path.gz`).
pub fn read_file(path: impl AsRef<Path>) -> Result<FoamFile, FoamError> {
    read_file_with(path, &ParseOptions::default())
}

/// [`read_file`] with explicit include locations.
pub fn read_file_with(path: impl AsRef<Path>, opts: &ParseOptions) -> Result<FoamFile, FoamError> {
    let path = path.as_ref();
    let bytes = parser::read_maybe_gz(path)
        .map_err(|source| FoamError::Io {
            path: path.to_path_buf(),
            source,
        })?
        .ok_or_else(|| FoamError::Io {
            path: path.to_path_buf(),
            source: std::io::Error::new(std::io::ErrorKind::NotFound, "no such file"),
        })?;
    if is_binary(&bytes, path) {
        return Err(FoamError::Binary {
            file: path.to_path_buf(),
        });
    }
    parse_bytes(&bytes, path, opts).map_err(|e| parser::with_entry_path_of(e, path, &bytes))
}

/// Parses dictionary text as if read from `path` (which locates includes
/// and names the file in errors).
pub fn parse_str(text: &str, path: impl AsRef<Path>) -> Result<FoamFile, FoamError> {
    parse_bytes(text.as_bytes(), path.as_ref(), &ParseOptions::default())
}

/// Whether a text's `FoamFile` header says `format binary`.
pub fn is_binary(bytes: &[u8], path: &Path) -> bool {
    parse_header(bytes, path)
        .and_then(|h| {
            h.token("format")
                .and_then(|t| t.as_word().map(|w| w == "binary"))
        })
        .unwrap_or(false)
}
