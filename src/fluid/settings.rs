//! Native-fluid settings of a case: the optional sub-dictionary
//! `nativeFluid` of `system/fvSolution` (OpenFOAM ignores it).
//!
//! ```text
//! nativeFluid
//! {
//!     convection  off;    // unsteady Stokes: one linear solve per step
//! }
//! ```
//!
//! Unknown keywords are refused (with a did-you-mean hint).

use std::path::Path;

use serde::Deserialize;

use super::FluidParams;
use crate::foam::FoamError;

/// `system/fvSolution` `nativeFluid { ... }`.
#[derive(Clone, Debug, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct NativeFluidSettings {
    /// The convective term `rho (u . grad) u` (`on`/`off`). Default on;
    /// off makes the equations linear Stokes, solved with one linear solve
    /// per step ([`FluidParams::convection`]).
    #[serde(default = "yes")]
    pub convection: bool,
}

fn yes() -> bool {
    true
}

impl Default for NativeFluidSettings {
    fn default() -> Self {
        NativeFluidSettings { convection: true }
    }
}

impl NativeFluidSettings {
    /// Reads `nativeFluid` from `case/system/fvSolution`; defaults when the
    /// file or the sub-dictionary is absent.
    pub fn read(case: &Path) -> Result<NativeFluidSettings, FoamError> {
        let file = case.join("system/fvSolution");
        if !file.is_file() {
            return Ok(NativeFluidSettings::default());
        }
        let body = crate::foam::read_file(&file)?.body;
        if body.get("nativeFluid").is_none() {
            return Ok(NativeFluidSettings::default());
        }
        crate::foam::de::from_sub_dict(&body, &file, "nativeFluid")
    }

    /// Applies the settings to solver parameters.
    pub fn apply(&self, params: &mut FluidParams) {
        params.convection = self.convection;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn case_with(fv_solution: &str) -> tempfile::TempDir {
        let dir = tempfile::tempdir().unwrap();
        std::fs::create_dir_all(dir.path().join("system")).unwrap();
        std::fs::write(dir.path().join("system/fvSolution"), fv_solution).unwrap();
        dir
    }

    #[test]
    fn reads_convection_switch_and_refuses_unknown_keys() {
        let d = case_with("solvers { }\nnativeFluid\n{\n    convection off;\n}\n");
        let s = NativeFluidSettings::read(d.path()).unwrap();
        assert!(!s.convection);
        let d = case_with("solvers { }\n");
        assert_eq!(
            NativeFluidSettings::read(d.path()).unwrap(),
            NativeFluidSettings::default()
        );
        let d = case_with("nativeFluid\n{\n    convektion off;\n}\n");
        let e = NativeFluidSettings::read(d.path()).unwrap_err().to_string();
        assert!(e.contains("convektion") && e.contains("fvSolution"), "{e}");
    }
}
