//! `fairl generate city` and `fairl generate road` end to end.

mod common;
use common::{fails, ok, s};

use fairl_mdp::env::road::read_geometry;
use fairl_mdp::Dataset;

#[test]
fn generate_city_writes_trips_with_goals_heldout_and_geometry() {
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path().join("city");
    let out = ok(&[
        "generate",
        "city",
        "--blocks",
        "6",
        "--trips",
        "20",
        "--heldout",
        "5",
        "--destinations",
        "3",
        "--out",
        s(&dir),
    ]);
    assert!(out.contains("segments") && out.contains("dropped"), "{out}");
    assert!(
        out.contains("20 trips") && out.contains("5 heldout"),
        "{out}"
    );
    assert!(out.contains("3 destinations"), "{out}");
    let data = Dataset::read(&dir).unwrap();
    assert_eq!(data.mdp.actions(), 8);
    assert_eq!(data.demos.len(), 20);
    assert!(data.demos.has_goals());
    let header = std::fs::read_to_string(dir.join("demos.csv")).unwrap();
    assert!(
        header.lines().next().unwrap().ends_with(",goal"),
        "{header}"
    );
    let heldout = data.read_heldout(&dir).unwrap().unwrap();
    assert_eq!(heldout.len(), 5);
    assert_eq!(
        read_geometry(&dir).unwrap().unwrap().len(),
        data.mdp.states()
    );
    // Refused over an existing dataset without --force.
    let err = fails(&["generate", "city", "--blocks", "6", "--out", s(&dir)]);
    assert!(err.contains("--force"), "{err}");
}

#[test]
fn generate_road_names_a_bad_extract_and_needs_osm() {
    let tmp = tempfile::tempdir().unwrap();
    let err = fails(&["generate", "road", "--out", s(&tmp.path().join("x"))]);
    assert!(err.contains("--osm"), "{err}");
    let bad = tmp.path().join("bad.osm.pbf");
    std::fs::write(&bad, "not a pbf").unwrap();
    let err = fails(&[
        "generate",
        "road",
        "--osm",
        s(&bad),
        "--out",
        s(&tmp.path().join("y")),
    ]);
    assert!(err.contains("bad.osm.pbf"), "{err}");
    let err = fails(&[
        "generate",
        "city",
        "--blocks",
        "1",
        "--out",
        s(&tmp.path().join("z")),
    ]);
    assert!(err.contains("blocks"), "{err}");
}
