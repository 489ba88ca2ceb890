//! Beam input (`constant/beamProperties`) as serde structs, their
//! validation, and the construction of a [`BeamSystem`] from them.
//!
//! Every struct denies unknown fields so typos are named. Non-physical
//! values are rejected with the path of the entry, e.g.
//! `beams.flag.material.E: must be > 0 (got -1)`.
//!
//! Load factors: a load or prescribed value without a `function` is
//! ramped linearly over a static analysis (t / endTime) and constant (1) in
//! a dynamic one.

// `!(x > 0.0)` on purpose: NaN must fail the positivity checks.
#![allow(clippy::neg_cmp_op_on_partial_ord)]

use std::collections::BTreeMap;

use serde::Deserialize;

use crate::foam::de::{deserialize_tagged, Tagged};

use super::cases;
use super::stent::{self, StentParams, StentPattern};
use super::suspension::{self, Orientation, SuspensionParams};
use super::rotation as rot;
use super::system::*;
use crate::function::TimeFunction;
use super::BeamError;

/// The whole beam input.
#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct BeamProperties {
    /// Beams by name.
    pub beams: BTreeMap<String, BeamConfig>,
    /// Joints between beam nodes at the same position.
    #[serde(default)]
    pub joints: Vec<JointConfig>,
    /// Gravitational acceleration (m/s^2) acting on rho A of every beam (default 0).
    #[serde(default)]
    pub gravity: [f64; 3],
    #[serde(default)]
    pub analysis: AnalysisConfig,
    #[serde(default)]
    pub newton: NewtonConfig,
    /// Named node monitors.
    #[serde(default)]
    pub monitors: BTreeMap<String, MonitorConfig>,
    /// Beam-to-beam contact; absent: no contact search at all.
    #[serde(default)]
    pub contact: Option<ContactConfig>,
    /// A quasi-static stage before the run; absent: none.
    #[serde(default)]
    pub prestage: Option<PrestageConfig>,
}

/// `prestage { steps 20; endTime 0.1; }`: a quasi-static stage run when the
/// model is built, before time 0 of the run. The loads and prescribed
/// values act with their functions from t = 0 to `endTime` in `steps`
/// equal load steps (no inertia, no fluid; a load without `function` is
/// ramped as t / endTime). Then every DoF of every beam is held at the
/// state reached (all DoFs prescribed: the run takes no beam solve and no
/// force can move the beams), and the run starts from it at its own time 0.
/// The stent expands this way before the flow sees it.
#[derive(Clone, Debug, Deserialize, PartialEq)]
#[serde(deny_unknown_fields, rename_all = "camelCase")]
pub struct PrestageConfig {
    pub steps: usize,
    pub end_time: f64,
}

/// `contact { penalty 1e5; beams (a b); }`: penalty contact
/// ([`super::contact`]) between circular sections of different beams.
#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields, rename_all = "camelCase")]
pub struct ContactConfig {
    /// Penalty eps_c: contact force per unit penetration (N/m) for
    /// point-to-point, per unit length and penetration (N/m^2) for
    /// Gauss-point-to-segment. Required; the penetration is about force / eps_c.
    pub penalty: f64,
    /// `pointToPoint` (default; beams crossing at an angle) or
    /// `gaussPointToSegment` (line contact; nearly parallel beams).
    #[serde(default)]
    pub formulation: ContactFormulationName,
    /// Gauss points per slave element for `gaussPointToSegment` (default 5).
    #[serde(default)]
    pub gauss_points: Option<usize>,
    /// Beams that take part (default: all). A beam's radius is its
    /// section `radius`, or sqrt(area / pi).
    #[serde(default)]
    pub beams: Option<Vec<String>>,
}

/// Contact formulation names in beamProperties.
#[derive(Clone, Copy, Debug, Default, Deserialize, PartialEq, Eq)]
#[serde(rename_all = "camelCase")]
pub enum ContactFormulationName {
    #[default]
    PointToPoint,
    GaussPointToSegment,
}

/// Element formulation.
#[derive(Clone, Copy, Debug, Deserialize, PartialEq, Eq)]
pub enum ElementName {
    #[serde(rename = "TF", alias = "torsionFree")]
    TorsionFree,
    #[serde(rename = "SR", alias = "simoReissner")]
    SimoReissner,
}

#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct BeamConfig {
    pub element: ElementName,
    pub geometry: GeometryConfig,
    pub material: MaterialConfig,
    pub section: SectionConfig,
    #[serde(default)]
    pub dirichlet: Vec<DirichletConfig>,
    #[serde(default)]
    pub loads: Vec<LoadConfig>,
    /// Prescribed rigid rotation of the whole beam.
    #[serde(default, rename = "rigidRotation")]
    pub rigid_rotation: Option<RigidRotationConfig>,
}

/// Stress-free centreline geometry.
#[derive(Clone, Debug, Deserialize)]
#[serde(remote = "Self", rename_all = "camelCase", deny_unknown_fields)]
pub enum GeometryConfig {
    /// Straight line from `start` to `end`.
    Line {
        start: [f64; 3],
        end: [f64; 3],
        elements: usize,
    },
    /// Circular arc from `start` with unit `tangent`, turning right-handedly
    /// about `axis` by `angle` degrees on `radius`.
    Arc {
        start: [f64; 3],
        tangent: [f64; 3],
        axis: [f64; 3],
        radius: f64,
        angle: f64,
        elements: usize,
    },
    /// Straight segments through `points`, `elements` per segment; corners
    /// are rigid joints (SR only).
    Polyline {
        points: Vec<[f64; 3]>,
        elements: usize,
    },
    /// Explicit nodes; tangents default to the Catmull–Rom directions.
    Nodes {
        positions: Vec<[f64; 3]>,
        #[serde(default)]
        tangents: Option<Vec<[f64; 3]>>,
    },
    /// A closed-cell stent on a cylinder ([`super::stent`]): `rings`
    /// zig-zag rings of `cellsPerRing` cells, `ringHeight` high, joined by
    /// `connectors` axial connectors per pair of rings, `length` from the
    /// first ring's troughs (at `origin`, on the axis) to the last ring's
    /// crests; straight struts rigidly joined at the vertices (SR only).
    #[serde(rename_all = "camelCase")]
    Stent {
        origin: [f64; 3],
        axis: [f64; 3],
        radius: f64,
        length: f64,
        rings: usize,
        cells_per_ring: usize,
        ring_height: f64,
        connectors: usize,
        strut_elements: usize,
        connector_elements: usize,
    },
    /// A fibre suspension ([`super::suspension`]): `count` straight fibres
    /// of `length` with `elements` elements each, placed at random
    /// (`seed`) without overlap in the box `region`, `orientation` random
    /// or aligned with `direction`; `gap` (default 0) is the smallest
    /// distance between two fibres' surfaces, the section's radius their
    /// radius. Fibre k is the beam's segment k: `node (k 0)` is its start,
    /// and every fibre is a contact body of its own.
    #[serde(rename_all = "camelCase")]
    Suspension {
        count: usize,
        length: f64,
        elements: usize,
        region: RegionConfig,
        orientation: OrientationName,
        #[serde(default)]
        direction: Option<[f64; 3]>,
        #[serde(default = "default_seed")]
        seed: u64,
        #[serde(default)]
        gap: f64,
    },
}

/// `region { min (x y z); max (x y z); }`: an axis-aligned box.
#[derive(Clone, Debug, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct RegionConfig {
    pub min: [f64; 3],
    pub max: [f64; 3],
}

/// How the fibres of a suspension point.
#[derive(Clone, Copy, Debug, Deserialize, PartialEq, Eq)]
#[serde(rename_all = "camelCase")]
pub enum OrientationName {
    /// Uniform on the unit sphere.
    Random,
    /// All along `direction`.
    Aligned,
}

fn default_seed() -> u64 {
    1
}

/// Read tag first (`{ type line; ... }`), so errors name the inner entry.
impl Tagged for GeometryConfig {
    const VARIANTS: &'static [&'static str] = &["line", "arc", "polyline", "nodes", "stent", "suspension"];
    fn variant<'de, D: serde::Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        GeometryConfig::deserialize(d)
    }
}

impl<'de> Deserialize<'de> for GeometryConfig {
    fn deserialize<D: serde::Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        deserialize_tagged(d)
    }
}

/// Isotropic linear elastic material.
#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct MaterialConfig {
    /// Young's modulus (Pa).
    #[serde(rename = "E")]
    pub youngs_modulus: f64,
    /// Shear modulus (Pa); or give `nu`.
    #[serde(rename = "G", default)]
    pub shear_modulus: Option<f64>,
    /// Poisson's ratio (G = E / (2 (1 + nu))); default 0.3 when neither G nor nu is given.
    #[serde(default)]
    pub nu: Option<f64>,
    /// Density (kg/m^3).
    pub rho: f64,
}

/// Cross-section: a circle of `radius`, or explicit constants.
#[derive(Clone, Debug, Deserialize, Default)]
#[serde(deny_unknown_fields, rename_all = "camelCase")]
pub struct SectionConfig {
    /// Radius of a circular section (m).
    pub radius: Option<f64>,
    /// Area (m^2).
    pub area: Option<f64>,
    /// Second moments of area about g2, g3 (m^4).
    pub i2: Option<f64>,
    pub i3: Option<f64>,
    /// Torsion constant (m^4).
    pub it: Option<f64>,
    /// Shear correction factor (default 1).
    pub shear_factor: Option<f64>,
    /// Mass moments of inertia per unit length [polar, 2, 3] (kg m); default rho (I2 + I3, I2, I3).
    pub rotational_inertia: Option<[f64; 3]>,
    /// The radius beam-to-beam contact and the crossSection coupling see
    /// (m), when it is not the section's own: beams whose stiffness and
    /// mass are given by `area`, `i2`, `i3` of a section that is not the
    /// circle they touch with (4C's `INTERACTIONRADIUS`). Default:
    /// `radius`, or sqrt(area / pi).
    pub interaction_radius: Option<f64>,
}

impl SectionConfig {
    /// The radius of the beam as other bodies see it: `interactionRadius`,
    /// else `radius`, else sqrt(area / pi); None without any of them.
    pub fn interaction_radius(&self) -> Option<f64> {
        self.interaction_radius
            .or(self.radius)
            .or_else(|| self.area.map(|a| (a / std::f64::consts::PI).sqrt()))
    }
}

/// A node of a beam: "start", "end", an index along the beam, or
/// `(segment node)`: node `node` of segment `segment` of a polyline or a
/// stent (a stent's segments in the order of [`super::stent`]: ring 0's
/// struts first, so `(j 0)` is vertex j of the first ring).
#[derive(Clone, Debug, Deserialize, PartialEq)]
#[serde(untagged)]
pub enum NodeSel {
    Index(usize),
    Name(String),
    Segment([usize; 2]),
}

/// A time function: a constant, a table of (t, value) pairs (strictly
/// increasing t, clamped outside), or an expression of `t` in the fluid's
/// syntax (e.g. `"0.5*(1-cos(2*pi*t))"`); read into a [`TimeFunction`].
#[derive(Clone, Debug, Deserialize, PartialEq)]
#[serde(untagged)]
pub enum TimeFnConfig {
    Constant(f64),
    Table(Vec<[f64; 2]>),
    Expression(String),
}

impl TimeFnConfig {
    fn build(&self, entry: &str) -> Result<TimeFunction, BeamError> {
        match self {
            TimeFnConfig::Constant(c) => Ok(TimeFunction::Constant(*c)),
            TimeFnConfig::Table(t) => TimeFunction::table(t.iter().map(|p| (p[0], p[1])).collect()),
            TimeFnConfig::Expression(e) => TimeFunction::expression(e),
        }
        .map_err(|e| BeamError::config(entry, e.to_string()))
    }
}

/// Prescribed DoF components of one node.
#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct DirichletConfig {
    pub node: NodeSel,
    /// Components: x y z (position), tx ty tz (tangent), rx ry rz (rotation
    /// vector), or the groups position, tangent, rotation, clamp (position
    /// and rotation for SR, position and tangent for TF). Fixing all three
    /// tangent components also fixes |r'|, i.e. the axial strain at that
    /// node; an SR clamp leaves the tangent (shear) free.
    pub dofs: Vec<String>,
    /// Displacement / tangent change / rotation component as a function of time (default 0).
    #[serde(default)]
    pub value: Option<TimeFnConfig>,
}

#[derive(Clone, Debug, Deserialize)]
#[serde(remote = "Self", rename_all = "camelCase", deny_unknown_fields)]
pub enum LoadConfig {
    /// Dead force at a node (N).
    PointForce {
        node: NodeSel,
        force: [f64; 3],
        #[serde(default)]
        function: Option<TimeFnConfig>,
    },
    /// Moment at a node (N m).
    PointMoment {
        node: NodeSel,
        moment: [f64; 3],
        #[serde(default)]
        function: Option<TimeFnConfig>,
    },
    /// Dead load per unit reference length on the whole beam (N/m).
    LineLoad {
        q: [f64; 3],
        #[serde(default)]
        function: Option<TimeFnConfig>,
    },
    /// Dead radial load per unit reference length, p f(t) (X - c)_perp:
    /// `p` (N/m^2) times the distance vector of the reference centreline
    /// point X from the axis through `centre` along `axis` (an internal
    /// pressure load on a tube-shaped structure such as a stent).
    RadialLineLoad {
        centre: [f64; 3],
        axis: [f64; 3],
        p: f64,
        #[serde(default)]
        function: Option<TimeFnConfig>,
    },
}

/// Read tag first (`{ type pointForce; ... }`), so errors name the inner entry.
impl Tagged for LoadConfig {
    const VARIANTS: &'static [&'static str] = &["pointForce", "pointMoment", "lineLoad", "radialLineLoad"];
    fn variant<'de, D: serde::Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        LoadConfig::deserialize(d)
    }
}

impl<'de> Deserialize<'de> for LoadConfig {
    fn deserialize<D: serde::Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        deserialize_tagged(d)
    }
}

#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RigidRotationConfig {
    pub centre: [f64; 3],
    pub axis: [f64; 3],
    /// Angular velocity (rad/s).
    pub omega: TimeFnConfig,
}

#[derive(Clone, Copy, Debug, Deserialize, PartialEq, Eq)]
#[serde(rename_all = "camelCase")]
pub enum JointKindConfig {
    Rigid,
    Position,
    #[serde(rename = "C1")]
    C1,
}

#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct JointConfig {
    pub beams: [String; 2],
    pub nodes: [NodeSel; 2],
    pub kind: JointKindConfig,
}

#[derive(Clone, Debug, Deserialize, PartialEq)]
#[serde(remote = "Self", rename_all = "camelCase", deny_unknown_fields)]
pub enum AnalysisConfig {
    /// Quasi-static, inertia off: `steps` load steps to `endTime` (default 1).
    Static {
        steps: usize,
        #[serde(default = "one", rename = "endTime")]
        end_time: f64,
    },
    /// Generalized-alpha with step `dt` to `endTime`; rhoInf default 1.
    Dynamic {
        dt: f64,
        #[serde(rename = "endTime")]
        end_time: f64,
        #[serde(default = "one", rename = "rhoInf")]
        rho_inf: f64,
    },
}

/// Read tag first (`{ type static; ... }`), so errors name the inner entry.
impl Tagged for AnalysisConfig {
    const VARIANTS: &'static [&'static str] = &["static", "dynamic"];
    fn variant<'de, D: serde::Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        AnalysisConfig::deserialize(d)
    }
}

impl<'de> Deserialize<'de> for AnalysisConfig {
    fn deserialize<D: serde::Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        deserialize_tagged(d)
    }
}

fn one() -> f64 {
    1.0
}

impl Default for AnalysisConfig {
    fn default() -> Self {
        AnalysisConfig::Static {
            steps: 1,
            end_time: 1.0,
        }
    }
}

#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields, rename_all = "camelCase", default)]
pub struct NewtonConfig {
    pub max_iterations: usize,
    pub residual_tol: f64,
    pub increment_tol: f64,
    /// Halvings of one Newton update when the residual norm did not
    /// decrease (backtracking line search); 0 switches it off. Default: 8
    /// with `contact` (penalty contact switching on and off between
    /// iterations otherwise cycles), else 0 (the residual norm of a large
    /// deflection grows on the way to convergence).
    pub line_search_cuts: Option<usize>,
}

impl Default for NewtonConfig {
    fn default() -> Self {
        let n = NewtonParams::default();
        NewtonConfig {
            max_iterations: n.max_iterations,
            residual_tol: n.residual_tol,
            increment_tol: n.increment_tol,
            line_search_cuts: None,
        }
    }
}

#[derive(Clone, Copy, Debug, Deserialize, PartialEq, Eq)]
#[serde(rename_all = "camelCase")]
pub enum MonitorQuantity {
    Position,
    Displacement,
    Velocity,
}

#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct MonitorConfig {
    pub beam: String,
    pub node: NodeSel,
    pub quantity: MonitorQuantity,
}

/// A resolved monitor.
#[derive(Clone, Debug)]
pub struct Monitor {
    pub name: String,
    pub node: NodeRef,
    pub quantity: MonitorQuantity,
}

/// The analysis a configuration asks for.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Analysis {
    Static { steps: usize, end_time: f64 },
    Dynamic { dt: f64, end_time: f64 },
}

fn positive(entry: &str, what: &str, v: f64) -> Result<(), BeamError> {
    if v > 0.0 && v.is_finite() {
        Ok(())
    } else {
        Err(BeamError::config(
            format!("{entry}.{what}"),
            format!("must be > 0 (got {v})"),
        ))
    }
}

fn unit(entry: &str, what: &str, v: [f64; 3]) -> Result<[f64; 3], BeamError> {
    let n = rot::dot(v, v).sqrt();
    if n > 0.0 && n.is_finite() {
        Ok(rot::scalef(v, 1.0 / n))
    } else {
        Err(BeamError::config(
            format!("{entry}.{what}"),
            "must be a non-zero vector",
        ))
    }
}

impl SectionConfig {
    /// (area, i2, i3, it) with the circle's values where `radius` is given.
    fn constants(&self, entry: &str) -> Result<(f64, f64, f64, f64), BeamError> {
        let e = format!("{entry}.section");
        let (a, i2, i3, it) = match (self.radius, self.area) {
            (Some(r), None) => {
                positive(&e, "radius", r)?;
                let i = std::f64::consts::PI * r.powi(4) / 4.0;
                (
                    std::f64::consts::PI * r * r,
                    self.i2.unwrap_or(i),
                    self.i3.unwrap_or(i),
                    self.it.unwrap_or(2.0 * i),
                )
            }
            (None, Some(a)) => {
                let need = |v: Option<f64>, n: &str| {
                    v.ok_or_else(|| {
                        BeamError::config(format!("{e}.{n}"), "required when 'area' is given")
                    })
                };
                let (i2, i3) = (need(self.i2, "i2")?, need(self.i3, "i3")?);
                (a, i2, i3, need(self.it, "it")?)
            }
            (Some(_), Some(_)) => {
                return Err(BeamError::config(
                    e,
                    "give either 'radius' or 'area', not both",
                ))
            }
            (None, None) => {
                return Err(BeamError::config(
                    e,
                    "give 'radius' or 'area' (with i2, i3, it)",
                ))
            }
        };
        positive(&e, "area", a)?;
        if let Some(r) = self.interaction_radius {
            positive(&e, "interactionRadius", r)?;
        }
        positive(&e, "i2", i2)?;
        positive(&e, "i3", i3)?;
        positive(&e, "it", it)?;
        if let Some(k) = self.shear_factor {
            positive(&e, "shearFactor", k)?;
        }
        if let Some(ri) = self.rotational_inertia {
            for (k, v) in ri.iter().enumerate() {
                if !(*v >= 0.0) {
                    return Err(BeamError::config(
                        format!("{e}.rotationalInertia"),
                        format!("component {k} must be >= 0 (got {v})"),
                    ));
                }
            }
        }
        Ok((a, i2, i3, it))
    }
}

impl BeamConfig {
    fn props(&self, entry: &str) -> Result<SectionProps, BeamError> {
        let m = &self.material;
        let e = format!("{entry}.material");
        positive(&e, "E", m.youngs_modulus)?;
        positive(&e, "rho", m.rho)?;
        let g = match (m.shear_modulus, m.nu) {
            (Some(g), None) => g,
            (None, Some(nu)) => {
                if !(nu > -1.0 && nu < 0.5) {
                    return Err(BeamError::config(
                        format!("{e}.nu"),
                        format!("must lie in (-1, 0.5) (got {nu})"),
                    ));
                }
                m.youngs_modulus / (2.0 * (1.0 + nu))
            }
            (None, None) => m.youngs_modulus / 2.6,
            (Some(_), Some(_)) => {
                return Err(BeamError::config(e, "give either 'G' or 'nu', not both"))
            }
        };
        positive(&e, "G", g)?;
        let (a, i2, i3, it) = self.section.constants(entry)?;
        let k = self.section.shear_factor.unwrap_or(1.0);
        let ee = m.youngs_modulus;
        Ok(SectionProps {
            ea: ee * a,
            ga: [k * g * a, k * g * a],
            git: g * it,
            ei: [ee * i2, ee * i3],
            rho_a: m.rho * a,
            rho_i: self.section.rotational_inertia.unwrap_or([
                m.rho * (i2 + i3),
                m.rho * i2,
                m.rho * i3,
            ]),
        })
    }

    /// Beam specs (several for a polyline: one per segment) and the joints between them.
    fn specs(
        &self,
        name: &str,
        entry: &str,
        element: ElementType,
        props: SectionProps,
    ) -> Result<SegmentedBeam, BeamError> {
        let g = format!("{entry}.geometry");
        let elements_ok = |n: usize| {
            if n == 0 {
                Err(BeamError::config(format!("{g}.elements"), "must be >= 1"))
            } else {
                Ok(())
            }
        };
        let spec = |nodes, triads| BeamSpec {
            name: name.to_string(),
            element,
            props,
            nodes,
            triads,
        };
        match &self.geometry {
            GeometryConfig::Line {
                start,
                end,
                elements,
            } => {
                elements_ok(*elements)?;
                let d = rot::sub(*end, *start);
                if !(rot::dot(d, d) > 0.0) {
                    return Err(BeamError::config(g, "zero-length beam (start == end)"));
                }
                Ok((
                    vec![spec(cases::line_nodes(*start, *end, *elements), None)],
                    vec![],
                ))
            }
            GeometryConfig::Arc {
                start,
                tangent,
                axis,
                radius,
                angle,
                elements,
            } => {
                elements_ok(*elements)?;
                positive(&g, "radius", *radius)?;
                if !(angle.abs() > 0.0) {
                    return Err(BeamError::config(
                        format!("{g}.angle"),
                        "zero-length beam (angle 0)",
                    ));
                }
                let t = unit(&g, "tangent", *tangent)?;
                let mut ax = unit(&g, "axis", *axis)?;
                // Keep only the part of the axis normal to the tangent.
                ax = unit(&g, "axis", rot::sub(ax, rot::scalef(t, rot::dot(ax, t))))?;
                if element == ElementType::TorsionFree {
                    return Err(BeamError::config(entry, "the torsion-free element needs a straight stress-free beam; use SR for an arc"));
                }
                let (nodes, tn, tm) =
                    cases::arc_nodes(*start, t, ax, *radius, angle.to_radians(), *elements);
                Ok((vec![spec(nodes, Some((tn, tm)))], vec![]))
            }
            GeometryConfig::Polyline { points, elements } => {
                elements_ok(*elements)?;
                if points.len() < 2 {
                    return Err(BeamError::config(
                        format!("{g}.points"),
                        "needs at least two points",
                    ));
                }
                let mut specs = Vec::new();
                let mut joints = Vec::new();
                for (k, w) in points.windows(2).enumerate() {
                    let d = rot::sub(w[1], w[0]);
                    if !(rot::dot(d, d) > 0.0) {
                        return Err(BeamError::config(
                            format!("{g}.points"),
                            format!("zero-length segment {k}"),
                        ));
                    }
                    if k > 0 {
                        let prev = rot::sub(w[0], points[k - 1]);
                        let kink = rot::dot(rot::cross(prev, d), rot::cross(prev, d)).sqrt()
                            > 1e-12 * rot::dot(prev, prev).sqrt() * rot::dot(d, d).sqrt();
                        if kink && element == ElementType::TorsionFree {
                            return Err(BeamError::config(format!("{g}.points"), format!("corner at point {k}: the torsion-free element cannot carry a kink; use SR")));
                        }
                        joints.push((
                            NodeRef { beam: k - 1, node: *elements },
                            NodeRef { beam: k, node: 0 },
                        ));
                    }
                    let mut s = spec(cases::line_nodes(w[0], w[1], *elements), None);
                    s.name = format!("{name}[{k}]");
                    specs.push(s);
                }
                Ok((specs, joints))
            }
            GeometryConfig::Nodes {
                positions,
                tangents,
            } => {
                if positions.len() < 2 {
                    return Err(BeamError::config(
                        format!("{g}.positions"),
                        "needs at least two nodes",
                    ));
                }
                let n = positions.len();
                let tangents: Vec<[f64; 3]> = match tangents {
                    Some(t) if t.len() == n => t
                        .iter()
                        .map(|v| unit(&g, "tangents", *v))
                        .collect::<Result<_, _>>()?,
                    Some(t) => {
                        return Err(BeamError::config(
                            format!("{g}.tangents"),
                            format!("expected {n} tangents, got {}", t.len()),
                        ))
                    }
                    None => (0..n)
                        .map(|k| {
                            unit(
                                &g,
                                "positions",
                                rot::sub(
                                    positions[(k + 1).min(n - 1)],
                                    positions[k.saturating_sub(1)],
                                ),
                            )
                        })
                        .collect::<Result<_, _>>()?,
                };
                for k in 1..n {
                    let d = rot::sub(positions[k], positions[k - 1]);
                    if !(rot::dot(d, d) > 0.0) {
                        return Err(BeamError::config(
                            format!("{g}.positions"),
                            format!("nodes {} and {k} coincide", k - 1),
                        ));
                    }
                }
                if element == ElementType::TorsionFree {
                    for k in 1..n {
                        if rot::dot(tangents[k], tangents[0]) < 1.0 - 1e-10 {
                            return Err(BeamError::config(
                                entry,
                                "the torsion-free element needs a straight stress-free beam",
                            ));
                        }
                    }
                }
                Ok((
                    vec![spec(
                        positions.iter().copied().zip(tangents).collect(),
                        None,
                    )],
                    vec![],
                ))
            }
            GeometryConfig::Stent { .. } => {
                if element == ElementType::TorsionFree {
                    return Err(BeamError::config(
                        entry,
                        "a stent's struts meet at kinks, which the torsion-free element cannot carry; use SR",
                    ));
                }
                let pattern = StentPattern::new(&self.stent_params().expect("stent geometry"))
                    .map_err(|e| BeamError::config(format!("{g}.{}", e.field), e.message))?;
                let specs = pattern
                    .segments
                    .iter()
                    .enumerate()
                    .map(|(k, seg)| {
                        let mut s = spec(cases::line_nodes(seg.start, seg.end, seg.elements), None);
                        s.name = format!("{name}[{k}]");
                        s
                    })
                    .collect();
                // Each vertex's first end is the earliest spec: the others
                // borrow its DoFs (see BeamSystem::new).
                let node = |(s, end): stent::SegmentEnd| NodeRef {
                    beam: s,
                    node: if end { pattern.segments[s].elements } else { 0 },
                };
                let joints = pattern
                    .vertices
                    .iter()
                    .flat_map(|v| v[1..].iter().map(|&e| (node(v[0]), node(e))))
                    .collect();
                Ok((specs, joints))
            }
            GeometryConfig::Suspension { elements, .. } => {
                elements_ok(*elements)?;
                let p = self.suspension_params(entry)?.expect("suspension geometry");
                let fibres = suspension::place(&p)
                    .map_err(|e| BeamError::config(format!("{g}.{}", e.field), e.message))?;
                let specs = fibres
                    .iter()
                    .enumerate()
                    .map(|(k, f)| {
                        let mut s = spec(cases::line_nodes(f.start, f.end, *elements), None);
                        s.name = format!("{name}[{k}]");
                        s
                    })
                    .collect();
                Ok((specs, vec![]))
            }
        }
    }

    /// The suspension parameters of a `suspension` geometry (None for
    /// another geometry); the radius is the section's interaction radius.
    fn suspension_params(&self, entry: &str) -> Result<Option<SuspensionParams>, BeamError> {
        let GeometryConfig::Suspension {
            count,
            length,
            region,
            orientation,
            direction,
            seed,
            gap,
            ..
        } = &self.geometry
        else {
            return Ok(None);
        };
        let g = format!("{entry}.geometry");
        let orientation = match (orientation, direction) {
            (OrientationName::Random, None) => Orientation::Random,
            (OrientationName::Aligned, Some(d)) => Orientation::Aligned(*d),
            (OrientationName::Random, Some(_)) => {
                return Err(BeamError::config(
                    format!("{g}.direction"),
                    "only used with 'orientation aligned'",
                ))
            }
            (OrientationName::Aligned, None) => {
                return Err(BeamError::config(
                    format!("{g}.direction"),
                    "required with 'orientation aligned'",
                ))
            }
        };
        let radius = self.section.interaction_radius().ok_or_else(|| {
            BeamError::config(format!("{entry}.section"), "a suspension needs the fibres' radius: give 'radius' (or 'interactionRadius')")
        })?;
        Ok(Some(SuspensionParams {
            count: *count,
            length: *length,
            radius,
            gap: *gap,
            min: region.min,
            max: region.max,
            orientation,
            seed: *seed,
        }))
    }

    /// The stent parameters of a `stent` geometry.
    fn stent_params(&self) -> Option<StentParams> {
        match &self.geometry {
            GeometryConfig::Stent {
                origin,
                axis,
                radius,
                length,
                rings,
                cells_per_ring,
                ring_height,
                connectors,
                strut_elements,
                connector_elements,
            } => Some(StentParams {
                origin: *origin,
                axis: *axis,
                radius: *radius,
                length: *length,
                rings: *rings,
                cells_per_ring: *cells_per_ring,
                ring_height: *ring_height,
                connectors: *connectors,
                strut_elements: *strut_elements,
                connector_elements: *connector_elements,
            }),
            _ => None,
        }
    }
}

/// The specs of one configured beam (one per polyline or stent segment)
/// and the pairs of nodes rigidly joined between them (`NodeRef::beam`
/// counts the beam's own specs from 0).
type SegmentedBeam = (Vec<BeamSpec>, Vec<(NodeRef, NodeRef)>);

/// Node index along a (possibly segmented) beam -> NodeRef.
struct BeamNodes {
    /// The first spec index of the beam.
    first: usize,
    /// Nodes (elements + 1) of each of its specs.
    sizes: Vec<usize>,
    /// A polyline: each segment's last node is the next one's first, and
    /// counts once. Otherwise (a stent) the nodes of the specs are counted
    /// one spec after the other.
    chained: bool,
}

impl BeamNodes {
    fn segments(&self) -> usize {
        self.sizes.len()
    }
    fn count(&self) -> usize {
        let all: usize = self.sizes.iter().sum();
        if self.chained {
            all + 1 - self.sizes.len()
        } else {
            all
        }
    }
    fn resolve(&self, sel: &NodeSel, entry: &str) -> Result<NodeRef, BeamError> {
        let n = self.count();
        if let NodeSel::Segment([k, i]) = *sel {
            let Some(&m) = self.sizes.get(k) else {
                return Err(BeamError::config(
                    entry,
                    format!("segment {k} does not exist (the beam has {} segments)", self.sizes.len()),
                ));
            };
            if i >= m {
                return Err(BeamError::config(
                    entry,
                    format!("node {i} of segment {k} does not exist (the segment has {m} nodes)"),
                ));
            }
            return Ok(NodeRef {
                beam: self.first + k,
                node: i,
            });
        }
        let i = match sel {
            NodeSel::Index(i) if *i < n => *i,
            NodeSel::Index(i) => {
                return Err(BeamError::config(
                    entry,
                    format!("node {i} does not exist (the beam has {n} nodes)"),
                ))
            }
            NodeSel::Name(s) if s == "start" => 0,
            NodeSel::Name(s) if s == "end" => n - 1,
            NodeSel::Name(s) => {
                return Err(BeamError::config(
                    entry,
                    format!("unknown node '{s}'; use start, end, an index or (segment node)"),
                ))
            }
            NodeSel::Segment(_) => unreachable!("resolved above"),
        };
        let mut i = i;
        let last = self.sizes.len() - 1;
        for (k, &m) in self.sizes.iter().enumerate() {
            let span = if self.chained && k < last { m - 1 } else { m };
            if i < span {
                return Ok(NodeRef {
                    beam: self.first + k,
                    node: i,
                });
            }
            i -= span;
        }
        unreachable!("node index checked against count()")
    }
}

/// A configured beam model: the system plus its analysis and monitors.
#[derive(Clone, Debug)]
pub struct BeamModel {
    pub system: BeamSystem,
    pub analysis: Analysis,
    pub monitors: Vec<Monitor>,
    /// The rings of every `stent` beam (for [`BeamModel::ring_radii`]).
    pub stents: Vec<StentLayout>,
    /// The quasi-static stage run when the model was built (`prestage`).
    pub prestage: Option<PrestageSummary>,
}

/// The rings of one `stent` beam: the vertex nodes of each ring.
#[derive(Clone, Debug)]
pub struct StentLayout {
    pub beam: String,
    pub origin: [f64; 3],
    /// Unit axis.
    pub axis: [f64; 3],
    /// The vertices of each ring.
    pub rings: Vec<Vec<NodeRef>>,
    /// All nodes of each ring's struts (vertices and inner nodes).
    pub ring_nodes: Vec<Vec<NodeRef>>,
}

/// The radius of one stent ring: distances of its vertices from the axis.
#[derive(Clone, Debug, PartialEq)]
pub struct RingRadius {
    pub beam: String,
    pub ring: usize,
    /// Mean axial position of the ring's vertices (from the stent's origin).
    pub axial: f64,
    pub mean: f64,
    pub min: f64,
    pub max: f64,
    /// The largest distance of any node of the ring's struts (a strut
    /// between two vertices bows out under the radial load).
    pub outer: f64,
}

/// What the `prestage` did: its load steps and end time.
#[derive(Clone, Debug, PartialEq)]
pub struct PrestageSummary {
    pub end_time: f64,
    pub steps: Vec<StepReport>,
}

impl PrestageSummary {
    /// Newton iterations of all load steps.
    pub fn iterations(&self) -> usize {
        self.steps.iter().map(|s| s.iterations).sum()
    }
}

/// One monitor sample.
#[derive(Clone, Debug, PartialEq)]
pub struct MonitorSample {
    pub time: f64,
    pub values: Vec<(String, [f64; 3])>,
}

/// The analysis and its rho_inf (1 for a static analysis).
fn read_analysis(cfg: &BeamProperties) -> Result<(Analysis, f64), BeamError> {
    let analysis = match cfg.analysis {
        AnalysisConfig::Static { steps, end_time } => {
            if steps == 0 {
                return Err(BeamError::config("analysis.steps", "must be >= 1"));
            }
            positive("analysis", "endTime", end_time)?;
            Analysis::Static { steps, end_time }
        }
        AnalysisConfig::Dynamic {
            dt,
            end_time,
            rho_inf,
        } => {
            positive("analysis", "dt", dt)?;
            positive("analysis", "endTime", end_time)?;
            if !(0.0..=1.0).contains(&rho_inf) {
                return Err(BeamError::config(
                    "analysis.rhoInf",
                    format!("must lie in [0, 1] (got {rho_inf})"),
                ));
            }
            Analysis::Dynamic { dt, end_time }
        }
    };
    let rho_inf = match cfg.analysis {
        AnalysisConfig::Dynamic { rho_inf, .. } => rho_inf,
        _ => 1.0,
    };
    Ok((analysis, rho_inf))
}

/// The specs of all beams, the joints at polyline corners, and the node
/// index of every configured beam by name.
type ReadBeams<'a> = (Vec<BeamSpec>, Vec<Joint>, BTreeMap<&'a str, BeamNodes>);

/// The beams as specs (a polyline beam gives one spec per segment, joined
/// at its inner corners) and the node index of every configured beam.
fn read_beams(cfg: &BeamProperties) -> Result<ReadBeams<'_>, BeamError> {
    if cfg.beams.is_empty() {
        return Err(BeamError::config("beams", "no beams defined"));
    }
    let mut specs: Vec<BeamSpec> = Vec::new();
    let mut joints: Vec<Joint> = Vec::new();
    let mut index: BTreeMap<&str, BeamNodes> = BTreeMap::new();
    for (name, b) in &cfg.beams {
        let entry = format!("beams.{name}");
        let element = match b.element {
            ElementName::TorsionFree => ElementType::TorsionFree,
            ElementName::SimoReissner => ElementType::SimoReissner,
        };
        let props = b.props(&entry)?;
        let (s, inner) = b.specs(name, &entry, element, props)?;
        let first = specs.len();
        for (a, c) in inner {
            let kind = if element == ElementType::SimoReissner {
                JointKind::Rigid
            } else {
                JointKind::PositionTangent
            };
            let global = |r: NodeRef| NodeRef {
                beam: first + r.beam,
                node: r.node,
            };
            joints.push(Joint {
                a: global(a),
                b: global(c),
                kind,
            });
        }
        index.insert(
            name,
            BeamNodes {
                first,
                sizes: s.iter().map(|b| b.nodes.len()).collect(),
                chained: !matches!(
                    b.geometry,
                    GeometryConfig::Stent { .. } | GeometryConfig::Suspension { .. }
                ),
            },
        );
        specs.extend(s);
    }
    Ok((specs, joints, index))
}

/// The node index of beam `name`, or an error listing the known beams.
fn find_beam<'a>(cfg: &BeamProperties, index: &'a BTreeMap<&str, BeamNodes>, name: &str, entry: &str) -> Result<&'a BeamNodes, BeamError> {
    index.get(name).ok_or_else(|| {
        BeamError::config(
            entry,
            format!(
                "unknown beam '{name}'; known: {}",
                cfg.beams.keys().cloned().collect::<Vec<_>>().join(", ")
            ),
        )
    })
}

/// The configured joints, appended to those of the polyline corners.
fn read_joints(cfg: &BeamProperties, index: &BTreeMap<&str, BeamNodes>, joints: &mut Vec<Joint>) -> Result<(), BeamError> {
    for (k, j) in cfg.joints.iter().enumerate() {
        let entry = format!("joints[{k}]");
        let a = find_beam(cfg, index, &j.beams[0], &entry)?.resolve(&j.nodes[0], &entry)?;
        let b = find_beam(cfg, index, &j.beams[1], &entry)?.resolve(&j.nodes[1], &entry)?;
        let kind = match j.kind {
            JointKindConfig::Rigid => JointKind::Rigid,
            JointKindConfig::Position => JointKind::Position,
            JointKindConfig::C1 => JointKind::PositionTangent,
        };
        joints.push(Joint { a, b, kind });
    }
    Ok(())
}

/// Newton settings; line search is on by default with contact.
fn newton_params(cfg: &BeamProperties) -> NewtonParams {
    NewtonParams {
        max_iterations: cfg.newton.max_iterations,
        residual_tol: cfg.newton.residual_tol,
        increment_tol: cfg.newton.increment_tol,
        max_line_search_cuts: cfg
            .newton
            .line_search_cuts
            .unwrap_or(if cfg.contact.is_some() { 8 } else { 0 }),
        ..NewtonParams::default()
    }
}

/// The load factor of a load without a function: t / endTime in a static
/// analysis, 1 in a dynamic one.
fn default_load_factor(analysis: Analysis) -> TimeFunction {
    match analysis {
        Analysis::Static { end_time, .. } => TimeFunction::proportional(end_time),
        Analysis::Dynamic { .. } => TimeFunction::constant(1.0),
    }
}

/// Loads and prescribed motions of every beam, and gravity.
fn conditions(cfg: &BeamProperties, system: &BeamSystem, index: &BTreeMap<&str, BeamNodes>, analysis: Analysis) -> Result<Conditions, BeamError> {
    let func = |f: &Option<TimeFnConfig>, entry: &str| match f {
        Some(f) => f.build(&format!("{entry}.function")),
        None => Ok(default_load_factor(analysis)),
    };
    let mut cond = Conditions::default();
    for (name, b) in &cfg.beams {
        let entry = format!("beams.{name}");
        let nodes = &index[name.as_str()];
        let beam_ids: Vec<usize> = (nodes.first..nodes.first + nodes.segments()).collect();
        for (k, d) in b.dirichlet.iter().enumerate() {
            let e = format!("{entry}.dirichlet[{k}]");
            let nr = nodes.resolve(&d.node, &e)?;
            let nd = system.beam(nr.beam).nodes[nr.node];
            let f = match &d.value {
                Some(f) => f.build(&format!("{e}.value"))?,
                None => TimeFunction::constant(0.0),
            };
            for dof in &d.dofs {
                let comps: Vec<(char, usize)> = match dof.as_str() {
                    "x" => vec![('p', 0)],
                    "y" => vec![('p', 1)],
                    "z" => vec![('p', 2)],
                    "tx" => vec![('t', 0)],
                    "ty" => vec![('t', 1)],
                    "tz" => vec![('t', 2)],
                    "rx" => vec![('r', 0)],
                    "ry" => vec![('r', 1)],
                    "rz" => vec![('r', 2)],
                    "position" => (0..3).map(|c| ('p', c)).collect(),
                    "tangent" => (0..3).map(|c| ('t', c)).collect(),
                    "rotation" => (0..3).map(|c| ('r', c)).collect(),
                    "clamp" => {
                        let second = if nd.rot.is_some() { 'r' } else { 't' };
                        (0..3).map(|c| ('p', c)).chain((0..3).map(|c| (second, c))).collect()
                    }
                    other => return Err(BeamError::config(format!("{e}.dofs"), format!("unknown component '{other}'; use x y z tx ty tz rx ry rz position tangent rotation clamp"))),
                };
                for (kind, c) in comps {
                    match kind {
                        'p' => cond.prescribed.push(Prescribed::Value {
                            dof: nd.pos + c,
                            base: system.x0()[nd.pos + c],
                            f: f.clone(),
                        }),
                        't' => cond.prescribed.push(Prescribed::Value {
                            dof: nd.tan + c,
                            base: system.x0()[nd.tan + c],
                            f: f.clone(),
                        }),
                        _ => match nd.rot {
                            Some((_, slot)) => cond.prescribed.push(Prescribed::Rotation {
                                slot,
                                comp: c,
                                f: f.clone(),
                            }),
                            None => {
                                return Err(BeamError::config(
                                    format!("{e}.dofs"),
                                    format!(
                                        "'{dof}': torsion-free beams have no rotation DoFs"
                                    ),
                                ))
                            }
                        },
                    }
                }
            }
        }
        for (k, l) in b.loads.iter().enumerate() {
            let e = format!("{entry}.loads[{k}]");
            match l {
                LoadConfig::PointForce {
                    node,
                    force,
                    function,
                } => {
                    let nr = nodes.resolve(node, &e)?;
                    cond.point_forces.push(PointForce {
                        node: system.beam(nr.beam).nodes[nr.node],
                        force: *force,
                        f: func(function, &e)?,
                    });
                }
                LoadConfig::PointMoment {
                    node,
                    moment,
                    function,
                } => {
                    let nr = nodes.resolve(node, &e)?;
                    cond.point_moments.push(PointMoment {
                        node: system.beam(nr.beam).nodes[nr.node],
                        moment: *moment,
                        f: func(function, &e)?,
                    });
                }
                LoadConfig::LineLoad { q, function } => {
                    let elements = beam_ids
                        .iter()
                        .flat_map(|&bi| system.beam(bi).elements.clone())
                        .collect();
                    cond.line_loads.push(LineLoad {
                        elements,
                        density: LineDensity::Uniform(*q),
                        f: func(function, &e)?,
                    });
                }
                LoadConfig::RadialLineLoad {
                    centre,
                    axis,
                    p,
                    function,
                } => {
                    if !p.is_finite() {
                        return Err(BeamError::config(format!("{e}.p"), format!("must be finite (got {p})")));
                    }
                    let axis = unit(&e, "axis", *axis)?;
                    let elements = beam_ids
                        .iter()
                        .flat_map(|&bi| system.beam(bi).elements.clone())
                        .collect();
                    cond.line_loads.push(LineLoad {
                        elements,
                        density: LineDensity::Radial {
                            centre: *centre,
                            axis,
                            p: *p,
                        },
                        f: func(function, &e)?,
                    });
                }
            }
        }
        if let Some(r) = &b.rigid_rotation {
            let axis = unit(&format!("{entry}.rigidRotation"), "axis", r.axis)?;
            cond.rigid.push(RigidRotation {
                beams: beam_ids.clone(),
                centre: r.centre,
                axis,
                omega: r.omega.build(&format!("{entry}.rigidRotation.omega"))?,
            });
        }
    }
    if cfg.gravity != [0.0; 3] {
        for (bi, b) in system.beams().iter().enumerate() {
            let _ = bi;
            let q = rot::scalef(cfg.gravity, b.props.rho_a);
            cond.line_loads.push(LineLoad {
                elements: b.elements.clone().collect(),
                density: LineDensity::Uniform(q),
                f: default_load_factor(analysis),
            });
        }
    }
    Ok(cond)
}

/// The contact model, if `contact` is given.
fn contact_model(cfg: &BeamProperties, system: &BeamSystem, index: &BTreeMap<&str, BeamNodes>) -> Result<Option<super::contact::BeamContact>, BeamError> {
    let Some(c) = &cfg.contact else { return Ok(None) };
    positive("contact", "penalty", c.penalty)?;
    let n_gp = c.gauss_points.unwrap_or(5);
    if !(1..=20).contains(&n_gp) {
        return Err(BeamError::config(
            "contact.gaussPoints",
            format!("must lie in 1..20 (got {n_gp})"),
        ));
    }
    if c.gauss_points.is_some() && c.formulation == ContactFormulationName::PointToPoint {
        return Err(BeamError::config(
            "contact.gaussPoints",
            "only used with 'formulation gaussPointToSegment'",
        ));
    }
    let names: Vec<String> = match &c.beams {
        Some(list) => {
            for (k, n) in list.iter().enumerate() {
                find_beam(cfg, index, n, &format!("contact.beams[{k}]"))?;
            }
            list.clone()
        }
        None => cfg.beams.keys().cloned().collect(),
    };
    let nb = system.beams().len();
    let mut body = vec![None; nb];
    let mut radius = vec![0.0; nb];
    for (k, (name, b)) in cfg.beams.iter().enumerate() {
        if !names.contains(name) {
            continue;
        }
        let s = &b.section;
        let r = s.interaction_radius().unwrap_or(0.0);
        let nodes = &index[name.as_str()];
        // A suspension's fibres touch each other: one body per fibre (ids
        // past those of the configured beams); other segmented beams are
        // one body.
        let own = matches!(b.geometry, GeometryConfig::Suspension { .. });
        for bi in nodes.first..nodes.first + nodes.segments() {
            body[bi] = Some(if own { cfg.beams.len() + bi } else { k });
            radius[bi] = r;
        }
    }
    Ok(Some(super::contact::BeamContact::new(
        system,
        match c.formulation {
            ContactFormulationName::PointToPoint => {
                super::contact::ContactParams::point_to_point(c.penalty)
            }
            ContactFormulationName::GaussPointToSegment => {
                super::contact::ContactParams::gauss_point_to_segment(c.penalty, n_gp)
            }
        },
        body,
        radius,
    )))
}

/// The named node monitors.
fn read_monitors(cfg: &BeamProperties, index: &BTreeMap<&str, BeamNodes>) -> Result<Vec<Monitor>, BeamError> {
    let mut monitors = Vec::new();
    for (name, m) in &cfg.monitors {
        let e = format!("monitors.{name}");
        let node = find_beam(cfg, index, &m.beam, &e)?.resolve(&m.node, &e)?;
        monitors.push(Monitor {
            name: name.clone(),
            node,
            quantity: m.quantity,
        });
    }
    Ok(monitors)
}

/// The prestage as a static analysis, checked.
fn read_prestage(cfg: &BeamProperties) -> Result<Option<Analysis>, BeamError> {
    let Some(p) = &cfg.prestage else { return Ok(None) };
    if p.steps == 0 {
        return Err(BeamError::config("prestage.steps", "must be >= 1"));
    }
    positive("prestage", "endTime", p.end_time)?;
    Ok(Some(Analysis::Static {
        steps: p.steps,
        end_time: p.end_time,
    }))
}

/// The ring layout of every `stent` beam.
fn stent_layouts(cfg: &BeamProperties, index: &BTreeMap<&str, BeamNodes>) -> Vec<StentLayout> {
    let mut out = Vec::new();
    for (name, b) in &cfg.beams {
        let Some(p) = b.stent_params() else { continue };
        let Ok(pattern) = StentPattern::new(&p) else { continue };
        let first = index[name.as_str()].first;
        let mut rings = vec![Vec::new(); p.rings];
        let mut ring_nodes = vec![Vec::new(); p.rings];
        for (k, seg) in pattern.segments.iter().enumerate() {
            // A strut's start is a vertex (on the cylinder at the start);
            // every vertex of a ring starts one strut.
            if let stent::SegmentKind::Strut { ring, .. } = seg.kind {
                rings[ring].push(NodeRef { beam: first + k, node: 0 });
                ring_nodes[ring].extend((0..=seg.elements).map(|node| NodeRef { beam: first + k, node }));
            }
        }
        let na = rot::dot(p.axis, p.axis).sqrt();
        out.push(StentLayout {
            beam: name.clone(),
            origin: p.origin,
            axis: rot::scalef(p.axis, 1.0 / na),
            rings,
            ring_nodes,
        });
    }
    out
}

impl BeamModel {
    /// Validates the input and builds the system with its conditions; runs
    /// the `prestage` when there is one (the model is then held at its end
    /// state, at time 0).
    pub fn from_config(cfg: &BeamProperties) -> Result<BeamModel, BeamError> {
        let (analysis, rho_inf) = read_analysis(cfg)?;
        let prestage = read_prestage(cfg)?;
        let (specs, mut joints, index) = read_beams(cfg)?;
        read_joints(cfg, &index, &mut joints)?;
        let mut system = BeamSystem::new(&specs, &joints)?;
        system.set_gen_alpha(GenAlpha::new(rho_inf));
        system.set_newton_params(newton_params(cfg));
        let cond = conditions(cfg, &system, &index, prestage.unwrap_or(analysis))?;
        system.set_conditions(cond);
        let contact = contact_model(cfg, &system, &index)?;
        system.set_contact(contact);
        let monitors = read_monitors(cfg, &index)?;
        let stents = stent_layouts(cfg, &index);
        let mut model = BeamModel {
            system,
            analysis,
            monitors,
            stents,
            prestage: None,
        };
        if let Some(Analysis::Static { steps, end_time }) = prestage {
            model.run_prestage(steps, end_time)?;
        }
        Ok(model)
    }

    /// The quasi-static stage: `steps` load steps to `end_time`, then every
    /// DoF held where it is and the clock set back to 0.
    fn run_prestage(&mut self, steps: usize, end_time: f64) -> Result<(), BeamError> {
        let reports = self.system.run_static(steps, end_time)?;
        self.system.hold();
        let st = self.system.state_mut();
        st.time = 0.0;
        st.step = 0;
        self.prestage = Some(PrestageSummary {
            end_time,
            steps: reports,
        });
        Ok(())
    }

    /// The current radius of every ring of every `stent` beam.
    pub fn ring_radii(&self) -> Vec<RingRadius> {
        let s = &self.system;
        let mut out = Vec::new();
        for l in &self.stents {
            // (distance from the axis, axial position) of a node.
            let at = |n: NodeRef| {
                let d = rot::sub(s.node_position(n), l.origin);
                let z = rot::dot(d, l.axis);
                let perp = rot::sub(d, rot::scalef(l.axis, z));
                (rot::dot(perp, perp).sqrt(), z)
            };
            for (ring, nodes) in l.rings.iter().enumerate() {
                let (mut sum, mut axial, mut min, mut max) = (0.0, 0.0, f64::INFINITY, 0.0f64);
                for &n in nodes {
                    let (r, z) = at(n);
                    sum += r;
                    axial += z;
                    min = min.min(r);
                    max = max.max(r);
                }
                let n = nodes.len().max(1) as f64;
                out.push(RingRadius {
                    beam: l.beam.clone(),
                    ring,
                    axial: axial / n,
                    mean: sum / n,
                    min,
                    max,
                    outer: l.ring_nodes[ring].iter().map(|&n| at(n).0).fold(0.0, f64::max),
                });
            }
        }
        out
    }

    /// Current monitor values.
    pub fn sample(&self) -> MonitorSample {
        let s = &self.system;
        let values = self
            .monitors
            .iter()
            .map(|m| {
                let v = match m.quantity {
                    MonitorQuantity::Position => s.node_position(m.node),
                    MonitorQuantity::Velocity => s.node_velocity(m.node),
                    MonitorQuantity::Displacement => {
                        let d = s.beam(m.node.beam).nodes[m.node.node].pos;
                        let x0 = s.x0();
                        rot::sub(s.node_position(m.node), [x0[d], x0[d + 1], x0[d + 2]])
                    }
                };
                (m.name.clone(), v)
            })
            .collect();
        MonitorSample {
            time: s.state().time,
            values,
        }
    }

    /// Whether the configured end time is reached.
    pub fn finished(&self) -> bool {
        let t = self.system.state().time;
        match self.analysis {
            Analysis::Static { end_time, steps } => t >= end_time - 1e-9 * end_time / steps as f64,
            Analysis::Dynamic { dt, end_time } => t >= end_time - 1e-6 * dt,
        }
    }

    /// One step of the configured analysis (a load step or a time step).
    pub fn advance(&mut self) -> Result<StepReport, BeamError> {
        match self.analysis {
            Analysis::Static { steps, end_time } => {
                let h = end_time / steps as f64;
                let t = (self.system.state().time + h).min(end_time);
                self.system.solve_static(t)
            }
            Analysis::Dynamic { dt, .. } => {
                if self.system.state().step == 0 {
                    self.system.initialize_accelerations()?;
                }
                self.system.step(dt)
            }
        }
    }

    /// Runs the configured analysis to its end, sampling the monitors after every step.
    pub fn run(&mut self) -> Result<Vec<MonitorSample>, BeamError> {
        let mut out = vec![self.sample()];
        while !self.finished() {
            self.advance()?;
            out.push(self.sample());
        }
        Ok(out)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn cantilever_json() -> serde_json::Value {
        serde_json::json!({
            "beams": {
                "flag": {
                    "element": "TF",
                    "geometry": { "type": "line", "start": [0, 0, 0], "end": [1, 0, 0], "elements": 8 },
                    "material": { "E": 1e7, "rho": 1.0 },
                    "section": { "area": 1.0, "i2": 1e-7, "i3": 1e-7, "it": 2e-7 },
                    "dirichlet": [ { "node": "start", "dofs": ["clamp"] } ],
                    "loads": [ { "type": "pointForce", "node": "end", "force": [0, -1, 0] } ]
                }
            },
            "analysis": { "type": "static", "steps": 4 },
            "monitors": { "tip": { "beam": "flag", "node": "end", "quantity": "position" } }
        })
    }

    fn parse(v: serde_json::Value) -> Result<BeamModel, String> {
        let cfg: BeamProperties = serde_json::from_value(v).map_err(|e| e.to_string())?;
        BeamModel::from_config(&cfg).map_err(|e| e.to_string())
    }

    #[test]
    fn cantilever_from_json_runs_to_the_elastica() {
        // k = P L^2 / EI = 1 with EA L^2/EI = 1e7: tip (1 - 0.05643, -0.30172).
        let mut m = parse(cantilever_json()).unwrap();
        let samples = m.run().unwrap();
        assert_eq!(samples.len(), 5);
        let tip = samples.last().unwrap().values[0].1;
        assert!(
            (1.0 - tip[0] - 0.05643).abs() < 1e-4 && (tip[1] + 0.30172).abs() < 1e-4,
            "{tip:?}"
        );
    }

    #[test]
    fn non_physical_values_are_rejected_with_their_entry() {
        let cases: Vec<(&str, serde_json::Value, &str)> = vec![
            (
                "/beams/flag/material/E",
                serde_json::json!(-1.0),
                "beams.flag.material.E",
            ),
            (
                "/beams/flag/material/rho",
                serde_json::json!(0.0),
                "beams.flag.material.rho",
            ),
            (
                "/beams/flag/geometry/elements",
                serde_json::json!(0),
                "beams.flag.geometry.elements",
            ),
            (
                "/beams/flag/geometry/end",
                serde_json::json!([0, 0, 0]),
                "zero-length",
            ),
            (
                "/analysis",
                serde_json::json!({"type": "dynamic", "dt": 0.0, "endTime": 1.0}),
                "analysis.dt",
            ),
            (
                "/beams/flag/section",
                serde_json::json!({"radius": -0.1}),
                "beams.flag.section.radius",
            ),
            (
                "/beams/flag/dirichlet/0/dofs",
                serde_json::json!(["rx"]),
                "no rotation DoFs",
            ),
            (
                "/beams/flag/loads/0/node",
                serde_json::json!(9),
                "node 9 does not exist",
            ),
        ];
        for (ptr, val, expect) in cases {
            let mut v = cantilever_json();
            *v.pointer_mut(ptr).unwrap() = val;
            let err = parse(v).err().unwrap_or_default();
            assert!(
                err.contains(expect),
                "{ptr}: '{err}' should mention '{expect}'"
            );
        }
    }

    #[test]
    fn unknown_fields_are_named() {
        let mut v = cantilever_json();
        v["beams"]["flag"]["material"]["Young"] = serde_json::json!(1.0);
        let err = parse(v).err().unwrap();
        assert!(err.contains("Young"), "{err}");
        let mut v = cantilever_json();
        v["beams"]["flag"]["geometry"]["elemnts"] = serde_json::json!(3);
        assert!(parse(v).err().unwrap().contains("elemnts"));
    }

    #[test]
    fn arc_polyline_and_joints() {
        let v = serde_json::json!({
            "beams": {
                "bend": {
                    "element": "SR",
                    "geometry": { "type": "arc", "start": [0, 0, 0], "tangent": [0, 1, 0], "axis": [0, 0, -1], "radius": 100.0, "angle": 45.0, "elements": 4 },
                    "material": { "E": 1e7, "G": 5e6, "rho": 1.0 },
                    "section": { "area": 1.0, "i2": 0.0833333, "i3": 0.0833333, "it": 0.16666 }
                },
                "frame": {
                    "element": "SR",
                    "geometry": { "type": "polyline", "points": [[0, 0, 0], [10, 0, 0], [10, 10, 0]], "elements": 2 },
                    "material": { "E": 1e6, "nu": 0.0, "rho": 1.0 },
                    "section": { "radius": 0.1 },
                    "dirichlet": [ { "node": 0, "dofs": ["position", "rotation"] } ],
                    "loads": [ { "type": "pointForce", "node": 2, "force": [0, 0, 1], "function": [[0, 0], [1, 1]] } ]
                }
            },
            "monitors": { "elbow": { "beam": "frame", "node": 2, "quantity": "displacement" } }
        });
        let m = parse(v).unwrap();
        let tip = m.system.node_position(NodeRef { beam: 0, node: 4 });
        assert!(
            (tip[0] - 29.289).abs() < 1e-3 && (tip[1] - 70.711).abs() < 1e-3,
            "{tip:?}"
        );
        // The polyline's elbow (node 2) starts segment 1 and shares DoFs with the end of segment 0.
        assert_eq!(m.monitors[0].node, NodeRef { beam: 2, node: 0 });
        let (a, b) = (m.system.beam(1).nodes[2], m.system.beam(2).nodes[0]);
        assert_eq!(a.pos, b.pos);
        assert_eq!(a.rot, b.rot);
        assert_ne!(a.tan, b.tan);
        // TF cannot carry the kink.
        let v2 = serde_json::json!({
            "beams": { "frame": {
                "element": "TF",
                "geometry": { "type": "polyline", "points": [[0, 0, 0], [10, 0, 0], [10, 10, 0]], "elements": 2 },
                "material": { "E": 1e6, "rho": 1.0 }, "section": { "radius": 0.1 } } }
        });
        assert!(parse(v2).err().unwrap().contains("kink"));
    }

    #[test]
    fn contact_sees_the_interaction_radius_and_not_the_area() {
        let beam = |section: serde_json::Value, z: f64| {
            serde_json::json!({
                "element": "TF",
                "geometry": { "type": "line", "start": [0, 0, z], "end": [1, 0, z], "elements": 2 },
                "material": { "E": 1e6, "rho": 1.0 },
                "section": section
            })
        };
        let area = serde_json::json!({ "area": 0.25, "i2": 5e-3, "i3": 5e-3, "it": 1e-2 });
        let mut with = area.clone();
        with["interactionRadius"] = serde_json::json!(0.02);
        let v = serde_json::json!({
            "beams": { "a": beam(area, 0.0), "b": beam(with, 1.0), "c": beam(serde_json::json!({ "radius": 0.1 }), 2.0) },
            "contact": { "penalty": 1e4 }
        });
        let m = parse(v.clone()).unwrap();
        let r = m.system.contact().unwrap().radius();
        assert_eq!(r[0], (0.25 / std::f64::consts::PI).sqrt());
        assert_eq!(r[1], 0.02);
        assert_eq!(r[2], 0.1);
        let mut bad = v;
        bad["beams"]["b"]["section"]["interactionRadius"] = serde_json::json!(-1.0);
        assert!(parse(bad).err().unwrap().contains("interactionRadius"));
    }

    fn small_stent_json(p: f64) -> serde_json::Value {
        serde_json::json!({
            "beams": { "stent": {
                "element": "SR",
                "geometry": { "type": "stent", "origin": [0, 0, 0], "axis": [0, 0, 1], "radius": 1.25,
                    "length": 2.0, "rings": 2, "cellsPerRing": 4, "ringHeight": 0.6, "connectors": 2,
                    "strutElements": 2, "connectorElements": 1 },
                "material": { "E": 6.2e10, "nu": 0.3, "rho": 7.85e-3 },
                "section": { "radius": 0.03 },
                "dirichlet": [ { "node": [0, 0], "dofs": ["y", "z"] }, { "node": [2, 0], "dofs": ["x", "z"] },
                               { "node": [4, 0], "dofs": ["y", "z"] } ],
                "loads": [ { "type": "radialLineLoad", "centre": [0, 0, 0], "axis": [0, 0, 1], "p": p, "function": "t" } ]
            }},
            "prestage": { "steps": 4, "endTime": 0.1 },
            "analysis": { "type": "dynamic", "dt": 1e-3, "endTime": 1.0 }
        })
    }

    #[test]
    fn prestage_expands_a_stent_and_holds_it_at_time_zero() {
        let m0 = parse(small_stent_json(0.0)).unwrap();
        for r in m0.ring_radii() {
            assert!((r.min - 1.25).abs() < 1e-12 && (r.max - 1.25).abs() < 1e-12, "{r:?}");
        }
        let mut m = parse(small_stent_json(3e6)).unwrap();
        let pre = m.prestage.clone().unwrap();
        assert_eq!(pre.steps.len(), 4);
        assert!(pre.iterations() >= 4);
        let rings = m.ring_radii();
        assert_eq!(rings.len(), 2);
        for r in &rings {
            // Every vertex moved out, each ring opened by more than 10 %
            // on average (its vertices do not stay on a circle: 2
            // connectors and 3 supports make it oval).
            assert!(r.min > 1.25 && r.mean > 1.1 * 1.25 && r.max < 2.0, "{r:?}");
        }
        assert_eq!(m.system.state().time, 0.0);
        assert!(m.system.is_fully_prescribed());
        // Held: a run's steps change no position.
        let x = m.system.state().x.clone();
        for _ in 0..3 {
            m.advance().unwrap();
        }
        assert_eq!(m.system.state().x, x);
        assert!(m.system.state().v.iter().all(|v| *v == 0.0));
    }

    fn suspension_json() -> serde_json::Value {
        serde_json::json!({
            "beams": { "fibres": {
                "element": "TF",
                "geometry": { "type": "suspension", "count": 50, "length": 0.1, "elements": 3,
                    "region": { "min": [0, 0, 0], "max": [1, 1, 1] }, "orientation": "random", "seed": 3 },
                "material": { "E": 1e5, "rho": 1.0 },
                "section": { "radius": 0.005 }
            }},
            "contact": { "penalty": 1e3 },
            "monitors": { "first": { "beam": "fibres", "node": [0, 0], "quantity": "position" } },
            "analysis": { "type": "dynamic", "dt": 1e-3, "endTime": 1.0 }
        })
    }

    #[test]
    fn a_suspension_is_one_beam_per_fibre_each_its_own_contact_body() {
        let m = parse(suspension_json()).unwrap();
        let sys = &m.system;
        assert_eq!(sys.beams().len(), 50);
        assert_eq!(sys.elements().len(), 150);
        assert_eq!(sys.beam(7).name, "fibres[7]");
        let body = sys.contact().unwrap().body();
        let mut ids: Vec<usize> = body.iter().map(|b| b.unwrap()).collect();
        ids.dedup();
        assert_eq!(ids.len(), 50);
        assert_eq!(m.monitors[0].node, NodeRef { beam: 0, node: 0 });
        // The same seed, the same fibres.
        let again = parse(suspension_json()).unwrap();
        assert_eq!(again.system.x0(), sys.x0());
    }

    #[test]
    fn suspension_entries_are_checked_with_their_path() {
        let cases: Vec<(&str, serde_json::Value, &str)> = vec![
            ("/beams/fibres/geometry/count", serde_json::json!(0), "beams.fibres.geometry.count: must be >= 1"),
            ("/beams/fibres/geometry/count", serde_json::json!(1_000_000), "beams.fibres.geometry.count: fibre volume fraction"),
            ("/beams/fibres/geometry/length", serde_json::json!(0.0), "beams.fibres.geometry.length"),
            ("/beams/fibres/geometry/elements", serde_json::json!(0), "beams.fibres.geometry.elements"),
            ("/beams/fibres/geometry/region/max", serde_json::json!([1, 0, 1]), "beams.fibres.geometry.region"),
            ("/beams/fibres/geometry/orientation", serde_json::json!("aligned"), "beams.fibres.geometry.direction: required"),
        ];
        for (ptr, val, expect) in cases {
            let mut v = suspension_json();
            *v.pointer_mut(ptr).unwrap() = val;
            let err = parse(v).err().unwrap_or_default();
            assert!(err.contains(expect), "{ptr}: '{err}' should mention '{expect}'");
        }
    }

    #[test]
    fn stent_entries_are_checked_with_their_path() {
        let mut v = small_stent_json(1.0);
        v["beams"]["stent"]["geometry"]["ringHeight"] = serde_json::json!(1.5);
        let e = parse(v).unwrap_err();
        assert!(e.contains("beams.stent.geometry.ringHeight"), "{e}");
        let mut v = small_stent_json(1.0);
        v["beams"]["stent"]["element"] = serde_json::json!("TF");
        assert!(parse(v).unwrap_err().contains("use SR"));
        let mut v = small_stent_json(1.0);
        v["beams"]["stent"]["dirichlet"][0]["node"] = serde_json::json!([99, 0]);
        assert!(parse(v).unwrap_err().contains("segment 99 does not exist"));
        let mut v = small_stent_json(1.0);
        v["prestage"]["steps"] = serde_json::json!(0);
        assert!(parse(v).unwrap_err().contains("prestage.steps"));
    }
}
