//! `fbi verify fibre-shear`: one stiff free fibre turning in simple shear.
//!
//! Problem: the channel mesh of `foam-cases/fiber` (3 x 1 x 1, 24 x 1 x 1
//! cells) with the flow prescribed, not solved: u = (gamma_dot (y - 1/2),
//! 0, 0), gamma_dot = 1 (trilinear interpolation is exact for it on any
//! mesh). A free, stiff torsion-free fibre (length 0.4, radius 0.005, 8
//! elements, E = 1e12, rho = 1) lies in the shear plane z = 1/2 through the
//! centre (1.5, 0.5, 0.5) at phi_0 = 60 degrees to the flow; fluidToBeam
//! with eps = 10, dt = 0.01 to t = 3 (generalized-alpha rhoInf 0.5 damps
//! the stiff fibre's axial modes). The penalty acts as a drag coefficient
//! here: eps L^4 / EI = 5e-4 keeps the fibre straight (eps = 1e4 with E =
//! 1e7 bends and stretches it with the flow), and rho A / eps = 8e-6 keeps
//! its lag far below 1 / gamma_dot.
//!
//! Reference: the penalty pulls every centreline point toward the local
//! fluid velocity with the same weight in every direction (the line model
//! has no section and no drag anisotropy), so a rigid fibre turns like a
//! material line held straight: torque balance gives dphi/dt = -gamma_dot
//! sin^2 phi, i.e. cot phi(t) = cot phi_0 + gamma_dot t. That is Jeffery's
//! orbit in the slender-body limit r_e -> infinity (period T = 2 pi /
//! gamma_dot (r_e + 1/r_e) -> infinity: the fibre turns toward the flow
//! and stays aligned). Checked: |phi - phi_ref| over the run below 1e-2 rad
//! (the time step, the lag and the fibre's bending keep it from 0), the
//! centre at rest, the length kept. Measured: 3.8e-3 rad at dt = 0.01 and
//! 1.9e-3 at dt = 0.005 (to t = 0.5, the same case run by `fbi run`): the
//! error is the time step's, first order (the beam force acts at the end
//! of the step). Reported beside it: the angle Jeffery's
//! equation gives for the fibre's finite aspect ratio (r_e = L / 2R = 40,
//! and Cox's effective 0.7 r_e), which the line model cannot represent:
//! their difference to the limit is what the model leaves out.

use anyhow::Context;
use serde::Serialize;

use crate::beam::NodeRef;
use crate::report::{Check, Report};
use crate::verify::cases::edited_copy;

use super::fiber_case;

const GAMMA_DOT: f64 = 1.0;
const PHI0_DEG: f64 = 60.0;
const LENGTH: f64 = 0.4;
const RADIUS: f64 = 0.005;
const END_TIME: f64 = 3.0;

/// One sample of the fibre's angle.
#[derive(Clone, Debug, Serialize)]
pub struct AngleSample {
    pub t: f64,
    /// Angle of the end-to-end vector to the flow direction (rad).
    pub phi: f64,
    /// Slender-body limit: arccot(cot phi_0 + gamma_dot t).
    pub phi_slender: f64,
    /// Jeffery's orbit for r_e = L / 2R and for Cox's 0.7 L / 2R.
    pub phi_jeffery: f64,
    pub phi_jeffery_cox: f64,
}

/// Jeffery's dphi/dt for aspect ratio `re` (shear plane, phi from the flow).
fn jeffery_rate(phi: f64, re: f64) -> f64 {
    let (s, c) = phi.sin_cos();
    -GAMMA_DOT * (re * re * s * s + c * c) / (re * re + 1.0)
}

/// phi(t) of Jeffery's equation by RK4 from phi_0 with `n` steps to `t`.
fn jeffery_angle(phi0: f64, re: f64, t: f64, n: usize) -> f64 {
    let h = t / n as f64;
    let mut p = phi0;
    for _ in 0..n {
        let k1 = jeffery_rate(p, re);
        let k2 = jeffery_rate(p + 0.5 * h * k1, re);
        let k3 = jeffery_rate(p + 0.5 * h * k2, re);
        let k4 = jeffery_rate(p + h * k3, re);
        p += h / 6.0 * (k1 + 2.0 * k2 + 2.0 * k3 + k4);
    }
    p
}

/// `fbi verify fibre-shear`.
pub fn fibre_shear() -> anyhow::Result<Report> {
    let phi0 = PHI0_DEG.to_radians();
    let (c, s) = (0.5 * LENGTH * phi0.cos(), 0.5 * LENGTH * phi0.sin());
    let geometry = format!(
        "geometry    {{ type line; start ({} {} 0.5); end ({} {} 0.5); elements 8; }}",
        1.5 - c,
        0.5 - s,
        1.5 + c,
        0.5 + s
    );
    let props = "constant/beamProperties";
    let control = "system/controlDict";
    let case = edited_copy(
        &fiber_case(),
        "verify-fibre-shear",
        &[
            (props, "geometry    { type line; start (1.5 0.25 0.5); end (1.5 0.75 0.5); elements 8; }", &geometry),
            (props, "material    { E 1e3; rho 1; }", "material    { E 1e12; rho 1; }"),
            (
                props,
                "section     { area 0.166; i2 2.19e-3; i3 2.19e-3; it 4.38e-3; }",
                &format!("section     {{ radius {RADIUS}; }}\n        "),
            ),
            (props, "penalty         100;", "penalty         10;"),
            (props, "analysis    { type dynamic; dt 0.01; endTime 1; }", "analysis    { type dynamic; dt 0.01; endTime 3; rhoInf 0.5; }"),
            (
                props,
                "coupling\n{",
                &format!("fluid {{ type prescribed; velocity (\"{GAMMA_DOT}*(y-0.5)\" \"0\" \"0\"); }}\n\ncoupling\n{{"),
            ),
            (control, "endTime         1;", "endTime         3;"),
        ],
    )?;
    let scene = crate::run::build_scene(&case, None);
    let _ = std::fs::remove_dir_all(&case);
    let mut scene = scene?;
    let (Some(f), Some(b), Some(cp)) = (
        scene.flow.as_mut(),
        scene.beams.as_mut(),
        scene.coupling.as_mut(),
    ) else {
        anyhow::bail!("fibre-shear: expected a prescribed-flow scene");
    };
    let dt = 0.01;
    let n = (END_TIME / dt).round() as usize;
    let last = b.model.system.beam(0).nodes.len() - 1;
    let ends = |sys: &crate::beam::BeamSystem| {
        let a = sys.node_position(NodeRef { beam: 0, node: 0 });
        let z = sys.node_position(NodeRef {
            beam: 0,
            node: last,
        });
        (a, z)
    };
    let re = LENGTH / (2.0 * RADIUS);
    let mut samples = Vec::new();
    let (mut worst, mut centre_drift, mut length_change) = (0.0f64, 0.0f64, 0.0f64);
    let mut all_converged = true;
    for k in 1..=n {
        let r = cp
            .algorithm
            .step_driven(&mut f.flow, &mut b.model, &mut cp.coupler, &cp.bins, dt)
            .with_context(|| format!("fibre-shear: step {k}"))?;
        all_converged &= r.converged;
        let t = k as f64 * dt;
        let (a, z) = ends(&b.model.system);
        let d = [z[0] - a[0], z[1] - a[1], z[2] - a[2]];
        let phi = d[1].atan2(d[0]);
        let phi_slender = (1.0 / (1.0 / phi0.tan() + GAMMA_DOT * t)).atan();
        worst = worst.max((phi - phi_slender).abs());
        let mid = [
            (a[0] + z[0]) / 2.0 - 1.5,
            (a[1] + z[1]) / 2.0 - 0.5,
            (a[2] + z[2]) / 2.0 - 0.5,
        ];
        centre_drift = centre_drift.max(mid.iter().map(|v| v * v).sum::<f64>().sqrt());
        length_change = length_change
            .max(((d.iter().map(|v| v * v).sum::<f64>()).sqrt() - LENGTH).abs() / LENGTH);
        if k % 25 == 0 {
            samples.push(AngleSample {
                t,
                phi,
                phi_slender,
                phi_jeffery: jeffery_angle(phi0, re, t, 1000),
                phi_jeffery_cox: jeffery_angle(phi0, 0.7 * re, t, 1000),
            });
        }
    }
    let end = samples.last().context("fibre-shear: no samples")?.clone();
    let mut r = Report::new("fibre-shear");
    r.check(Check::at_most(
        "max |phi - arccot(cot phi_0 + gamma_dot t)| over the run (rad)",
        worst,
        1e-2,
    ))
    .check(Check::at_most(
        "centre drift / L",
        centre_drift / LENGTH,
        1e-3,
    ))
    .check(Check::at_most(
        "max |end-to-end length / L - 1|",
        length_change,
        1e-3,
    ))
    .check(Check::at_least(
        "fixed points converged (1 = all steps)",
        f64::from(u8::from(all_converged)),
        1.0,
    ));
    r.detail("gamma_dot", GAMMA_DOT)
        .detail("phi0_deg", PHI0_DEG)
        .detail("aspect_ratio", re)
        .detail("jeffery_period", 2.0 * std::f64::consts::PI / GAMMA_DOT * (re + 1.0 / re))
        .detail("jeffery_period_cox", 2.0 * std::f64::consts::PI / GAMMA_DOT * (0.7 * re + 1.0 / (0.7 * re)))
        .detail("phi_end_deg", end.phi.to_degrees())
        .detail("phi_slender_end_deg", end.phi_slender.to_degrees())
        .detail("phi_jeffery_end_deg", end.phi_jeffery.to_degrees())
        .detail("phi_jeffery_cox_end_deg", end.phi_jeffery_cox.to_degrees())
        .detail(
            "model",
            "line coupling: isotropic penalty drag, so the fibre follows the slender-body limit of Jeffery's orbit; \
             the finite-aspect-ratio orbit differs by phi_jeffery - phi_slender",
        )
        .detail("samples", &samples);
    Ok(r)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn jeffery_tends_to_the_slender_limit_and_keeps_its_period() {
        let phi0 = 1.0f64;
        let slender = (1.0 / (1.0 / phi0.tan() + 2.0)).atan();
        assert!((jeffery_angle(phi0, 1e4, 2.0, 2000) - slender).abs() < 1e-6);
        // One period T = 2 pi (r_e + 1/r_e) turns phi by -2 pi (half of it
        // turns the fibre end over end, p to -p).
        let re = 3.0;
        let t = 2.0 * std::f64::consts::PI * (re + 1.0 / re);
        let turned = jeffery_angle(phi0, re, t, 20000) - phi0;
        assert!((turned + 2.0 * std::f64::consts::PI).abs() < 1e-8, "{turned}");
    }
}
