//! Beam verifications (`fbi verify beam-*`): worked examples against exact
//! solutions and published reference values (/work/shared/references/beams.md).
//! Each `*_study` function runs a parameterised version that the cargo
//! tests call with cheap settings; the `verify_*` functions run the full
//! study and turn it into a [`Report`].

use std::f64::consts::PI;

use serde::Serialize;

use crate::beam::cases::*;
use crate::beam::linear_frame::{generalized_frequencies, LinearFrame, Member};
use crate::beam::rotation as rot;
use crate::beam::system::*;
use crate::function::TimeFunction;
use crate::beam::BeamError;
use crate::report::Task;
use crate::report::{Check, Report};

/// The beam verifications for `fbi verify`.
pub fn tasks() -> Vec<Task> {
    vec![
        Task {
            name: "beam-endmoment",
            about: "cantilever rolled up by an end moment: tip vs exact circle, O(h^4)",
            run: verify_endmoment,
        },
        Task {
            name: "beam-tipforce",
            about: "inextensible elastica under a dead tip force, k = 1..10",
            run: verify_tipforce,
        },
        Task {
            name: "beam-45bend",
            about: "Bathe-Bolourchi 45-degree bend (SR) vs Simo & Vu-Quoc",
            run: verify_45bend,
        },
        Task {
            name: "beam-energy",
            about: "generalized-alpha energy: linear vibration exact, nonlinear swing O(dt^2)",
            run: verify_energy,
        },
        Task {
            name: "beam-dynamics",
            about: "Simo & Vu-Quoc right-angle cantilever (SR dynamics)",
            run: verify_dynamics,
        },
        Task {
            name: "beam-newton",
            about: "Newton convergence order on TF and SR statics",
            run: verify_newton,
        },
        Task {
            name: "beam-contact",
            about: "beam-to-beam point contact: crossing cantilevers vs formula, impact momentum/energy",
            run: verify_contact,
        },
    ]
}

fn element_name(el: ElementType) -> &'static str {
    match el {
        ElementType::TorsionFree => "TF",
        ElementType::SimoReissner => "SR",
    }
}

// ---------------------------------------------------------------- end moment

/// One end-moment run: tip error / L for each lambda.
#[derive(Clone, Debug, Serialize)]
pub struct EndMomentRun {
    pub element: &'static str,
    pub elements: usize,
    pub lambdas: Vec<f64>,
    pub tip_error: Vec<f64>,
    pub newton_iterations: usize,
}

/// Cantilever (L = 1, EI = 1, EA = 1e4) under a tip moment
/// M = lambda 2 pi EI / L about z, ramped through the lambdas in 4
/// substeps each. Exact tip (L sin(phi)/phi, L (1 - cos(phi))/phi), phi = 2 pi lambda.
pub fn endmoment_study(
    el: ElementType,
    n: usize,
    lambdas: &[f64],
) -> Result<EndMomentRun, BeamError> {
    let (l, ei) = (1.0, 1.0);
    let mut sys = cantilever(el, n, l, props(1e4, ei, 1.0))?;
    let tipn = tip(&sys);
    let mut c = sys.conditions.clone();
    c.point_moments.push(PointMoment {
        node: sys.beams[0].nodes[tipn.node],
        moment: [0.0, 0.0, 2.0 * PI * ei / l],
        f: TimeFunction::ramp(1.0),
    });
    sys.set_conditions(c);
    let mut run = EndMomentRun {
        element: element_name(el),
        elements: n,
        lambdas: lambdas.to_vec(),
        tip_error: vec![],
        newton_iterations: 0,
    };
    for &lam in lambdas {
        let t0 = sys.state().time;
        for s in 1..=4 {
            run.newton_iterations += sys
                .solve_static(t0 + (lam - t0) * s as f64 / 4.0)?
                .iterations;
        }
        let p = sys.node_position(tipn);
        let phi = 2.0 * PI * lam;
        let ex = [l * phi.sin() / phi, l * (1.0 - phi.cos()) / phi];
        run.tip_error
            .push(((p[0] - ex[0]).powi(2) + (p[1] - ex[1]).powi(2) + p[2].powi(2)).sqrt() / l);
    }
    Ok(run)
}

/// `beam-endmoment`: a cantilever rolled up by an end moment into circles
/// of 1/4, 1/2, 3/4 and 1 turn (lambda = M L / (2 pi EI)). The exact tip
/// lies on a circle of radius L/phi; cubic Hermite centrelines approximate
/// circles with O(h^4) error, so the tip error must fall ~16x per mesh
/// halving (4, 8, 16, 32 elements). The SR element closes the full circle
/// exactly (constant curvature is in its triad interpolation space).
pub fn verify_endmoment() -> anyhow::Result<Report> {
    let mut r = Report::new("beam-endmoment");
    let lambdas = [0.25, 0.5, 0.75, 1.0];
    let mut runs = Vec::new();
    for el in [ElementType::TorsionFree, ElementType::SimoReissner] {
        let rs: Vec<EndMomentRun> = [4, 8, 16, 32]
            .iter()
            .map(|&n| endmoment_study(el, n, &lambdas))
            .collect::<Result<_, _>>()?;
        for (k, lam) in lambdas.iter().enumerate() {
            let (e16, e32) = (rs[2].tip_error[k], rs[3].tip_error[k]);
            let name = element_name(el);
            if e16 > 1e-11 {
                r.check(Check::at_least(
                    format!("{name} lambda={lam}: order 16->32 elements"),
                    (e16 / e32).log2(),
                    3.5,
                ));
            }
            r.check(Check::at_most(
                format!("{name} lambda={lam}: tip error/L, 32 elements"),
                e32,
                1e-5,
            ));
        }
        runs.extend(rs);
    }
    r.detail("runs", &runs);
    r.detail(
        "reference",
        "exact circle; Hermite interpolation error O(h^4)",
    );
    Ok(r)
}

// ---------------------------------------------------------------- tip force

/// Elastica reference (k, u/L, w/L) from beams.md.
pub const ELASTICA: [(f64, f64, f64); 5] = [
    (1.0, 0.05643, 0.30172),
    (2.0, 0.16064, 0.49346),
    (4.0, 0.32894, 0.66996),
    (5.0, 0.38763, 0.71379),
    (10.0, 0.55500, 0.81061),
];

#[derive(Clone, Debug, Serialize)]
pub struct TipForceRun {
    pub element: &'static str,
    pub elements: usize,
    /// (k, u/L, w/L, error u, error w)
    pub rows: Vec<(f64, f64, f64, f64, f64)>,
    pub max_error: f64,
}

/// Cantilever (L = 1, EI = 1, EA = GA = 1e7) under a dead tip force -k e_y,
/// k stepped through the elastica table in 4 substeps per entry.
pub fn tipforce_study(el: ElementType, n: usize) -> Result<TipForceRun, BeamError> {
    let mut sys = cantilever(el, n, 1.0, props(1e7, 1.0, 1.0))?;
    let tipn = tip(&sys);
    let mut c = sys.conditions.clone();
    c.point_forces.push(PointForce {
        node: sys.beams[0].nodes[tipn.node],
        force: [0.0, -1.0, 0.0],
        f: TimeFunction::ramp(1.0),
    });
    sys.set_conditions(c);
    let mut run = TipForceRun {
        element: element_name(el),
        elements: n,
        rows: vec![],
        max_error: 0.0,
    };
    for (k, u, w) in ELASTICA {
        let t0 = sys.state().time;
        for j in 1..=4 {
            sys.solve_static(t0 + (k - t0) * j as f64 / 4.0)?;
        }
        let p = sys.node_position(tipn);
        let (uu, ww) = (1.0 - p[0], -p[1]);
        run.rows.push((k, uu, ww, uu - u, ww - w));
        run.max_error = run.max_error.max((uu - u).abs()).max((ww - w).abs());
    }
    Ok(run)
}

/// `beam-tipforce`: the inextensible elastica (cantilever, dead tip force,
/// k = P L^2/EI up to 10). Tip shortening and deflection must lie within
/// 1e-3 L of the elliptic-integral values; the table has 5 digits, so
/// errors below ~1e-5 are at the reference's precision. TF uses the
/// assumed axial strain against membrane locking (EA L^2/EI = 1e7).
pub fn verify_tipforce() -> anyhow::Result<Report> {
    let mut r = Report::new("beam-tipforce");
    let mut runs = Vec::new();
    for el in [ElementType::TorsionFree, ElementType::SimoReissner] {
        for n in [4, 8, 16] {
            let run = tipforce_study(el, n)?;
            if n >= 8 {
                r.check(Check::at_most(
                    format!("{} {n} elements: max tip error / L", run.element),
                    run.max_error,
                    1e-3,
                ));
            }
            runs.push(run);
        }
    }
    r.detail("runs", &runs);
    Ok(r)
}

// ---------------------------------------------------------------- 45-degree bend

/// Simo & Vu-Quoc tip positions for P = 300, 450, 600.
pub const SVQ_45: [(f64, [f64; 3]); 3] = [
    (300.0, [22.33, 58.84, 40.08]),
    (450.0, [18.62, 52.32, 48.39]),
    (600.0, [15.79, 47.23, 53.37]),
];
/// Bathe & Bolourchi tip positions.
pub const BB_45: [[f64; 3]; 3] = [[22.5, 59.2, 39.5], [18.6, 52.3, 48.4], [15.9, 47.2, 53.4]];

#[derive(Clone, Debug, Serialize)]
pub struct BendRun {
    pub elements: usize,
    /// Tip position for each load of [`SVQ_45`].
    pub tips: Vec<[f64; 3]>,
    /// Max over components of |x - x_SVQ| / |x_SVQ| per load.
    pub rel_error_svq: Vec<f64>,
    pub newton_iterations: usize,
}

/// The 45-degree bend with `n` SR elements, loads in 3 substeps each.
pub fn bend45_study(n: usize) -> Result<BendRun, BeamError> {
    let (nodes, tn, tm) = arc_nodes(
        [0.0; 3],
        [0.0, 1.0, 0.0],
        [0.0, 0.0, -1.0],
        100.0,
        PI / 4.0,
        n,
    );
    let (e, g) = (1e7, 5e6);
    let p = SectionProps {
        ea: e,
        ga: [g * 5.0 / 6.0; 2],
        git: g / 6.0,
        ei: [e / 12.0; 2],
        rho_a: 1.0,
        rho_i: [1.0 / 6.0, 1.0 / 12.0, 1.0 / 12.0],
    };
    let spec = BeamSpec {
        name: "bend".into(),
        element: ElementType::SimoReissner,
        props: p,
        nodes,
        triads: Some((tn, tm)),
    };
    let mut sys = BeamSystem::new(&[spec], &[])?;
    let tipn = tip(&sys);
    let c = Conditions {
        prescribed: clamp(&sys, NodeRef { beam: 0, node: 0 }, false),
        point_forces: vec![PointForce {
            node: sys.beams[0].nodes[tipn.node],
            force: [0.0, 0.0, 1.0],
            f: TimeFunction::ramp(1.0),
        }],
        ..Default::default()
    };
    sys.set_conditions(c);
    let mut run = BendRun {
        elements: n,
        tips: vec![],
        rel_error_svq: vec![],
        newton_iterations: 0,
    };
    for (load, refx) in SVQ_45 {
        let t0 = sys.state().time;
        for j in 1..=3 {
            run.newton_iterations += sys
                .solve_static(t0 + (load - t0) * j as f64 / 3.0)?
                .iterations;
        }
        let x = sys.node_position(tipn);
        run.rel_error_svq.push(
            (0..3)
                .map(|i| ((x[i] - refx[i]) / refx[i]).abs())
                .fold(0.0, f64::max),
        );
        run.tips.push(x);
    }
    Ok(run)
}

/// `beam-45bend`: Bathe & Bolourchi's 45-degree bend (radius 100, unit
/// square section, dead tip load P along z), SR element. Tip positions at
/// P = 300, 450, 600 must lie within 1 % (per coordinate) of Simo &
/// Vu-Quoc's values, and the solution must converge as elements are
/// added (4, 8, 16, 32).
pub fn verify_45bend() -> anyhow::Result<Report> {
    let mut r = Report::new("beam-45bend");
    let runs: Vec<BendRun> = [4, 8, 16, 32]
        .iter()
        .map(|&n| bend45_study(n))
        .collect::<Result<_, _>>()?;
    for run in &runs {
        if run.elements >= 8 {
            for (k, (load, _)) in SVQ_45.iter().enumerate() {
                r.check(Check::at_most(
                    format!(
                        "{} elements, P={load}: max rel. error vs Simo & Vu-Quoc",
                        run.elements
                    ),
                    run.rel_error_svq[k],
                    0.01,
                ));
            }
        }
    }
    // Convergence: distance to the 32-element tip shrinks with refinement.
    let fine = &runs[3].tips;
    let dist = |a: &[[f64; 3]]| {
        a.iter()
            .zip(fine)
            .map(|(x, y)| {
                ((x[0] - y[0]).powi(2) + (x[1] - y[1]).powi(2) + (x[2] - y[2]).powi(2)).sqrt()
            })
            .fold(0.0, f64::max)
    };
    let (d4, d8, d16) = (
        dist(&runs[0].tips),
        dist(&runs[1].tips),
        dist(&runs[2].tips),
    );
    r.check(Check::at_most(
        "|tip(8) - tip(32)| / |tip(4) - tip(32)|",
        d8 / d4,
        0.5,
    ));
    r.check(Check::at_most(
        "|tip(16) - tip(32)| / |tip(8) - tip(32)|",
        d16 / d8,
        0.5,
    ));
    r.detail("runs", &runs);
    r.detail("distance_to_32_elements", [d4, d8, d16]);
    r.detail("simo_vu_quoc", SVQ_45);
    r.detail("bathe_bolourchi", BB_45);
    Ok(r)
}

// ---------------------------------------------------------------- energy

/// Max relative energy error of the free linear vibration of a clamped
/// cantilever (L = 1, EI = 1, EA = 1e4, rho A = 1, 8 elements) started
/// from the undeformed state with the tiny velocity field
/// v_z = 1e-6 s^2 (consistent: zero initial acceleration), rho_inf = 1.
pub fn linear_vibration_study(el: ElementType, dt: f64, steps: usize) -> Result<f64, BeamError> {
    let p = SectionProps {
        ea: 1e4,
        ga: [1e4; 2],
        git: 1.0,
        ei: [1.0; 2],
        rho_a: 1.0,
        rho_i: [2e-4, 1e-4, 1e-4],
    };
    let mut sys = cantilever(el, 8, 1.0, p)?;
    sys.newton.residual_tol = 1e-13;
    let mut st = sys.state().clone();
    for nd in sys.beams[0].nodes.clone() {
        let s = sys.x0[nd.pos];
        st.v[nd.pos + 2] = 1e-6 * s * s;
        st.v[nd.tan + 2] = 1e-6 * 2.0 * s;
    }
    sys.set_state(st);
    let energy = |s: &BeamSystem| s.kinetic_energy(s.state()) + s.strain_energy(s.state());
    let e0 = energy(&sys);
    let mut worst: f64 = 0.0;
    for _ in 0..steps {
        sys.step(dt)?;
        worst = worst.max((energy(&sys) - e0).abs() / e0);
    }
    Ok(worst)
}

/// Max relative energy error of a flexible pendulum (L = 1, EI = 10,
/// EA = 1e4, rho A = 1, gravity 1, 4 elements, pinned at the origin)
/// released from rest at 2.5 rad from the downward vertical, over t_end.
pub fn swing_study(el: ElementType, dt: f64, t_end: f64) -> Result<f64, BeamError> {
    let th: f64 = 2.5;
    let n = 4;
    let p = SectionProps {
        ea: 1e4,
        ga: [1e4; 2],
        git: 10.0,
        ei: [10.0; 2],
        rho_a: 1.0,
        rho_i: [2e-3, 1e-3, 1e-3],
    };
    let spec = BeamSpec {
        name: "pendulum".into(),
        element: el,
        props: p,
        nodes: line_nodes([0.0; 3], [th.sin(), -th.cos(), 0.0], n),
        triads: None,
    };
    let mut sys = BeamSystem::new(&[spec], &[])?;
    let nd = sys.beams[0].nodes[0];
    let zero = TimeFunction::constant(0.0);
    let mut prescribed: Vec<Prescribed> = (0..3)
        .map(|c| Prescribed::Value {
            dof: nd.pos + c,
            base: 0.0,
            f: zero.clone(),
        })
        .collect();
    // Planar motion: no out-of-plane tangent at the pin.
    prescribed.push(Prescribed::Value {
        dof: nd.tan + 2,
        base: 0.0,
        f: zero,
    });
    let g = LineLoad {
        elements: (0..n).collect(),
        q: [0.0, -1.0, 0.0],
        f: TimeFunction::constant(1.0),
    };
    sys.set_conditions(Conditions {
        prescribed,
        line_loads: vec![g],
        ..Default::default()
    });
    sys.initialize_accelerations()?;
    let energy = |s: &BeamSystem| -> Result<f64, BeamError> {
        Ok(s.kinetic_energy(s.state()) + s.strain_energy(s.state()) + s.load_potential(s.state(), 0.0)?)
    };
    let e0 = energy(&sys)?;
    let mut worst: f64 = 0.0;
    for _ in 0..(t_end / dt).round() as usize {
        sys.step(dt)?;
        worst = worst.max((energy(&sys)? - e0).abs());
    }
    Ok(worst / e0.abs())
}

/// `beam-energy`: generalized-alpha with rho_inf = 1 is the trapezoidal
/// rule on linear problems, so the energy of a small-amplitude free
/// vibration is conserved to round-off over 1000 steps (limit 1e-10
/// relative). On a large-amplitude swing (flexible pendulum from 2.5 rad)
/// the energy error stays bounded and is second order: it falls about 4x
/// per halving of dt (reference for a rigid pendulum: 5.97e-3, 1.50e-3,
/// 3.75e-4 for dt = 0.2, 0.1, 0.05).
pub fn verify_energy() -> anyhow::Result<Report> {
    let mut r = Report::new("beam-energy");
    for el in [ElementType::TorsionFree, ElementType::SimoReissner] {
        let name = element_name(el);
        let lin = linear_vibration_study(el, 0.05, 1000)?;
        r.check(Check::at_most(
            format!("{name} linear vibration, 1000 steps: max rel. energy error"),
            lin,
            1e-10,
        ));
        let dts = [0.05, 0.025, 0.0125];
        let errs: Vec<f64> = dts
            .iter()
            .map(|&dt| swing_study(el, dt, 10.0))
            .collect::<Result<_, _>>()?;
        r.check(Check::at_most(
            format!("{name} swing dt=0.05: max rel. energy error"),
            errs[0],
            0.05,
        ));
        r.check(Check::at_least(
            format!("{name} swing: error ratio dt 0.05 -> 0.025"),
            errs[0] / errs[1],
            3.5,
        ));
        r.check(Check::at_least(
            format!("{name} swing: error ratio dt 0.025 -> 0.0125"),
            errs[1] / errs[2],
            3.5,
        ));
        r.detail(&format!("{name}_linear_max_rel_error"), lin);
        r.detail(
            &format!("{name}_swing"),
            serde_json::json!({ "dt": dts, "max_rel_energy_error": errs }),
        );
    }
    Ok(r)
}

// ---------------------------------------------------------------- right-angle cantilever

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
/// The digitised curve of /work/shared/references/beams.md, labelled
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
    let mut c = sys.conditions.clone();
    c.point_forces.push(PointForce {
        node: sys.beams[elbow.beam].nodes[elbow.node],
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
    let m = (kd - &k) / sys.gen_alpha.c_acc(h);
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

// ---------------------------------------------------------------- Newton

/// Estimated convergence order from a residual history: the order of the
/// last triple r_{k-1}, r_k, r_{k+1} with r_{k+1} above `floor` and
/// r_{k+1} < r_k < r_{k-1}: log(r_{k+1}/r_k) / log(r_k/r_{k-1}).
pub fn convergence_order(res: &[f64], floor: f64) -> Option<f64> {
    (2..res.len())
        .rev()
        .find(|&k| res[k] > floor && res[k] < res[k - 1] && res[k - 1] < res[k - 2])
        .map(|k| (res[k] / res[k - 1]).ln() / (res[k - 1] / res[k - 2]).ln())
}

/// Residual and increment history of one static load step in the asymptotic range of
/// Newton's method: cantilever L = 1, EI = 1, EA = GA = 100 bent by a dead
/// tip force t (0, -2, 1) to t = 1, then the load raised by 5 % in one
/// step, iterated until the round-off floor.
pub fn newton_study(el: ElementType) -> Result<StepReport, BeamError> {
    let mut sys = cantilever(el, 8, 1.0, props(100.0, 1.0, 1.0))?;
    let tipn = tip(&sys);
    let mut c = sys.conditions.clone();
    c.point_forces.push(PointForce {
        node: sys.beams[0].nodes[tipn.node],
        force: [0.0, -2.0, 1.0],
        f: TimeFunction::ramp(1.0),
    });
    sys.set_conditions(c);
    sys.run_static(4, 1.0)?;
    sys.newton.residual_tol = 1e-15;
    sys.newton.increment_tol = 0.0;
    sys.newton.max_iterations = 12;
    sys.newton.max_halvings = 0;
    sys.newton.max_iterations = 6;
    let mut rep = StepReport::default();
    let mut hook = |_: &BeamSystem, _: &BeamState, _: &mut External| {};
    match sys.newton_history(1.05, &mut hook, &mut rep) {
        Ok(()) | Err(BeamError::NotConverged { .. }) => Ok(rep),
        Err(e) => Err(e),
    }
}

/// `beam-newton`: Newton's method with the consistent tangents converges
/// quadratically: the order estimated from the last three Newton
/// increments above round-off is ~2 (the increments measure the error;
/// residual norms of this stiff system mix axial and bending scales).
pub fn verify_newton() -> anyhow::Result<Report> {
    let mut r = Report::new("beam-newton");
    for el in [ElementType::TorsionFree, ElementType::SimoReissner] {
        let h = newton_study(el)?;
        let order = convergence_order(&h.increments, 1e-13).unwrap_or(f64::NAN);
        r.check(Check::at_least(
            format!("{} convergence order (increments)", element_name(el)),
            order,
            1.8,
        ));
        r.detail(&format!("{}_residuals", element_name(el)), &h.residuals);
        r.detail(&format!("{}_increments", element_name(el)), &h.increments);
    }
    Ok(r)
}

// ---------------------------------------------------------------- beam-to-beam contact

/// Two crossing cantilevers of [`contact_crossing_study`].
#[derive(Clone, Copy, Debug, Serialize)]
pub struct CrossingSetup {
    /// Bending stiffness EI of both beams (N m^2).
    pub ei: f64,
    /// Length of beam A (clamped at the origin, along x), m.
    pub l_a: f64,
    /// Contact abscissa on A (a node of A), m.
    pub c: f64,
    /// Distance of the contact point from B's clamp (B along y), m.
    pub s_b: f64,
    /// Radius of both circular sections, m.
    pub radius: f64,
    /// Initial gap between the surfaces, m.
    pub gap0: f64,
    /// Tip force on A towards B (+z), N.
    pub p: f64,
}

impl Default for CrossingSetup {
    fn default() -> Self {
        CrossingSetup {
            ei: 1.0,
            l_a: 1.0,
            c: 0.75,
            s_b: 0.5,
            radius: 0.01,
            gap0: 5e-5,
            p: 1e-3,
        }
    }
}

impl CrossingSetup {
    /// Small-deflection contact force: A's free deflection at c minus the
    /// gap, over the compliances of A at c, B at the contact and the
    /// penalty: F = (P c^2 (3 L - c) / (6 EI) - g0) / (c^3 / 3EI + s^3 / 3EI + 1 / eps).
    pub fn linear_force(&self, eps: f64) -> f64 {
        let (c, l, ei) = (self.c, self.l_a, self.ei);
        let free = self.p * c * c * (3.0 * l - c) / (6.0 * ei);
        let compliance = c.powi(3) / (3.0 * ei) + self.s_b.powi(3) / (3.0 * ei);
        ((free - self.gap0) / (compliance + 1.0 / eps)).max(0.0)
    }
}

/// One crossing run: contact points at the end of the load ramp.
#[derive(Clone, Debug, Serialize)]
pub struct CrossingRun {
    pub penalty: f64,
    pub points: usize,
    pub force: f64,
    pub penetration: f64,
    /// Contact abscissa on A (x of the contact point).
    pub x_on_a: f64,
    /// Its expected offset from c: the contact normal is the common normal
    /// of the centrelines, tilted by A's slope theta_A(c), so the point sits
    /// |d| theta_A downstream (|d| = 2 R - penetration), less the
    /// foreshortening of A, int_0^c theta^2 / 2 dx (small-deflection
    /// theta(x) = P (2 L x - x^2) / 2EI - F (2 c x - x^2) / 2EI with the
    /// computed F).
    pub x_shift_expected: f64,
    /// The tilt part |d| theta_A(c) alone (the scale of the offset).
    pub x_shift_tilt: f64,
    pub linear_force: f64,
    pub newton_iterations: usize,
}

/// Beam A (TF, `n_a` elements; c must be a node) clamped at the origin
/// along x with a dead tip force P in +z, beam B (TF) clamped at
/// (c, -s_b, h) along y to (c, s_b / 2, h) with h = 2 R + g0, 3 elements
/// (a node over A). EA L^2 / EI = 1e7. `steps` load steps ramp P.
pub fn contact_crossing_study(
    s: &CrossingSetup,
    penalty: f64,
    n_a: usize,
    steps: usize,
) -> Result<CrossingRun, BeamError> {
    let p = props(1e7 * s.ei, s.ei, 1.0);
    let h = 2.0 * s.radius + s.gap0;
    let specs = [
        BeamSpec {
            name: "A".into(),
            element: ElementType::TorsionFree,
            props: p,
            nodes: line_nodes([0.0; 3], [s.l_a, 0.0, 0.0], n_a),
            triads: None,
        },
        BeamSpec {
            name: "B".into(),
            element: ElementType::TorsionFree,
            props: p,
            nodes: line_nodes([s.c, -s.s_b, h], [s.c, 0.5 * s.s_b, h], 3),
            triads: None,
        },
    ];
    let mut sys = BeamSystem::new(&specs, &[])?;
    let mut prescribed = clamp(&sys, NodeRef { beam: 0, node: 0 }, false);
    prescribed.extend(clamp(&sys, NodeRef { beam: 1, node: 0 }, false));
    sys.set_conditions(Conditions {
        prescribed,
        point_forces: vec![PointForce {
            node: sys.beams[0].nodes[n_a],
            force: [0.0, 0.0, s.p],
            f: TimeFunction::ramp(1.0),
        }],
        ..Default::default()
    });
    sys.contact = Some(crate::beam::contact::BeamContact::new(
        &sys,
        crate::beam::contact::ContactParams::point_to_point(penalty),
        vec![Some(0), Some(1)],
        vec![s.radius; 2],
    ));
    let reps = sys.run_static(steps, 1.0)?;
    let c = sys.contact.as_ref().expect("contact set above");
    let pts = c.points(&sys, sys.state());
    let (force, penetration, x_on_a) = pts
        .first()
        .map_or((0.0, 0.0, f64::NAN), |q| (q.force, -q.gap, q.r1[0]));
    let theta =
        |x: f64| (s.p * (2.0 * s.l_a * x - x * x) - force * (2.0 * s.c * x - x * x)) / (2.0 * s.ei);
    let (gx, gw) = crate::quadrature::gauss_legendre(6);
    // theta^2 is a quartic: 6 Gauss points integrate it exactly.
    let shortening: f64 = gx
        .iter()
        .zip(&gw)
        .map(|(x, w)| 0.25 * s.c * w * theta(0.5 * s.c * (1.0 + x)).powi(2))
        .sum();
    let tilt = (2.0 * s.radius - penetration) * theta(s.c);
    Ok(CrossingRun {
        x_shift_expected: tilt - shortening,
        x_shift_tilt: tilt,
        penalty,
        points: pts.len(),
        force,
        penetration,
        x_on_a,
        linear_force: s.linear_force(penalty),
        newton_iterations: reps.iter().map(|r| r.iterations).sum(),
    })
}

/// Two free beams meeting at right angles: the totals before and after.
#[derive(Clone, Debug, Serialize)]
pub struct ImpactRun {
    pub dt: f64,
    pub penalty: f64,
    /// Largest contact force and deepest penetration seen.
    pub max_force: f64,
    pub max_penetration: f64,
    /// First and last time with an active contact point.
    pub contact_interval: (f64, f64),
    /// Total energy (kinetic + strain + penalty) at start and end.
    pub energy: (f64, f64),
    /// max |E(t) - E(0)| / E(0) over the run.
    pub max_energy_error: f64,
    /// Linear momentum at start and end, and max |P(t) - P(0)| / |P(0)|.
    pub momentum: ([f64; 3], [f64; 3]),
    pub max_momentum_error: f64,
    /// Angular momentum about the origin at start and end.
    pub angular_momentum: ([f64; 3], [f64; 3]),
    /// z-velocity of the two beams' centres of mass at the end.
    pub final_velocity_z: [f64; 2],
}

/// Linear momentum int rho A v ds (position weights of the Hermite basis
/// sum to one, so this is also the sum of the position-DoF forces' impulse).
pub fn linear_momentum(sys: &BeamSystem, st: &BeamState, beams: &[usize]) -> [f64; 3] {
    let (xs, ws) = crate::quadrature::gauss_legendre(4);
    let mut p = [0.0; 3];
    for &b in beams {
        let rho_a = sys.beams[b].props.rho_a;
        for e in sys.beams[b].elements.clone() {
            let v = sys.element_hermite_velocity(e, st);
            let r = sys.elements[e].reference();
            for (xi, w) in xs.iter().zip(&ws) {
                let m = v.r(*xi) * (rho_a * w * r.dr(*xi).norm());
                for c in 0..3 {
                    p[c] += m[c];
                }
            }
        }
    }
    p
}

/// Beam A (TF, `n` elements, odd so the crossing is inside an element)
/// from (-L/2, 0, 0) to (L/2, 0, 0) at rest, beam B from (0, -L/2, h) to
/// (0, L/2, h), h = 2 R + g0, moving at -v0 in z; L = 1, EI = 1,
/// EA = 1e4, rho A = 1, R = 0.02, g0 = 0.01, v0 = 1, no supports. Runs
/// to t_end with step dt (rho_inf = 1).
pub fn contact_impact_study(
    penalty: f64,
    dt: f64,
    t_end: f64,
    n: usize,
) -> Result<ImpactRun, BeamError> {
    let p = props(1e4, 1.0, 1.0);
    let (radius, gap0, v0) = (0.02, 0.01, 1.0);
    let h = 2.0 * radius + gap0;
    let spec = |name: &str, a, b| BeamSpec {
        name: name.into(),
        element: ElementType::TorsionFree,
        props: p,
        nodes: line_nodes(a, b, n),
        triads: None,
    };
    let mut sys = BeamSystem::new(
        &[
            spec("A", [-0.5, 0.0, 0.0], [0.5, 0.0, 0.0]),
            spec("B", [0.0, -0.5, h], [0.0, 0.5, h]),
        ],
        &[],
    )?;
    sys.contact = Some(crate::beam::contact::BeamContact::new(
        &sys,
        crate::beam::contact::ContactParams::point_to_point(penalty),
        vec![Some(0), Some(1)],
        vec![radius; 2],
    ));
    {
        let nodes = sys.beams[1].nodes.clone();
        let st = sys.state_mut();
        for nd in nodes {
            st.v[nd.pos + 2] = -v0;
        }
    }
    sys.initialize_accelerations()?;
    let contact = sys.contact.clone().expect("contact set above");
    let energy = |sys: &BeamSystem| {
        let st = sys.state();
        sys.kinetic_energy(st) + sys.strain_energy(st) + contact.energy(sys, st)
    };
    let e0 = energy(&sys);
    let p0 = linear_momentum(&sys, sys.state(), &[0, 1]);
    let l0 = sys.angular_momentum(sys.state());
    let pn = rot::dot(p0, p0).sqrt();
    let mut run = ImpactRun {
        dt,
        penalty,
        max_force: 0.0,
        max_penetration: 0.0,
        contact_interval: (f64::NAN, f64::NAN),
        energy: (e0, e0),
        max_energy_error: 0.0,
        momentum: (p0, p0),
        max_momentum_error: 0.0,
        angular_momentum: (l0, l0),
        final_velocity_z: [0.0; 2],
    };
    for _ in 0..(t_end / dt).round() as usize {
        sys.step(dt)?;
        let st = sys.state();
        for q in contact.points(&sys, st) {
            run.max_force = run.max_force.max(q.force);
            run.max_penetration = run.max_penetration.max(-q.gap);
            if run.contact_interval.0.is_nan() {
                run.contact_interval.0 = st.time;
            }
            run.contact_interval.1 = st.time;
        }
        let e = energy(&sys);
        run.max_energy_error = run.max_energy_error.max((e - e0).abs() / e0);
        let pm = linear_momentum(&sys, st, &[0, 1]);
        run.max_momentum_error = run
            .max_momentum_error
            .max(rot::dot(rot::sub(pm, p0), rot::sub(pm, p0)).sqrt() / pn);
        run.energy.1 = e;
        run.momentum.1 = pm;
        run.angular_momentum.1 = sys.angular_momentum(st);
    }
    for b in 0..2 {
        run.final_velocity_z[b] = linear_momentum(&sys, sys.state(), &[b])[2];
    }
    Ok(run)
}

/// Line contact run of [`contact_winkler_study`].
#[derive(Clone, Debug, Serialize)]
pub struct WinklerRun {
    pub elements: usize,
    /// Penetration under the point force (midspan), computed and closed form.
    pub penetration_mid: f64,
    pub penetration_exact: f64,
    /// Sum of the z-components of the contact forces vs the applied q L + P.
    pub total_contact_force: f64,
    pub applied_force: f64,
    pub gauss_points_in_contact: usize,
}

/// A beam B (TF, EI = 1, length 4, free ends, y of every node and x of
/// the midspan node fixed) lying on a parallel rigid beam A (all DoFs clamped), both of
/// radius 0.01, Gauss-point-to-segment contact with eps_l = 1e4 (N/m^2),
/// pressed by a uniform load q = 1 and a point force P = 1 at midspan.
/// With the preload the contact never opens, so B is a beam on a Winkler
/// foundation of modulus k = eps_l: the midspan penetration of the
/// infinite beam is q / k + P beta / (2 k), beta = (k / 4 EI)^(1/4)
/// (the finite length changes it by ~e^(-beta L / 2) = 8e-7).
pub fn contact_winkler_study(n: usize) -> Result<WinklerRun, BeamError> {
    let (ei, l, radius, eps, q, pf) = (1.0, 4.0, 0.01, 1e4, 1.0, 1.0);
    let p = props(1e7 * ei, ei, 1.0);
    // B starts 1e-5 into A so that the contact stiffness holds it from the first iteration.
    let h = 2.0 * radius - 1e-5;
    let spec = |name: &str, a, b| BeamSpec {
        name: name.into(),
        element: ElementType::TorsionFree,
        props: p,
        nodes: line_nodes(a, b, n),
        triads: None,
    };
    let mut sys = BeamSystem::new(
        &[
            spec("A", [-0.6 * l, 0.0, 0.0], [0.6 * l, 0.0, 0.0]),
            spec("B", [-0.5 * l, 0.0, h], [0.5 * l, 0.0, h]),
        ],
        &[],
    )?;
    let mut prescribed = Vec::new();
    for k in 0..=n {
        prescribed.extend(clamp(&sys, NodeRef { beam: 0, node: k }, false));
        let nd = sys.beams[1].nodes[k];
        // y everywhere; x only at midspan, so that B shortens freely (held
        // x DoFs would stretch it, and the membrane tension EA w'^2 / 2
        // stiffens it by ~2 % here).
        let comps = if k == n / 2 { 0..2 } else { 1..2 };
        for c in comps {
            prescribed.push(Prescribed::Value {
                dof: nd.pos + c,
                base: sys.x0[nd.pos + c],
                f: TimeFunction::constant(0.0),
            });
        }
    }
    sys.set_conditions(Conditions {
        prescribed,
        point_forces: vec![PointForce {
            node: sys.beams[1].nodes[n / 2],
            force: [0.0, 0.0, -pf],
            f: TimeFunction::ramp(1.0),
        }],
        line_loads: vec![LineLoad {
            elements: sys.beams[1].elements.clone().collect(),
            q: [0.0, 0.0, -q],
            f: TimeFunction::ramp(1.0),
        }],
        ..Default::default()
    });
    sys.contact = Some(crate::beam::contact::BeamContact::new(
        &sys,
        crate::beam::contact::ContactParams::gauss_point_to_segment(eps, 5),
        vec![Some(0), Some(1)],
        vec![radius; 2],
    ));
    sys.run_static(2, 1.0)?;
    let pts = sys
        .contact
        .as_ref()
        .expect("set above")
        .points(&sys, sys.state());
    let mid = sys.node_position(NodeRef {
        beam: 1,
        node: n / 2,
    });
    let beta = (eps / (4.0 * ei)).powf(0.25);
    Ok(WinklerRun {
        elements: n,
        penetration_mid: 2.0 * radius - mid[2],
        penetration_exact: q / eps + pf * beta / (2.0 * eps),
        // z-components: B's x and y are held, so only these balance the load.
        total_contact_force: pts
            .iter()
            .map(|p| {
                let d = rot::sub(p.r2, p.r1);
                p.force * d[2].abs() / rot::dot(d, d).sqrt()
            })
            .sum(),
        applied_force: q * l + pf,
        gauss_points_in_contact: pts.len(),
    })
}

/// `beam-contact`: point-to-point penalty contact ([`crate::beam::contact`]).
///
/// 1. Two crossing cantilevers pressed together (Kirchhoff elements, EI =
///    1): A along x pushed by a tip force P = 1e-3 into B, a cantilever
///    along y above it, initial gap 5e-5. In the small-deflection limit
///    the contact force is F = (w_free - g0) / (C_A + C_B + 1/eps_c)
///    (compliances c^3 / 3EI, s^3 / 3EI; the Hermite cubics are nodally
///    exact and the contact sits on nodes), so F must match that for every
///    eps_c = 1e1 .. 1e6 (deflections ~2e-4: geometric nonlinearity
///    ~1e-7), the penetration must fall as 1 / eps_c and F must converge
///    to its eps_c -> infinity limit at first order.
/// 2. A dynamic impact of two free beams crossing at right angles (B
///    moving at 1 m/s onto A at rest), rho_inf = 1: the linear momentum is
///    conserved (equal and opposite contact forces, to the Newton
///    tolerance), and the total energy (kinetic + strain + penalty) is
///    conserved up to the time-integration error, which falls as O(dt^2)
///    once the contact (~0.04 s) is resolved by >= 80 steps.
/// 3. Line (Gauss-point-to-segment) contact of parallel beams: a beam
///    pressed onto a parallel rigid one is a beam on a Winkler foundation
///    ([`contact_winkler_study`]); the midspan penetration must match the
///    closed form and converge as elements are added, and the contact
///    forces must balance the load.
pub fn verify_contact() -> anyhow::Result<Report> {
    let mut r = Report::new("beam-contact");
    let s = CrossingSetup::default();
    let mut runs = Vec::new();
    for k in 1..=6 {
        runs.push(contact_crossing_study(&s, 10f64.powi(k), 4, 4)?);
    }
    let worst = runs
        .iter()
        .map(|q| ((q.force - q.linear_force) / q.linear_force).abs())
        .fold(0.0, f64::max);
    r.check(Check::at_most(
        "crossing cantilevers: max rel. difference of F to the small-deflection formula, eps_c = 1e1..1e6",
        worst,
        1e-5,
    ));
    r.check(Check::at_most(
        "crossing cantilevers: |number of contact points - 1| (all eps_c)",
        runs.iter()
            .map(|q| (q.points as f64 - 1.0).abs())
            .fold(0.0, f64::max),
        0.0,
    ));
    let n = runs.len();
    let pen_order = (runs[n - 2].penetration / runs[n - 1].penetration).log10();
    r.check(Check::at_least(
        "crossing cantilevers: penetration ~ eps_c^-p, p from eps_c 1e5 -> 1e6 (expected 1)",
        pen_order,
        0.99,
    ));
    // F(eps) -> F_inf at first order: successive differences shrink tenfold.
    // (Measured from the differences: the small-deflection F_inf is off by
    // the geometric effects of the tilted normal, ~1e-6, which would
    // swamp |F - F_inf| ~ 1 / (eps_c C) at eps_c = 1e6.)
    let f_inf = s.linear_force(f64::INFINITY);
    let f_order = ((runs[n - 2].force - runs[n - 3].force)
        / (runs[n - 1].force - runs[n - 2].force))
        .abs()
        .log10();
    r.check(Check::at_least(
        "crossing cantilevers: F(eps_c) converges at order p (successive differences, eps_c 1e4..1e6; expected 1)",
        f_order,
        0.99,
    ));
    let last = &runs[n - 1];
    r.check(Check::at_most(
        "crossing cantilevers: contact point on A, error of its offset from c (tilt - foreshortening) / tilt (eps_c = 1e6)",
        ((last.x_on_a - s.c - last.x_shift_expected) / last.x_shift_tilt).abs(),
        1e-3,
    ));
    r.detail("crossing_setup", s);
    r.detail("crossing_force_limit", f_inf);
    r.detail("crossing_runs", &runs);

    let mut impacts = Vec::new();
    for dt in [2e-3, 1e-3, 5e-4, 2.5e-4, 1.25e-4] {
        impacts.push(contact_impact_study(1e4, dt, 0.08, 5)?);
    }
    let last = impacts.last().expect("five runs");
    r.check(Check::at_least(
        "impact: contact happened (max force, N)",
        last.max_force,
        1.0,
    ));
    r.check(Check::at_most(
        "impact: max rel. linear momentum drift, all dt",
        impacts
            .iter()
            .map(|q| q.max_momentum_error)
            .fold(0.0, f64::max),
        1e-8,
    ));
    r.check(Check::at_most(
        "impact: max rel. total energy error, dt = 1.25e-4",
        last.max_energy_error,
        1e-4,
    ));
    // Least-squares slope of log(error) over log(dt) for the three finest
    // steps (the two coarsest resolve the ~0.04 s contact with < 40 steps
    // and are not yet asymptotic).
    let pts: Vec<(f64, f64)> = impacts[2..]
        .iter()
        .map(|q| (q.dt.ln(), q.max_energy_error.ln()))
        .collect();
    let (mx, my) = (
        pts.iter().map(|p| p.0).sum::<f64>() / pts.len() as f64,
        pts.iter().map(|p| p.1).sum::<f64>() / pts.len() as f64,
    );
    let e_order = pts.iter().map(|p| (p.0 - mx) * (p.1 - my)).sum::<f64>()
        / pts.iter().map(|p| (p.0 - mx).powi(2)).sum::<f64>();
    r.check(Check::at_least(
        "impact: energy error ~ dt^p, p fitted over dt 5e-4..1.25e-4 (second order expected)",
        e_order,
        1.5,
    ));
    r.detail("impact_runs", &impacts);

    let mut lines = Vec::new();
    for n in [8, 16, 32, 64] {
        lines.push(contact_winkler_study(n)?);
    }
    let rel =
        |w: &WinklerRun| ((w.penetration_mid - w.penetration_exact) / w.penetration_exact).abs();
    let fine = lines.last().expect("four runs");
    r.check(Check::at_most(
        "parallel beams (line contact): midspan penetration vs Winkler closed form, rel. error, 64 elements",
        rel(fine),
        1e-3,
    ));
    r.check(Check::at_least(
        "parallel beams: error ratio 16 -> 32 elements (converging)",
        rel(&lines[1]) / rel(&lines[2]),
        2.0,
    ));
    r.check(Check::at_most(
        "parallel beams: |sum of contact forces - (q L + P)| / (q L + P), 64 elements",
        ((fine.total_contact_force - fine.applied_force) / fine.applied_force).abs(),
        1e-8,
    ));
    r.detail("winkler_runs", &lines);
    Ok(r)
}
