//! Native-fluid settings of a case: the optional sub-dictionary
//! `nativeFluid` of `system/fvSolution` (OpenFOAM ignores it).
//!
//! ```text
//! nativeFluid
//! {
//!     convection  off;    // unsteady Stokes: one linear solve per step
//!     tau         withDt; // withDt | withoutDt: 1/(theta dt) in tau_M
//!     blockPreconditioner // of the FGMRES solver of large systems
//!     {
//!         velocity        chebyshev;  // jacobi | chebyshev | ilu0 | amg
//!         chebyshevDegree 2;
//!         pressureCycles  1;
//!         schurDiagonal   rowSum;     // rowSum | diagonal
//!     }
//! }
//! ```
//!
//! Every entry is optional (the defaults are shown). Unknown keywords and
//! values are refused (with a did-you-mean hint or the allowed list).

use std::path::Path;

use serde::Deserialize;

use super::element::TauTime;
use super::linear::BlockPreconditioner;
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
    /// Whether 1/(theta dt) enters the stabilisation parameter tau_M
    /// (`withDt`, the default, or `withoutDt`; [`TauTime`]).
    #[serde(default)]
    pub tau: TauTime,
    /// The block preconditioner of block-preconditioned FGMRES
    /// ([`FluidParams::block_preconditioner`]), the solver of systems above
    /// [`AUTO_DIRECT_MAX_UNKNOWNS`](super::linear::AUTO_DIRECT_MAX_UNKNOWNS)
    /// unknowns. Default [`BlockPreconditioner::default`].
    #[serde(default, rename = "blockPreconditioner")]
    pub block_preconditioner: BlockPreconditioner,
}

fn yes() -> bool {
    true
}

impl Default for NativeFluidSettings {
    fn default() -> Self {
        NativeFluidSettings {
            convection: true,
            tau: TauTime::WithDt,
            block_preconditioner: BlockPreconditioner::default(),
        }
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
        params.stabilisation.tau_time = self.tau;
        params.block_preconditioner = self.block_preconditioner;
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
        assert!(!s.convection && s.tau == TauTime::WithDt);
        let d = case_with("nativeFluid\n{\n    tau withoutDt;\n}\n");
        let mut p = FluidParams::default();
        NativeFluidSettings::read(d.path()).unwrap().apply(&mut p);
        assert!(p.stabilisation.tau_time == TauTime::WithoutDt && p.convection);
        let d = case_with("solvers { }\n");
        assert_eq!(
            NativeFluidSettings::read(d.path()).unwrap(),
            NativeFluidSettings::default()
        );
        let d = case_with("nativeFluid\n{\n    convektion off;\n}\n");
        let e = NativeFluidSettings::read(d.path()).unwrap_err().to_string();
        assert!(e.contains("convektion") && e.contains("fvSolution"), "{e}");
    }

    /// The default is what `block_params()` hard-coded before the setting
    /// existed: [`SaddleParams::default`] with Chebyshev of degree 2.
    #[test]
    fn default_block_preconditioner_is_the_former_hard_coded_one() {
        use crate::linalg::{SaddleParams, VelocitySolver};
        let former = SaddleParams {
            velocity: VelocitySolver::Chebyshev {
                degree: 2,
                ratio: 30.0,
            },
            ..Default::default()
        };
        assert_eq!(BlockPreconditioner::default().saddle_params(), former);
        assert_eq!(
            NativeFluidSettings::default().block_preconditioner,
            BlockPreconditioner::default()
        );
        let mut p = FluidParams::default();
        NativeFluidSettings::default().apply(&mut p);
        assert_eq!(p.block_preconditioner.saddle_params(), former);
    }

    #[test]
    fn reads_block_preconditioner_and_refuses_unknown_values() {
        use super::super::linear::{SchurDiagonalChoice, VelocityBlockSolver};
        let d = case_with(
            "nativeFluid\n{\n    blockPreconditioner\n    {\n        velocity jacobi;\n        \
             pressureCycles 2;\n        schurDiagonal diagonal;\n    }\n}\n",
        );
        let b = NativeFluidSettings::read(d.path())
            .unwrap()
            .block_preconditioner;
        assert_eq!(b.velocity, VelocityBlockSolver::Jacobi);
        assert_eq!(b.chebyshev_degree, 2);
        assert_eq!(b.pressure_cycles, 2);
        assert_eq!(b.schur_diagonal, SchurDiagonalChoice::Diagonal);
        let d = case_with("nativeFluid\n{\n    blockPreconditioner { velocity gauss; }\n}\n");
        let e = NativeFluidSettings::read(d.path()).unwrap_err().to_string();
        assert!(
            e.contains("fvSolution:3") && e.contains("gauss") && e.contains("chebyshev"),
            "{e}"
        );
        let d = case_with("nativeFluid\n{\n    blockPreconditioner { pressureCycles 0; }\n}\n");
        let e = NativeFluidSettings::read(d.path()).unwrap_err().to_string();
        assert!(
            e.contains("fvSolution:3") && e.contains("at least 1"),
            "{e}"
        );
    }

    #[test]
    fn tau_reads_and_bad_values_list_the_allowed_ones() {
        let d = case_with("nativeFluid\n{\n    tau withoutDt;\n}\n");
        let s = NativeFluidSettings::read(d.path()).unwrap();
        assert_eq!(s.tau, TauTime::WithoutDt);
        let mut p = FluidParams::default();
        s.apply(&mut p);
        assert_eq!(p.stabilisation.tau_time, TauTime::WithoutDt);
        assert_eq!(NativeFluidSettings::default().tau, TauTime::WithDt);
        let d = case_with("nativeFluid\n{\n    tau withoutdt;\n}\n");
        let e = NativeFluidSettings::read(d.path()).unwrap_err().to_string();
        assert!(e.contains("fvSolution:3") && e.contains("withoutDt"), "{e}");
    }
}
