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
    // More landmarks than segments are refused with the flag's value.
    let err = fails(&[
        "generate",
        "city",
        "--blocks",
        "3",
        "--landmarks",
        "1000",
        "--out",
        s(&tmp.path().join("tiny")),
    ]);
    assert!(err.contains("landmarks = 1000"), "{err}");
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

#[test]
fn a_city_generated_inline_trains_with_route_metrics_and_its_data_in_the_run() {
    // `[data.generate] env = "city"`: the run embeds the whole dataset, held-out trips and
    // geometry included, so that it has route metrics like a generated folder.
    let tmp = tempfile::tempdir().unwrap();
    let config = tmp.path().join("city.toml");
    let road = std::fs::read_to_string("configs/road.toml").unwrap();
    let body = road.replace(
        "[data]\ndir = \"../data/road-helsinki/seed-0\"",
        "[data.generate]\nenv = \"city\"\nblocks = 6\ntrips = 30\nheldout = 6\ndestinations = 3",
    );
    assert_ne!(
        body, road,
        "configs/road.toml's [data] changed: update this test"
    );
    std::fs::write(&config, body).unwrap();
    let run = tmp.path().join("run");
    let out = ok(&[
        "train",
        "--config",
        s(&config),
        "--out",
        s(&run),
        "--quiet",
        "--set",
        "train.epochs=3",
    ]);
    assert!(out.contains("routes of 6 held-out trips"), "{out}");
    let data = run.join("data");
    assert_eq!(
        Dataset::read(&data)
            .unwrap()
            .read_heldout(&data)
            .unwrap()
            .unwrap()
            .len(),
        6
    );
    assert!(read_geometry(&data).unwrap().is_some());
    let summary = std::fs::read_to_string(run.join("summary.json")).unwrap();
    assert!(summary.contains("\"route_jaccard\""), "{summary}");
    let resolved = std::fs::read_to_string(run.join("config.toml")).unwrap();
    assert!(!resolved.contains("[data.generate]"), "{resolved}");
    // `fairl evaluate` reads the embedded folder.
    let out = ok(&["evaluate", s(&run)]);
    assert!(
        out.contains("route_jaccard") || out.contains("jaccard"),
        "{out}"
    );
}
