//! `fbi verify beam-dynamics`: Simo & Vu-Quoc's right-angle cantilever.
//!
//! Problem: an L-frame of two legs of length 10 (SR elements), clamped at one
//! end, hit at the elbow by an out-of-plane triangular force pulse
//! ([`rightangle_study`]); and its small-amplitude natural frequencies
//! ([`rightangle_modes_study`]).
//! Reference: an independent linear frame FE for the frequencies; Le, Battini
//! & Hjiaj (2012) Fig. 3 and the Exudyn geometrically exact code for the
//! extrema of the pulse response ([`LE2012_TIP`], [`EXUDYN_TIP_MAX`], ...).
//! Checked: the frequencies, the extrema and their times, and energy
//! conservation after the pulse, as listed at [`verify_dynamics`]; why the
//! beams.md curve is reported but not checked is explained there too.

use serde::Serialize;

use crate::beam::cases::*;
use crate::beam::linear_frame::{generalized_frequencies, LinearFrame, Member};
use crate::beam::system::*;
use crate::function::TimeFunction;
use crate::beam::BeamError;
use crate::report::{Check, Report};

/// Extrema over 0 <= t <= 30 of the out-of-plane displacement of the
/// right-angle cantilever read from Fig. 3 of Le, Battini & Hjiaj (2012),
/// "Dynamics of 3D beam elements in a corotational context", Finite Elem.
/// Anal. Des. 61, 97-111 (as transcribed in a third-party verification
/// code): (max, min) at the free tip and at the elbow.
pub const LE2012_TIP: (f64, f64) = (8.2, -9.7);
pub const LE2012_ELBOW: (f64, f64) = (6.2, -4.0);
/// An independent geometrically exact beam code (Exudyn,
/// ObjectBeamGeometricallyExact, Lie-group generalized-alpha with
/// rho_inf = 1), 40 elements per leg, dt = 0.005, as stated in its example
/// file: (time, value) of the first tip maximum, the first tip minimum and
/// the first elbow minimum.
pub const EXUDYN_TIP_MAX: (f64, f64) = (7.44, 8.25);
pub const EXUDYN_TIP_MIN: (f64, f64) = (15.87, -9.73);
pub const EXUDYN_ELBOW_MIN: (f64, f64) = (10.87, -4.06);
/// The same code with our refined discretisation (10 elements per leg,
/// dt = 0.05), also stated in its example file: tip max, tip min, elbow
/// min as (time, value).
pub const EXUDYN_10_PER_LEG: [(f64, f64); 3] = [(7.40, 8.24), (15.85, -9.75), (10.85, -4.07)];
/// The digitised curve of `docs/references.md` (right-angle cantilever), labelled
/// "elbow" there: (time, value). Its amplitudes and its double hump near
/// t = 23..26 are those of the free tip (see [`verify_dynamics`]).
pub const BEAMS_MD_RIGHT_ANGLE: [(f64, f64); 4] =
    [(6.6, 8.3), (14.5, -9.2), (22.7, 6.8), (25.8, 7.5)];

#[derive(Clone, Debug, Serialize)]
pub struct RightAngleRun {
    pub elements_per_leg: usize,
    pub dt: f64,
    /// (time, elbow z, tip z).
    pub history: Vec<(f64, f64, f64)>,
    /// Total energy after the pulse (t > 2): (min, max).
    pub energy_after_pulse: (f64, f64),
    pub newton_iterations: usize,
}

impl RightAngleRun {
    fn column(&self, col: usize) -> impl Iterator<Item = (f64, f64)> + '_ {
        self.history
            .iter()
            .map(move |h| (h.0, if col == 1 { h.1 } else { h.2 }))
    }

    /// (time, value) of the extremum of column `col` (1 elbow, 2 tip) in (a, b).
    pub fn extremum(&self, col: usize, a: f64, b: f64, max: bool) -> (f64, f64) {
        self.column(col).filter(|h| h.0 > a && h.0 < b).fold(
            (f64::NAN, if max { f64::MIN } else { f64::MAX }),
            |acc, (t, v)| {
                if (max && v > acc.1) || (!max && v < acc.1) {
                    (t, v)
                } else {
                    acc
                }
            },
        )
    }

    /// All local extrema (time, value) of column `col` with |value| >= `min_abs`.
    pub fn local_extrema(&self, col: usize, min_abs: f64) -> Vec<(f64, f64)> {
        let h: Vec<(f64, f64)> = self.column(col).collect();
        h.windows(3)
            .filter(|w| (w[1].1 - w[0].1) * (w[2].1 - w[1].1) < 0.0 && w[1].1.abs() >= min_abs)
            .map(|w| w[1])
            .collect()
    }
}

/// Section data of Simo & Vu-Quoc's right-angle cantilever: EA = GA = 1e6,
/// EI = GJ = 1e3, rho A = 1, rho I = (20, 10, 10) with the polar moment
/// first (about the beam axis, the sum of the two bending moments 10 + 10).
pub fn rightangle_props() -> SectionProps {
    SectionProps {
        ea: 1e6,
        ga: [1e6; 2],
        git: 1e3,
        ei: [1e3; 2],
        rho_a: 1.0,
        rho_i: [20.0, 10.0, 10.0],
    }
}

/// The L-frame: leg 1 from the origin along x (clamped at the origin), leg 2
/// from the elbow (10, 0, 0) along y, rigidly joined; `n` SR elements per
/// leg. Returns the system (clamp set, no loads), the elbow and the tip.
pub fn rightangle_system(
    n: usize,
    p: SectionProps,
) -> Result<(BeamSystem, NodeRef, NodeRef), BeamError> {
    let leg = |name: &str, a, b| BeamSpec {
        name: name.into(),
        element: ElementType::SimoReissner,
        props: p,
        nodes: line_nodes(a, b, n),
        triads: None,
    };
    let specs = [
        leg("leg1", [0.0; 3], [10.0, 0.0, 0.0]),
        leg("leg2", [10.0, 0.0, 0.0], [10.0, 10.0, 0.0]),
    ];
    let elbow = NodeRef { beam: 0, node: n };
    let tipn = NodeRef { beam: 1, node: n };
    let mut sys = BeamSystem::new(
        &specs,
        &[Joint {
            a: elbow,
            b: NodeRef { beam: 1, node: 0 },
            kind: JointKind::Rigid,
        }],
    )?;
    let c = Conditions {
        prescribed: clamp(&sys, NodeRef { beam: 0, node: 0 }, false),
        ..Default::default()
    };
    sys.set_conditions(c);
    Ok((sys, elbow, tipn))
}

/// Simo & Vu-Quoc's right-angle cantilever ([`rightangle_system`]) under an
/// out-of-plane (+z) force at the elbow, a triangular pulse
/// 0 -> 50 (t = 1) -> 0 (t = 2), run to `t_end` with step `dt`.
pub fn rightangle_study(n: usize, dt: f64, t_end: f64) -> Result<RightAngleRun, BeamError> {
    rightangle_study_with(n, dt, t_end, rightangle_props())
}

/// [`rightangle_study`] with other section data (e.g. another reading of rho I).
pub fn rightangle_study_with(
    n: usize,
    dt: f64,
    t_end: f64,
    p: SectionProps,
) -> Result<RightAngleRun, BeamError> {
    let (mut sys, elbow, tipn) = rightangle_system(n, p)?;
    let pulse = TimeFunction::table(vec![(0.0, 0.0), (1.0, 50.0), (2.0, 0.0)]).expect("increasing times");
    let mut c = sys.conditions().clone();
    c.point_forces.push(PointForce {
        node: sys.beam(elbow.beam).nodes[elbow.node],
        force: [0.0, 0.0, 1.0],
        f: pulse,
    });
    sys.set_conditions(c);
    sys.initialize_accelerations()?;
    let mut run = RightAngleRun {
        elements_per_leg: n,
        dt,
        history: vec![(0.0, 0.0, 0.0)],
        energy_after_pulse: (f64::MAX, f64::MIN),
        newton_iterations: 0,
    };
    for _ in 0..(t_end / dt).round() as usize {
        run.newton_iterations += sys.step(dt)?.iterations;
        let t = sys.state().time;
        run.history
            .push((t, sys.node_position(elbow)[2], sys.node_position(tipn)[2]));
        if t > 2.0 + 1e-9 {
            let e = sys.kinetic_energy(sys.state()) + sys.strain_energy(sys.state());
            run.energy_after_pulse = (
                run.energy_after_pulse.0.min(e),
                run.energy_after_pulse.1.max(e),
            );
        }
    }
    Ok(run)
}

/// Small-amplitude natural frequencies (rad/s, ascending) of a system at
/// rest in its current state: the stiffness is the static tangent, the mass
/// the difference of the dynamic and static tangents divided by the
/// generalized-alpha factor c_acc (at rest the gyroscopic and velocity terms
/// of the rotational inertia vanish, so this is exactly the linearised mass:
/// the consistent centreline mass plus Lambda C_rho Lambda^T on the triads).
pub fn linearised_frequencies(sys: &BeamSystem) -> Result<Vec<f64>, BeamError> {
    let st = sys.state();
    let h = 1.0;
    let free: Vec<usize> = (0..sys.n_dofs()).filter(|&i| sys.is_free(i)).collect();
    let mut idx = vec![usize::MAX; sys.n_dofs()];
    for (k, &i) in free.iter().enumerate() {
        idx[i] = k;
    }
    let dense = |trip: &[(usize, usize, f64)]| {
        let mut m = nalgebra::DMatrix::<f64>::zeros(free.len(), free.len());
        for &(i, j, v) in trip {
            if idx[i] != usize::MAX && idx[j] != usize::MAX {
                m[(idx[i], idx[j])] += v;
            }
        }
        m
    };
    let k = dense(&sys.assemble(st, st.time, None, None)?.tangent);
    let kd = dense(&sys.assemble(st, st.time, Some((st, h)), None)?.tangent);
    let m = (kd - &k) / sys.gen_alpha().c_acc(h);
    generalized_frequencies(&k, &m).ok_or_else(|| {
        BeamError::LinearSolver("linearised mass matrix is not positive definite".into())
    })
}

/// Frequencies of the L-frame: SR linearised vs the independent linear frame.
#[derive(Clone, Debug, Serialize)]
pub struct RightAngleModes {
    pub sr_elements_per_leg: usize,
    pub frame_elements_per_leg: usize,
    pub rho_i: [f64; 3],
    /// Lowest circular frequencies (rad/s).
    pub sr: Vec<f64>,
    pub frame: Vec<f64>,
    /// |sr - frame| / frame.
    pub rel_diff: Vec<f64>,
}

/// The lowest `count` frequencies of the L-frame from the linearised SR
/// assembly (`n_sr` elements per leg) and from [`LinearFrame`] (`n_frame`
/// per leg) with the same section axes (the SR reference triads' g2).
pub fn rightangle_modes_study(
    n_sr: usize,
    n_frame: usize,
    p: SectionProps,
    count: usize,
) -> Result<RightAngleModes, BeamError> {
    let (sys, elbow, tipn) = rightangle_system(n_sr, p)?;
    let sr = linearised_frequencies(&sys)?;
    let g2 = |n: NodeRef| {
        let q = sys
            .node_triad(n)
            .ok_or_else(|| BeamError::config("right-angle", "SR node without a triad"))?;
        Ok::<_, BeamError>(crate::beam::rotation::qrot(q, [0.0, 1.0, 0.0]))
    };
    let frame = LinearFrame {
        nodes: vec![[0.0; 3], [10.0, 0.0, 0.0], [10.0, 10.0, 0.0]],
        members: vec![
            Member {
                a: 0,
                b: 1,
                e2: g2(NodeRef { beam: 0, node: 0 })?,
                props: p,
                elements: n_frame,
            },
            Member {
                a: 1,
                b: 2,
                e2: g2(tipn)?,
                props: p,
                elements: n_frame,
            },
        ],
        clamped: vec![0],
    };
    let _ = elbow;
    let fr = frame
        .frequencies()
        .ok_or_else(|| BeamError::LinearSolver("frame mass matrix not positive definite".into()))?;
    let sr: Vec<f64> = sr.into_iter().take(count).collect();
    let frame: Vec<f64> = fr.into_iter().take(count).collect();
    let rel_diff = sr
        .iter()
        .zip(&frame)
        .map(|(a, b)| (a - b).abs() / b)
        .collect();
    Ok(RightAngleModes {
        sr_elements_per_leg: n_sr,
        frame_elements_per_leg: n_frame,
        rho_i: p.rho_i,
        sr,
        frame,
        rel_diff,
    })
}

/// `beam-dynamics`: the right-angle cantilever of Simo & Vu-Quoc (1988)
/// with SR elements.
///
/// 1. Small-amplitude check of mass and stiffness: the lowest 6 natural
///    frequencies of the linearised SR assembly (10 elements per leg) must
///    agree within 1e-4 with an independent linear frame FE
///    ([`crate::beam::linear_frame`], 80 elements per leg; measured ~3e-5, the
///    rest is shear flexibility, which the frame lacks). Out-of-plane modes
///    0.3284, 0.5549, 1.1184 rad/s; in-plane 0.3369, 0.9043.
/// 2. The pulse response with SVQ's discretisation (5 elements per leg,
///    dt = 0.25) and a converged one (10 per leg, dt = 0.05; 20 per leg
///    changes nothing at the printed digits): extrema over 0 < t < 30
///    against Le et al. (2012) Fig. 3 (tip 8.2 / -9.7, elbow 6.2 / -4.0,
///    within 5 %), times of the first extrema against an independent
///    geometrically exact code (Exudyn: tip max at 7.44, tip min at 15.87,
///    elbow min at 10.87, within 2 %), and for the converged run the values
///    against that code within 1 %. The free vibration after the pulse
///    conserves energy to O(dt^2). Measured (10 per leg, dt = 0.05): tip
///    8.251 at t = 7.45 and -9.724 at 15.90, elbow -4.056 at 10.85; Exudyn
///    with the same discretisation states 8.24 / 7.40, -9.75 / 15.85,
///    -4.07 / 10.85 and converged 8.25 / 7.44, -9.73 / 15.87,
///    -4.06 / 10.87, so our elbow agrees with its elbow (0.1 %) and no
///    time-step, element-count, inertia or load-point discrepancy remains.
///    Both codes take rho I = (20, 10, 10) with the polar moment first and
///    load the elbow node.
///
/// On the reference in beams.md ("elbow: +8.3 near t = 6.6, -9.2 near
/// 14.5, +6.8 near 22.7, +7.5 near 25.8"): those amplitudes, and the double
/// maximum near t = 23..26, belong to the free *tip*, not the elbow (the
/// elbow peaks at +5.5 near t = 3.1 and -4.1 near 10.9, as in Le et al. and
/// Exudyn); the times of its first two extrema are ~0.9 and ~1.4 earlier
/// than all three computations, while its last two agree within 0.4. So it
/// is reported in the detail (nearest tip extremum and differences) but not
/// checked: it is mislabelled, and its early times do not agree with
/// independent results.
pub fn verify_dynamics() -> anyhow::Result<Report> {
    let mut r = Report::new("beam-dynamics");
    let modes = rightangle_modes_study(10, 80, rightangle_props(), 6)?;
    r.check(Check::at_most(
        "lowest 6 frequencies: max rel. difference SR (10/leg, linearised) vs linear frame FE (80/leg)",
        modes.rel_diff.iter().cloned().fold(0.0, f64::max),
        1e-4,
    ));
    r.detail("small_amplitude_modes", &modes);
    let mut runs = Vec::new();
    let mut energy_var = Vec::new();
    let mut beams_md = Vec::new();
    for (n, dt, fine) in [(5, 0.25, false), (10, 0.05, true)] {
        let run = rightangle_study(n, dt, 30.0)?;
        let tag = format!("{n}/leg dt={dt}");
        let (e_min, e_max) = run.energy_after_pulse;
        energy_var.push((e_max - e_min) / e_max);
        let rel = |a: f64, b: f64| ((a - b) / b).abs();
        for (col, what, (rmax, rmin)) in [(2, "tip", LE2012_TIP), (1, "elbow", LE2012_ELBOW)] {
            let (tmax, zmax) = run.extremum(col, 0.0, 30.1, true);
            let (tmin, zmin) = run.extremum(col, 0.0, 30.1, false);
            r.check(Check::at_most(
                format!("{tag}: {what} max {zmax:.2} (t={tmax:.2}) vs Le 2012 {rmax}: rel. error"),
                rel(zmax, rmax),
                0.05,
            ));
            r.check(Check::at_most(
                format!("{tag}: {what} min {zmin:.2} (t={tmin:.2}) vs Le 2012 {rmin}: rel. error"),
                rel(zmin, rmin),
                0.05,
            ));
        }
        let firsts = [
            (
                "tip first max",
                run.extremum(2, 2.0, 11.0, true),
                EXUDYN_TIP_MAX,
            ),
            (
                "tip first min",
                run.extremum(2, 9.0, 20.0, false),
                EXUDYN_TIP_MIN,
            ),
            (
                "elbow first min",
                run.extremum(1, 5.0, 13.0, false),
                EXUDYN_ELBOW_MIN,
            ),
        ];
        if fine {
            let same: Vec<_> = firsts
                .iter()
                .zip(EXUDYN_10_PER_LEG)
                .map(|((what, (t, z), _), (te, ze))| {
                    serde_json::json!({ "what": what, "ours": [t, z], "exudyn": [te, ze],
                        "time_difference": t - te, "value_difference": z - ze })
                })
                .collect();
            r.detail("exudyn_same_discretisation", same);
        }
        for (what, (t, z), (t_ref, z_ref)) in firsts {
            r.check(Check::at_most(
                format!("{tag}: {what} at t={t:.2} vs Exudyn {t_ref}: rel. time error"),
                rel(t, t_ref),
                0.02,
            ));
            if fine {
                r.check(Check::at_most(
                    format!("{tag}: {what} {z:.3} vs Exudyn {z_ref}: rel. error"),
                    rel(z, z_ref),
                    0.01,
                ));
            }
        }
        let tip_ext = run.local_extrema(2, 1.0);
        for (t_ref, z_ref) in BEAMS_MD_RIGHT_ANGLE {
            let near = tip_ext
                .iter()
                .filter(|e| e.1.signum() == z_ref.signum())
                .min_by(|a, b| (a.0 - t_ref).abs().total_cmp(&(b.0 - t_ref).abs()))
                .copied()
                .unwrap_or((f64::NAN, f64::NAN));
            beams_md.push(serde_json::json!({
                "run": tag, "reference": [t_ref, z_ref], "nearest_tip_extremum": near,
                "time_difference": near.0 - t_ref, "rel_value_difference": (near.1 - z_ref) / z_ref,
            }));
        }
        r.detail(
            &format!("extrema_{n}_per_leg"),
            serde_json::json!({ "tip": tip_ext, "elbow": run.local_extrema(1, 1.0) }),
        );
        runs.push(run);
    }
    // Free vibration after the pulse: the energy error of this nonlinear
    // motion is bounded and second order in dt (dt ratio 5 -> 25).
    r.check(Check::at_most(
        "energy variation after the pulse, dt = 0.05 (relative)",
        energy_var[1],
        2e-3,
    ));
    r.check(Check::at_least(
        "energy variation ratio dt 0.25 -> 0.05 (second order: 25)",
        energy_var[0] / energy_var[1],
        15.0,
    ));
    r.detail("energy_variation_after_pulse", &energy_var);
    r.detail("beams_md_reference_vs_tip", &beams_md);
    r.detail(
        "reference_note",
        "beams.md labels its curve 'elbow', but its amplitudes (+8.3, -9.2, +6.8/+7.5) and the \
         double maximum near t = 23..26 are those of the free tip; the elbow extrema of Le et al. \
         2012 (6.2, -4.0) and of Exudyn (-4.06 at 10.87) match our elbow. The first two times of \
         the beams.md curve (6.6, 14.5) are earlier by ~0.9 and ~1.4 than ours and Exudyn's \
         (7.44, 15.87); its last two agree within 0.4. Checked instead: Le 2012 Fig. 3 extrema \
         and Exudyn's converged times.",
    );
    r.detail("runs", &runs);
    Ok(r)
}
