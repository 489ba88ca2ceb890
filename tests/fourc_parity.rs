//! 4C's FBI regression tests rebuilt in fbi (`fbi verify 4c-*`): every
//! expressible test meets 4C's RESULT DESCRIPTION within the tolerance its
//! report states (4C's own, or a stated one with the run that isolates the
//! difference), and `fbi verify list` names every test of 4C's suite.

use fbi::verify::coupling::*;

#[test]
fn every_expressible_fourc_test_passes() {
    for (name, run) in [
        (
            "4c-fluid-obstacle",
            fourc_fluid_obstacle as fn() -> anyhow::Result<fbi::report::Report>,
        ),
        ("4c-twoway-obstacle", fourc_twoway_obstacle),
        (
            "4c-reissnerbeam-solidcoupling",
            fourc_reissnerbeam_solidcoupling,
        ),
        ("4c-mortar-solidcoupling", fourc_mortar_solidcoupling),
    ] {
        let r = run().unwrap_or_else(|e| panic!("{name}: {e:#}"));
        eprintln!("{}", r.to_table());
        assert!(r.passed, "{}", r.to_table());
    }
}

#[test]
fn verify_list_names_every_fourc_test() {
    let out = std::process::Command::new(env!("CARGO_BIN_EXE_fbi"))
        .args(["verify", "list"])
        .output()
        .unwrap();
    let list = String::from_utf8_lossy(&out.stdout);
    for (test, what) in FOURC_TESTS {
        assert!(
            list.contains(test),
            "{test} missing from `fbi verify list`:\n{list}"
        );
        if what.starts_with("4c-") {
            assert!(list.contains(what), "{what} missing:\n{list}");
        }
    }
}
