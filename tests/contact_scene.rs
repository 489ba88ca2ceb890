//! The `contact` scene: a fibre carried by the flow onto a clamped post.
//! Contact holds the fibre back and bends the post; without contact the
//! fibre passes through.

mod common;

use std::path::Path;

use common::{copy_case, MonitorCsv};
use fbi::run::{run_case, RunOptions};

fn last(case: &Path, column: &str) -> f64 {
    *MonitorCsv::read(case).column(column).last().unwrap()
}

fn run(remove_contact: bool) -> (f64, f64, f64) {
    let src = Path::new(env!("CARGO_MANIFEST_DIR")).join("foam-cases/contact");
    let (_tmp, c) = copy_case(&src);
    if remove_contact {
        let p = c.join("constant/beamProperties");
        let s = std::fs::read_to_string(&p).unwrap();
        let (a, b) = (s.find("contact\n{").unwrap(), s.find("monitors").unwrap());
        std::fs::write(&p, format!("{}{}", &s[..a], &s[b..])).unwrap();
    }
    let opts = RunOptions {
        end_time: None,
        progress: false,
        ..Default::default()
    };
    let s = run_case(&c, &opts).unwrap();
    assert_eq!(s.steps, 100);
    (
        last(&c, "fibreCentre_x"),
        last(&c, "fibreCentre_y"),
        last(&c, "postTip_x"),
    )
}

#[test]
fn the_post_stops_the_fibre_and_bends() {
    let (x, y, tip) = run(false);
    // Held at the post (x = 1.5 plus its deflection), lifted along it.
    assert!(x > 1.5 && x < 1.7, "fibre centre x {x}");
    assert!(y > 0.45, "fibre centre y {y}");
    // The post bends downstream but stays ahead of the fibre's centre by
    // about the two radii at the contact height.
    assert!(tip > 1.6 && tip > x, "post tip x {tip}");
    // Without contact the fibre passes through the post at the flow speed
    // (less its lag) and the post stays put.
    let (x_free, y_free, tip_free) = run(true);
    assert!(x_free > 1.9, "free fibre x {x_free}");
    assert!((y_free - 0.4).abs() < 1e-9 && (tip_free - 1.5).abs() < 1e-9);
}
