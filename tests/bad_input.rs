//! Bad input through `fbi run`: each case of the table copies a real case
//! (foam-cases/channel, obstacle, fiber, shrunk to a few cells and steps),
//! breaks exactly one thing, runs the binary and asserts that
//!
//! - the run fails (non-zero exit) within a bounded time,
//! - nothing panics (`panicked` never appears on stderr),
//! - the message names the broken file, the line (where the break has one)
//!   and the entry.
//!
//! All cases run; the test reports every one that fails, not the first.

mod common;

use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::time::Duration;

/// How a file of the copied case is broken.
enum Edit {
    /// Replace the first occurrence of `from` (which must exist) by `to`.
    Replace(&'static str, &'static str),
    /// Cut the file right after the first occurrence of the text.
    TruncateAfter(&'static str),
    /// Delete the file.
    Remove,
    /// Replace the whole file.
    Write(&'static str),
}

/// What the message must say about the place of the error.
enum Line {
    /// `file:N:` with N the line of the first occurrence of this text in the broken file.
    Of(&'static str),
    /// `file:N:M:` for some N, M.
    Any,
    /// No line (missing files, whole-file problems).
    NotApplicable,
}

struct Bad {
    name: &'static str,
    case: &'static str,
    file: &'static str,
    edit: Edit,
    line: Line,
    /// Text the message must contain (the entry, or the word that says what is wrong).
    entry: &'static str,
}

use Edit::*;
use Line::*;

fn table() -> Vec<Bad> {
    let b = |name, case, file, edit, line, entry| Bad {
        name,
        case,
        file,
        edit,
        line,
        entry,
    };
    vec![
        // ----- channel: OpenFOAM's own dictionaries --------------------
        b(
            "controlDict truncated inside FoamFile",
            "channel",
            "system/controlDict",
            TruncateAfter("FoamFile\n{\n    version     2.0;"),
            Any,
            "controlDict",
        ),
        b(
            "fvSolution nativeFluid block preconditioner unknown velocity solver",
            "channel",
            "system/fvSolution",
            Replace(
                "PIMPLE\n{",
                "nativeFluid\n{\n    blockPreconditioner { velocity gauss; }\n}\n\nPIMPLE\n{",
            ),
            Of("blockPreconditioner { velocity gauss; }"),
            "nativeFluid/blockPreconditioner/velocity: unknown choice 'gauss'; expected one of: jacobi, chebyshev, ilu0, amg",
        ),
        b(
            "controlDict missing semicolon",
            "channel",
            "system/controlDict",
            Replace("deltaT          0.001;", "deltaT          0.001"),
            Of("writeControl"),
            "deltaT",
        ),
        b(
            "controlDict unbalanced brace",
            "channel",
            "system/controlDict",
            Replace("FoamFile\n{", "FoamFile\n{{"),
            Any,
            "controlDict",
        ),
        b(
            "controlDict deltaT misspelt (a did-you-mean at the typo)",
            "channel",
            "system/controlDict",
            Replace("deltaT          0.001;", "deltaTT         0.001;"),
            Of("deltaTT"),
            "deltaT: missing entry; found 'deltaTT': did you mean 'deltaT'?",
        ),
        b(
            "controlDict deltaT longer than the run (was: 0 steps, exit 0)",
            "channel",
            "system/controlDict",
            Replace("deltaT          0.001;", "deltaT          0.01;"),
            Of("deltaT "),
            "deltaT 0.01 is longer than the run (endTime 0.003 - startTime 0 = 0.003): no whole step fits",
        ),
        b(
            "controlDict deltaT zero",
            "channel",
            "system/controlDict",
            Replace("deltaT          0.001;", "deltaT          0;"),
            Of("deltaT"),
            "deltaT",
        ),
        b(
            "controlDict deltaT negative",
            "channel",
            "system/controlDict",
            Replace("deltaT          0.001;", "deltaT          -0.001;"),
            Of("deltaT"),
            "deltaT",
        ),
        b(
            "controlDict deltaT a word",
            "channel",
            "system/controlDict",
            Replace("deltaT          0.001;", "deltaT          small;"),
            Of("deltaT"),
            "deltaT",
        ),
        b(
            "controlDict endTime missing",
            "channel",
            "system/controlDict",
            Replace("endTime         0.003;", ""),
            Any,
            "endTime",
        ),
        b(
            "controlDict endTime before startTime",
            "channel",
            "system/controlDict",
            Replace("endTime         0.003;", "endTime         -1;"),
            Of("endTime         -1"),
            "endTime",
        ),
        b(
            "controlDict unknown writeControl",
            "channel",
            "system/controlDict",
            Replace("writeControl    timeStep;", "writeControl    wallTime;"),
            Of("writeControl"),
            "writeControl: unknown writeControl 'wallTime' (OpenFOAM v1912 knows timeStep, runTime",
        ),
        b(
            "controlDict writeControl clockTime on the native path",
            "channel",
            "system/controlDict",
            Replace("writeControl    timeStep;", "writeControl    clockTime;"),
            Of("writeControl"),
            "writeControl: writeControl clockTime writes by the solver's wall-clock time, which the native path does not do",
        ),
        b(
            "controlDict adjustTimeStep not a switch",
            "channel",
            "system/controlDict",
            Replace("deltaT          0.001;", "deltaT          0.001;\nadjustTimeStep  maybe;"),
            Of("adjustTimeStep"),
            "adjustTimeStep",
        ),
        b(
            "controlDict adjustTimeStep without tolerance or maxCo",
            "channel",
            "system/controlDict",
            Replace("deltaT          0.001;", "deltaT          0.001;\nadjustTimeStep  yes;"),
            Of("adjustTimeStep"),
            "timeErrorTolerance",
        ),
        b(
            "controlDict timeErrorTolerance negative",
            "channel",
            "system/controlDict",
            Replace("deltaT          0.001;", "deltaT          0.001;\nadjustTimeStep  yes;\ntimeErrorTolerance -1e-4;"),
            Of("timeErrorTolerance"),
            "timeErrorTolerance",
        ),
        b(
            "controlDict maxCo a word",
            "channel",
            "system/controlDict",
            Replace("deltaT          0.001;", "deltaT          0.001;\nadjustTimeStep  yes;\nmaxCo           half;"),
            Of("maxCo"),
            "maxCo",
        ),
        b(
            "controlDict writeInterval zero",
            "channel",
            "system/controlDict",
            Replace("writeInterval   50;", "writeInterval   0;"),
            Of("writeInterval"),
            "writeInterval",
        ),
        b(
            "controlDict missing",
            "channel",
            "system/controlDict",
            Remove,
            NotApplicable,
            "controlDict",
        ),
        b(
            "controlDict binary garbage",
            "channel",
            "system/controlDict",
            Write("\u{0}\u{1}\u{2}\u{ff}{{{"),
            Any,
            "controlDict",
        ),
        b(
            "fvSchemes unknown ddt scheme",
            "channel",
            "system/fvSchemes",
            Replace("CrankNicolson 1", "backward"),
            Of("backward"),
            "ddtSchemes/default",
        ),
        b(
            "fvSchemes CrankNicolson psi out of range",
            "channel",
            "system/fvSchemes",
            Replace("CrankNicolson 1", "CrankNicolson 2"),
            Of("CrankNicolson 2"),
            "ddtSchemes/default",
        ),
        b(
            "fvSchemes without ddtSchemes",
            "channel",
            "system/fvSchemes",
            Replace("ddtSchemes", "ddtSchemesX"),
            Any,
            "ddtSchemes",
        ),
        b(
            "transportProperties nu zero",
            "channel",
            "constant/transportProperties",
            Replace("nu              0.004;", "nu 0;"),
            Of("nu 0"),
            "nu",
        ),
        b(
            "transportProperties nu negative",
            "channel",
            "constant/transportProperties",
            Replace("nu              0.004;", "nu -0.004;"),
            Of("nu -"),
            "nu",
        ),
        b(
            "transportProperties nu missing",
            "channel",
            "constant/transportProperties",
            Replace("nu              0.004;", ""),
            Any,
            "nu",
        ),
        b(
            "transportProperties rho negative",
            "channel",
            "constant/transportProperties",
            Replace("rho             1;", "rho             -1;"),
            Of("rho             -1"),
            "rho",
        ),
        b(
            "transportProperties missing",
            "channel",
            "constant/transportProperties",
            Remove,
            NotApplicable,
            "transportProperties",
        ),
        b(
            "U unknown patch type",
            "channel",
            "0/U",
            Replace("type            slip;", "type            fancyWall;"),
            Of("type            fancyWall"),
            "walls/type",
        ),
        b(
            "U patch entry missing",
            "channel",
            "0/U",
            Replace("walls\n    {\n        type            slip;\n    }", ""),
            Any,
            "walls",
        ),
        b(
            "U truncated",
            "channel",
            "0/U",
            TruncateAfter("duration    0.1;"),
            Any,
            "U",
        ),
        b("U missing", "channel", "0/U", Remove, NotApplicable, "0/U"),
        b(
            "U internalField too short",
            "channel",
            "0/U",
            Replace(
                "internalField   uniform (0 0 0);",
                "internalField   nonuniform List<vector> 2((0 0 0) (1 0 0));",
            ),
            Of("internalField"),
            "internalField",
        ),
        b(
            "U internalField count disagrees with list",
            "channel",
            "0/U",
            Replace(
                "internalField   uniform (0 0 0);",
                "internalField   nonuniform List<vector> 3((0 0 0) (1 0 0));",
            ),
            Of("internalField"),
            "count prefix 3",
        ),
        b(
            "U fixedValue without value",
            "channel",
            "0/U",
            Replace("type            slip;", "type            fixedValue;"),
            Of("{\n        type            fixedValue"),
            "value",
        ),
        b(
            "U unknown ramp function",
            "channel",
            "0/U",
            Replace("type        halfCosineRamp;", "type        halfSineRamp;"),
            Any,
            "halfSineRamp",
        ),
        b(
            "p unknown patch type at outlet",
            "channel",
            "0/p",
            Replace(
                "type            fixedValue;",
                "type            fancyOutlet;",
            ),
            Of("type            fancyOutlet"),
            "outlet/type",
        ),
        b(
            "p outlet value too long",
            "channel",
            "0/p",
            Replace(
                "value           uniform 0;",
                "value           nonuniform List<scalar> 3(0 0 0);",
            ),
            Of("value  "),
            "value",
        ),
        b("p missing", "channel", "0/p", Remove, NotApplicable, "0/p"),
        b(
            "blockMeshDict zero cells",
            "channel",
            "system/blockMeshDict",
            Replace("nx 6;", "nx 0;"),
            Any,
            "blocks",
        ),
        b(
            "blockMeshDict negative cells",
            "channel",
            "system/blockMeshDict",
            Replace("nx 6;", "nx -6;"),
            Any,
            "blocks",
        ),
        b(
            "blockMeshDict vertex index out of range",
            "channel",
            "system/blockMeshDict",
            Replace("hex (0 1 2 3 4 5 6 7)", "hex (0 1 2 3 4 5 6 9)"),
            Of("hex ("),
            "9",
        ),
        b(
            "blockMeshDict inverted block",
            "channel",
            "system/blockMeshDict",
            Replace("hex (0 1 2 3 4 5 6 7)", "hex (4 5 6 7 0 1 2 3)"),
            Of("hex ("),
            "block",
        ),
        b(
            "blockMeshDict unknown patch type",
            "channel",
            "system/blockMeshDict",
            Replace("type wall;", "type fancyWall;"),
            Of("fancyWall"),
            "fancyWall",
        ),
        b(
            "blockMeshDict patch face not on a block",
            "channel",
            "system/blockMeshDict",
            Replace("(1 2 6 5)", "(1 2 7 5)"),
            Of("(1 2 7 5)"),
            "outlet",
        ),
        b(
            "blockMeshDict truncated",
            "channel",
            "system/blockMeshDict",
            TruncateAfter("blocks\n(\n    hex"),
            Any,
            "blockMeshDict",
        ),
        b(
            "blockMeshDict undefined variable",
            "channel",
            "system/blockMeshDict",
            Replace("($nx $ny $nz)", "($nx $ny $nzz)"),
            Of("$nzz"),
            "nzz",
        ),
        b(
            "blockMeshDict missing",
            "channel",
            "system/blockMeshDict",
            Remove,
            NotApplicable,
            "blockMeshDict",
        ),
        // ----- obstacle: fbi's beamProperties, clamped beam -------------
        b(
            "beam E zero",
            "obstacle",
            "constant/beamProperties",
            Replace("E 1e9;", "E 0;"),
            Of("E 0;"),
            "material/E",
        ),
        b(
            "beam E negative",
            "obstacle",
            "constant/beamProperties",
            Replace("E 1e9;", "E -1e9;"),
            Of("E -1e9;"),
            "material/E",
        ),
        b(
            "beam rho zero",
            "obstacle",
            "constant/beamProperties",
            Replace("rho 1;", "rho 0;"),
            Of("rho 0;"),
            "rho",
        ),
        b(
            "beam radius zero",
            "obstacle",
            "constant/beamProperties",
            Replace("radius 0.01;", "radius 0;"),
            Of("radius 0;"),
            "radius",
        ),
        b(
            "beam radius negative",
            "obstacle",
            "constant/beamProperties",
            Replace("radius 0.01;", "radius -0.01;"),
            Of("radius -0.01;"),
            "radius",
        ),
        b(
            "interactionRadius negative",
            "contacting-fibres",
            "constant/beamProperties",
            Replace("interactionRadius 0.025;", "interactionRadius -0.025;"),
            Of("interactionRadius -0.025;"),
            "interactionRadius",
        ),
        b(
            "beam zero elements",
            "obstacle",
            "constant/beamProperties",
            Replace("elements $variables.beamElements;", "elements 0;"),
            Of("elements 0;"),
            "elements",
        ),
        b(
            "beam negative elements",
            "obstacle",
            "constant/beamProperties",
            Replace("elements $variables.beamElements;", "elements -8;"),
            Of("elements -8;"),
            "beams/obstacle/geometry/elements: expected a non-negative integer, found integer -8",
        ),
        b(
            "beam zero length",
            "obstacle",
            "constant/beamProperties",
            Replace("end (1.5 0.5 0.5)", "end (1.5 0 0.5)"),
            Of("end (1.5 0 0.5)"),
            "geometry",
        ),
        b(
            "beam unknown element",
            "obstacle",
            "constant/beamProperties",
            Replace("element     TF;", "element     XY;"),
            Of("element     XY;"),
            "XY",
        ),
        b(
            "beam unknown keyword",
            "obstacle",
            "constant/beamProperties",
            Replace("material    {", "materail    {"),
            Of("materail"),
            "materail",
        ),
        b(
            "beam unknown keyword in material",
            "obstacle",
            "constant/beamProperties",
            Replace("E 1e9;", "EE 1e9;"),
            Of("EE 1e9;"),
            "EE",
        ),
        b(
            "beam unknown geometry type",
            "obstacle",
            "constant/beamProperties",
            Replace("type line;", "type spline;"),
            Of("type spline;"),
            "beams/obstacle/geometry/type: unknown choice 'spline'",
        ),
        b(
            "beam dirichlet node out of range",
            "obstacle",
            "constant/beamProperties",
            Replace(
                "rigidRotation { centre (1.5 0 0.5); axis (0 1 0); omega 0; }",
                "dirichlet   ( { node 99; dofs (clamp); } );",
            ),
            Of("node 99;"),
            "dirichlet",
        ),
        b(
            "beam dirichlet unknown dof",
            "obstacle",
            "constant/beamProperties",
            Replace(
                "rigidRotation { centre (1.5 0 0.5); axis (0 1 0); omega 0; }",
                "dirichlet   ( { node start; dofs (clampp); } );",
            ),
            Of("clampp"),
            "clampp",
        ),
        b(
            "beam monitor of an unknown beam",
            "obstacle",
            "constant/beamProperties",
            Replace("tip { beam obstacle;", "tip { beam obstacel;"),
            Of("obstacel"),
            "obstacel",
        ),
        b(
            "beam monitor node out of range",
            "obstacle",
            "constant/beamProperties",
            Replace(
                "node end; quantity position;",
                "node 42; quantity position;",
            ),
            Of("node 42;"),
            "42",
        ),
        b(
            "beam static zero steps",
            "obstacle",
            "constant/beamProperties",
            Replace(
                "analysis    { type dynamic; dt 0.001; endTime 0.5; }",
                "analysis    { type static; steps 0; }",
            ),
            Of("steps 0;"),
            "steps",
        ),
        b(
            "coupling penalty zero",
            "obstacle",
            "constant/beamProperties",
            Replace("penalty     1e4;", "penalty     0;"),
            Of("penalty     0;"),
            "penalty",
        ),
        b(
            "coupling penalty negative",
            "obstacle",
            "constant/beamProperties",
            Replace("penalty     1e4;", "penalty     -1e4;"),
            Of("penalty     -1e4;"),
            "penalty",
        ),
        b(
            "coupling unknown keyword",
            "obstacle",
            "constant/beamProperties",
            Replace("penalty     1e4;", "pennalty     1e4;"),
            Of("pennalty"),
            "pennalty",
        ),
        b(
            "coupling unknown algorithm",
            "obstacle",
            "constant/beamProperties",
            Replace("algorithm   beamToFluid;", "algorithm   monolithic;"),
            Of("monolithic"),
            "monolithic",
        ),
        b(
            "coupling zero gauss points",
            "obstacle",
            "constant/beamProperties",
            Replace("gaussPoints 6;", "gaussPoints 0;"),
            Of("gaussPoints 0;"),
            "gaussPoints",
        ),
        // ----- cylinder-box: the crossSection coupling model ------------
        b(
            "crossSection with radius 0",
            "cylinder-box",
            "constant/beamProperties",
            Replace("radius 0.05;", "radius 0;"),
            Of("model       crossSection;"),
            "beam 'cylinder' has 0",
        ),
        b(
            "crossSection with fluidToBeam",
            "cylinder-box",
            "constant/beamProperties",
            Replace("algorithm   beamToFluid;", "algorithm   fluidToBeam;"),
            Of("model       crossSection;"),
            "beam 'cylinder' is coupled with fluidToBeam",
        ),
        b(
            "crossSection with two section points",
            "cylinder-box",
            "constant/beamProperties",
            Replace("sectionPoints 16;", "sectionPoints 2;"),
            Of("sectionPoints 2;"),
            "sectionPoints",
        ),
        b(
            "coupling model misspelt",
            "cylinder-box",
            "constant/beamProperties",
            Replace("model       crossSection;", "model       crossSecton;"),
            Of("crossSecton"),
            "crossSection",
        ),
        b(
            "coupling dictionary missing",
            "obstacle",
            "constant/beamProperties",
            Replace("coupling\n{", "couplingX\n{"),
            Of("couplingX"),
            "couplingX",
        ),
        b(
            "beamProperties truncated",
            "obstacle",
            "constant/beamProperties",
            TruncateAfter("section     { radius"),
            Any,
            "beamProperties",
        ),
        b(
            "beamProperties empty",
            "obstacle",
            "constant/beamProperties",
            Write(""),
            NotApplicable,
            "beams",
        ),
        // ----- obstacle: system/caseSize, #included by blockMeshDict and
        // beamProperties: the included file, its line, its entry.
        b(
            "caseSize missing semicolon (syntax error in an included file)",
            "obstacle",
            "system/caseSize",
            Replace("ny 2;", "ny 2 }"),
            Of("ny 2 }"),
            "ny: expected ';' after entry 'ny'",
        ),
        b(
            "caseSize unterminated string (syntax error in an included file)",
            "obstacle",
            "system/caseSize",
            Replace("nz 2;", "nz \"2;"),
            Of("nz \"2;"),
            "nz: unterminated string",
        ),
        // ----- fiber: free dynamic fibre --------------------------------
        b(
            "fibre area zero",
            "fiber",
            "constant/beamProperties",
            Replace("area 0.166;", "area 0;"),
            Of("area 0;"),
            "area",
        ),
        b(
            "fibre inertia negative",
            "fiber",
            "constant/beamProperties",
            Replace("i2 2.19e-3;", "i2 -2.19e-3;"),
            Of("i2 -2.19e-3;"),
            "i2",
        ),
        b(
            "fibre rho negative",
            "fiber",
            "constant/beamProperties",
            Replace("rho 1;", "rho -1;"),
            Of("rho -1;"),
            "rho",
        ),
        b(
            "fibre dt zero",
            "fiber",
            "constant/beamProperties",
            Replace("dt 0.01;", "dt 0;"),
            Of("dt 0;"),
            "dt",
        ),
        b(
            "fibre dt negative",
            "fiber",
            "constant/beamProperties",
            Replace("dt 0.01;", "dt -0.01;"),
            Of("dt -0.01;"),
            "dt",
        ),
        b(
            "fibre dt differs from deltaT",
            "fiber",
            "constant/beamProperties",
            Replace("dt 0.01;", "dt 0.02;"),
            NotApplicable,
            "deltaT",
        ),
        b(
            "fibre relaxation zero",
            "fiber",
            "constant/beamProperties",
            Replace("relaxation      0.5;", "relaxation      0;"),
            Of("relaxation      0;"),
            "relaxation",
        ),
        b(
            "fibre maxIterations zero",
            "fiber",
            "constant/beamProperties",
            Replace("maxIterations   20;", "maxIterations   0;"),
            Of("maxIterations   0;"),
            "maxIterations",
        ),
        b(
            "fibre tolerance negative",
            "fiber",
            "constant/beamProperties",
            Replace("tolerance       1e-8;", "tolerance       -1e-8;"),
            Of("tolerance       -1e-8;"),
            "tolerance",
        ),
        b(
            "fibre aitken not a switch",
            "fiber",
            "constant/beamProperties",
            Replace("aitken          on;", "aitken          maybe;"),
            Of("maybe"),
            "aitken",
        ),
        b(
            "fibre position a scalar",
            "fiber",
            "constant/beamProperties",
            Replace("start (1.5 0.25 0.5);", "start 1.5;"),
            Of("start 1.5;"),
            "beams/fibre/geometry/start: expected a list",
        ),
        b(
            "fibre position with two components",
            "fiber",
            "constant/beamProperties",
            Replace("start (1.5 0.25 0.5);", "start (1.5 0.25);"),
            Of("start (1.5 0.25);"),
            "beams/fibre/geometry/start: expected a list of 3 values, found 2",
        ),
        b(
            "fibre geometry end with two components (multi-line geometry)",
            "fiber",
            "constant/beamProperties",
            Replace("geometry    { type line; start (1.5 0.25 0.5); end (1.5 0.75 0.5); elements 8; }", "geometry\n        {\n            type     line;\n            start    (1.5 0.25 0.5);\n            end      (1.5 0.75);\n            elements 8;\n        }"),
            Of("end      (1.5 0.75);"),
            "beams/fibre/geometry/end: expected a list of 3 values, found 2",
        ),
        b(
            "fibre geometry misspelt keyword (multi-line geometry)",
            "fiber",
            "constant/beamProperties",
            Replace("geometry    { type line; start (1.5 0.25 0.5); end (1.5 0.75 0.5); elements 8; }", "geometry\n        {\n            type     line;\n            start    (1.5 0.25 0.5);\n            end      (1.5 0.75 0.5);\n            elemnts 8;\n        }"),
            Of("elemnts 8;"),
            "beams/fibre/geometry/elemnts: unknown keyword 'elemnts'; did you mean 'elements'?",
        ),
        b(
            "fibre geometry elements a word (multi-line geometry)",
            "fiber",
            "constant/beamProperties",
            Replace("geometry    { type line; start (1.5 0.25 0.5); end (1.5 0.75 0.5); elements 8; }", "geometry\n        {\n            type     line;\n            start    (1.5 0.25 0.5);\n            end      (1.5 0.75 0.5);\n            elements eight;\n        }"),
            Of("elements eight;"),
            "beams/fibre/geometry/elements: expected an integer, found word 'eight'",
        ),
        b(
            "fibre geometry without end",
            "fiber",
            "constant/beamProperties",
            Replace(" end (1.5 0.75 0.5);", ""),
            Of("geometry"),
            "beams/fibre/geometry: missing keyword 'end'",
        ),
        b(
            "fibre analysis dt a word",
            "fiber",
            "constant/beamProperties",
            Replace("dt 0.01;", "dt small;"),
            Of("dt small;"),
            "analysis/dt: expected a number, found word 'small'",
        ),
        b(
            "fibre point load with two components",
            "fiber",
            "constant/beamProperties",
            Replace(
                "section     { area 0.166;",
                "loads       ( { type pointForce; node end; force (0 1); } );\n        section     { area 0.166;",
            ),
            Of("loads"),
            "beams/fibre/loads/0/force: expected a list of 3 values, found 2",
        ),
        b(
            "fibre E infinite",
            "fiber",
            "constant/beamProperties",
            Replace("E 1e3;", "E 1e999;"),
            Of("E 1e999;"),
            "E",
        ),
        // ----- suspension: the fibre generator ------------------------
        b(
            "suspension count zero",
            "suspension",
            "constant/beamProperties",
            Replace("count       $variables.fibres;", "count       0;"),
            Of("count       0;"),
            "beams/fibres/geometry/count: must be >= 1",
        ),
        b(
            "suspension region min above max",
            "suspension",
            "constant/beamProperties",
            Replace("min (0.25 0.1 0.1)", "min (2.5 0.1 0.1)"),
            Of("region"),
            "beams/fibres/geometry/region: min [2.5, 0.1, 0.1] must lie below max",
        ),
        b(
            "suspension aligned without a direction",
            "suspension",
            "constant/beamProperties",
            Replace("orientation random;", "orientation aligned;"),
            Any,
            "beams/fibres/geometry/direction: required with 'orientation aligned'",
        ),
        b(
            "suspension orientation misspelt",
            "suspension",
            "constant/beamProperties",
            Replace("orientation random;", "orientaton random;"),
            Any,
            "did you mean 'orientation'",
        ),
        b(
            "suspension more fibres than the region holds",
            "suspension",
            "constant/beamProperties",
            Replace("count       $variables.fibres;", "count       1000000;"),
            Of("count       1000000;"),
            "beams/fibres/geometry/count: fibre volume fraction",
        ),
    ]
}

/// The case copy shrunk to a few cells and steps, so that an error that is
/// not detected costs a short run instead of the full case.
fn shrink(case: &str, dir: &Path) {
    let (mesh_from, mesh_to, end_from, end_to) = match case {
        "channel" => (
            "nx 24;  ny 8;  nz 8;",
            "nx 6;  ny 2;  nz 2;",
            "endTime         1;",
            "endTime         0.003;",
        ),
        "obstacle" => (
            "nx 24;  ny 8;  nz 8;",
            "nx 6;  ny 2;  nz 2;",
            "endTime         0.5;",
            "endTime         0.003;",
        ),
        "fiber" => (
            "nx 24;  ny 1;  nz 1;",
            "nx 6;  ny 1;  nz 1;",
            "endTime         1;",
            "endTime         0.03;",
        ),
        "cylinder-box" => (
            "nx 24;  ny 12;",
            "nx 6;  ny 3;",
            "endTime         1;",
            "endTime         1;",
        ),
        "contacting-fibres" => (
            "nx 24;  ny 8;  nz 8;",
            "nx 6;  ny 2;  nz 2;",
            "endTime         1;",
            "endTime         0.03;",
        ),
        "suspension" => (
            "nx 24;  ny 8;  nz 8;  fibres 100;",
            "nx 6;  ny 2;  nz 2;  fibres 10;",
            "endTime         0.5;",
            "endTime         0.003;",
        ),
        other => panic!("no shrink rule for {other}"),
    };
    // The obstacle's, the cylinder box's and the suspension's resolution
    // lives in system/caseSize.
    let mesh_file = if matches!(case, "obstacle" | "cylinder-box" | "suspension") {
        "system/caseSize"
    } else {
        "system/blockMeshDict"
    };
    replace(&dir.join(mesh_file), mesh_from, mesh_to);
    replace(&dir.join("system/controlDict"), end_from, end_to);
}

fn replace(file: &Path, from: &str, to: &str) {
    let text = std::fs::read_to_string(file).unwrap_or_else(|e| panic!("{}: {e}", file.display()));
    assert!(
        text.contains(from),
        "{}: '{from}' not found (did the case change?)",
        file.display()
    );
    std::fs::write(file, text.replacen(from, to, 1)).unwrap();
}

fn apply(file: &Path, edit: &Edit) {
    match edit {
        Replace(from, to) => replace(file, from, to),
        TruncateAfter(t) => {
            let text = std::fs::read_to_string(file).unwrap();
            let k = text
                .find(t)
                .unwrap_or_else(|| panic!("{}: '{t}' not found", file.display()));
            std::fs::write(file, &text[..k + t.len()]).unwrap();
        }
        Remove => std::fs::remove_file(file).unwrap(),
        Write(t) => std::fs::write(file, t).unwrap(),
    }
}

fn line_of(file: &Path, needle: &str) -> usize {
    let text = std::fs::read_to_string(file).unwrap();
    let k = text
        .find(needle)
        .unwrap_or_else(|| panic!("{}: '{needle}' not found", file.display()));
    text[..k].matches('\n').count() + 1
}

/// Runs `fbi run CASE`; (exit success, stderr), or None after `limit`.
fn run(case: &Path, limit: Duration) -> Option<(bool, String)> {
    let err = case.with_extension("stderr");
    let mut child = Command::new(common::fbi_bin())
        .arg("run")
        .arg(case)
        .stdout(Stdio::null())
        .stderr(std::fs::File::create(&err).unwrap())
        .spawn()
        .expect("start fbi");
    let status = common::try_wait_bounded(&mut child, limit)?;
    Some((
        status.success(),
        std::fs::read_to_string(&err).unwrap_or_default(),
    ))
}

fn base(case: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("foam-cases")
        .join(case)
}

/// One case of the table: None when it behaves, else what is wrong.
fn check(b: &Bad) -> Option<String> {
    let (_tmp, dir) = common::copy_case(&base(b.case));
    shrink(b.case, &dir);
    let file = dir.join(b.file);
    apply(&file, &b.edit);
    let Some((ok, stderr)) = run(&dir, Duration::from_secs(60)) else {
        return Some("still running after 60 s (the error is not detected)".into());
    };
    let stderr = stderr.replace(&format!("{}/", dir.display()), "");
    let mut wrong = Vec::new();
    if ok {
        wrong.push("exit status 0".to_string());
    }
    if stderr.contains("panicked") {
        wrong.push("panicked".into());
    }
    let fname = Path::new(b.file).file_name().unwrap().to_str().unwrap();
    if !stderr.contains(fname) {
        wrong.push(format!("does not name the file {fname}"));
    }
    match b.line {
        Of(needle) => {
            let n = line_of(&file, needle);
            if !stderr.contains(&format!("{fname}:{n}:")) {
                wrong.push(format!("does not name line {n} ({fname}:{n}:)"));
            }
        }
        Any => {
            let has = stderr.match_indices(&format!("{fname}:")).any(|(k, m)| {
                let rest = &stderr[k + m.len()..];
                let digits: String = rest.chars().take_while(|c| c.is_ascii_digit()).collect();
                !digits.is_empty() && digits != "0" && rest[digits.len()..].starts_with(':')
            });
            if !has {
                wrong.push(format!("does not name a line ({fname}:N: with N >= 1)"));
            }
        }
        NotApplicable => {}
    }
    if !stderr.contains(b.entry) {
        wrong.push(format!("does not name '{}'", b.entry));
    }
    (!wrong.is_empty()).then(|| format!("{}\n      stderr: {}", wrong.join("; "), stderr.trim()))
}

fn run_table(case: &str) {
    let bad: Vec<Bad> = table().into_iter().filter(|b| b.case == case).collect();
    assert!(!bad.is_empty());
    let failures: Vec<String> = bad
        .iter()
        .filter_map(|b| check(b).map(|w| format!("  [{}] {}: {w}", b.case, b.name)))
        .collect();
    assert!(
        failures.is_empty(),
        "{} of {} bad inputs are not reported properly:\n{}",
        failures.len(),
        bad.len(),
        failures.join("\n")
    );
}

#[test]
fn bad_channel_inputs_are_located_errors() {
    run_table("channel");
}

#[test]
fn bad_obstacle_inputs_are_located_errors() {
    run_table("obstacle");
}

#[test]
fn bad_cylinder_box_inputs_are_located_errors() {
    run_table("cylinder-box");
}

#[test]
fn bad_fiber_inputs_are_located_errors() {
    run_table("fiber");
}

#[test]
fn bad_contacting_fibres_inputs_are_located_errors() {
    run_table("contacting-fibres");
}

#[test]
fn bad_suspension_inputs_are_located_errors() {
    run_table("suspension");
}

/// The shrunk, unbroken cases run: the table's failures come from the break.
#[test]
fn unbroken_shrunk_cases_run() {
    for case in ["channel", "obstacle", "fiber", "cylinder-box", "contacting-fibres", "suspension"] {
        let (_tmp, dir) = common::copy_case(&base(case));
        shrink(case, &dir);
        let (ok, stderr) = run(&dir, Duration::from_secs(120)).expect("finishes");
        assert!(ok, "{case}: {stderr}");
    }
}
