//! The `contact` scene: a fibre carried by the flow onto a clamped post.
//! Contact holds the fibre back and bends the post; the fibre climbs to
//! the post's tip, slips over it and is carried on; without contact the
//! fibre passes through.

mod common;

use std::path::Path;

use common::{copy_case, MonitorCsv};
use fbi::run::{run_case, RunOptions};

/// Runs the scene to `end_time` (controlDict's when `None`): the number
/// of steps and the monitor.
fn run(remove_contact: bool, end_time: Option<f64>) -> (u64, MonitorCsv) {
    let src = Path::new(env!("CARGO_MANIFEST_DIR")).join("foam-cases/contact");
    let (_tmp, c) = copy_case(&src);
    if remove_contact {
        let p = c.join("constant/beamProperties");
        let s = std::fs::read_to_string(&p).unwrap();
        let (a, b) = (s.find("contact\n{").unwrap(), s.find("monitors").unwrap());
        std::fs::write(&p, format!("{}{}", &s[..a], &s[b..])).unwrap();
    }
    let opts = RunOptions {
        end_time,
        progress: false,
        ..Default::default()
    };
    let s = run_case(&c, &opts).unwrap();
    (s.steps, MonitorCsv::read(&c))
}

/// The value of `column` at time `t`.
fn at(m: &MonitorCsv, column: &str, t: f64) -> f64 {
    let time = m.column("time");
    let i = time
        .iter()
        .position(|s| (s - t).abs() < 1e-9)
        .unwrap_or_else(|| panic!("no row at t = {t}"));
    m.column(column)[i]
}

#[test]
fn the_post_holds_the_fibre_until_it_slips_over_the_tip() {
    let (steps, m) = run(false, None);
    // Regression (contact_scene_stalls_at_the_post_tip): the beam Newton
    // stalled at t = 1.22, when the fibre reached the post's tip, and the
    // scene had to end at t = 1.
    assert_eq!(steps, 200);
    let (x, y, tip) = (
        at(&m, "fibreCentre_x", 1.0),
        at(&m, "fibreCentre_y", 1.0),
        at(&m, "postTip_x", 1.0),
    );
    // Held at the post (x = 1.5 plus its deflection), lifted along it.
    assert!(x > 1.5 && x < 1.7, "fibre centre x {x}");
    assert!(y > 0.45, "fibre centre y {y}");
    // The post bends downstream but stays ahead of the fibre's centre by
    // about the two radii at the contact height.
    assert!(tip > 1.6 && tip > x, "post tip x {tip}");
    // At t = 2 the fibre has slipped over the tip: well past the post,
    // still at the height it climbed to, drifting with the flow (u = 1);
    // the post is upright and unloaded again.
    let (x2, y2) = (at(&m, "fibreCentre_x", 2.0), at(&m, "fibreCentre_y", 2.0));
    let speed = (x2 - at(&m, "fibreCentre_x", 1.5)) / 0.5;
    assert!(x2 > 2.3 && y2 > 0.5, "fibre centre ({x2}, {y2})");
    assert!((speed - 1.0).abs() < 0.05, "fibre speed {speed}");
    let (tip_x, tip_y) = (at(&m, "postTip_x", 2.0), at(&m, "postTip_y", 2.0));
    assert!(
        (tip_x - 1.5).abs() < 1e-3 && (tip_y - 0.6).abs() < 1e-3,
        "post tip ({tip_x}, {tip_y})"
    );
    assert!(at(&m, "beam_strain_energy", 2.0) < 1e-4);
    // Without contact the fibre passes through the post at the flow speed
    // (less its lag) and the post stays put.
    let (_, free) = run(true, Some(1.0));
    let (x_free, y_free, tip_free) = (
        at(&free, "fibreCentre_x", 1.0),
        at(&free, "fibreCentre_y", 1.0),
        at(&free, "postTip_x", 1.0),
    );
    assert!(x_free > 1.9, "free fibre x {x_free}");
    assert!((y_free - 0.4).abs() < 1e-9 && (tip_free - 1.5).abs() < 1e-9);
}
