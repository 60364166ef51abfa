//! Road networks: segments, turns and the largest component on hand-made graphs, the city
//! generator's trips, and the shipped Helsinki extract.

use std::path::{Path, PathBuf};

use fairl_mdp::env::road::network::{turn_class, NetworkStats};
use fairl_mdp::env::road::{
    landmark_names, read_geometry, read_osm, write_geometry, CityConfig, Direction, RoadClass,
    RoadConfig, RoadGraph, RoadNetwork, RoadWay, ACTIONS, DEFAULT_LANDMARKS, NO_EXIT,
};
use fairl_mdp::Dataset;

fn way(nodes: &[u32], tags: &[(&str, &str)]) -> RoadWay {
    RoadWay::from_tags(nodes.to_vec(), tags).expect("a drivable way")
}

const RESIDENTIAL: &[(&str, &str)] = &[("highway", "residential")];
const ONEWAY: &[(&str, &str)] = &[("highway", "residential"), ("oneway", "yes")];

/// A square 0-1-2-3 with a one-way side 2 -> 3, a dead-end spur 1-4, a one-way exit 0 -> 5
/// with no way back, and node 6 inside way 0-6-1 (no junction).
fn square() -> RoadGraph {
    RoadGraph {
        nodes: vec![
            [0.0, 0.0],
            [100.0, 0.0],
            [100.0, 100.0],
            [0.0, 100.0],
            [200.0, 0.0],
            [-100.0, 0.0],
            [50.0, 0.0],
        ],
        ways: vec![
            way(&[0, 6, 1], RESIDENTIAL),
            way(&[1, 2], RESIDENTIAL),
            way(&[2, 3], ONEWAY),
            way(&[3, 0], RESIDENTIAL),
            way(&[1, 4], RESIDENTIAL),
            way(&[0, 5], ONEWAY),
        ],
    }
}

fn row(next: [(usize, u32); 2]) -> [u32; ACTIONS] {
    let mut r = [NO_EXIT; ACTIONS];
    for (a, s) in next {
        if s != NO_EXIT {
            r[a] = s;
        }
    }
    r
}

#[test]
fn segments_directions_components_and_turns_of_a_small_graph() {
    let net = RoadNetwork::build(square()).unwrap();
    // Directed: 0->1, 1->0, 1->2, 2->1, 2->3, 3->0, 0->3, 1->4, 4->1, 0->5. Dropped: 0->5 (no
    // way on) and 2->1 (only 1->2 arrives at 2, and it may not turn round there).
    assert_eq!(
        net.stats,
        NetworkStats {
            ways: 6,
            segments: 6,
            directed: 10,
            dropped: 2,
            dead_ends: 2,
            shifted: 0,
            discarded: 0,
        }
    );
    assert_eq!(net.states(), 8);
    // States: 0 = 0->1, 1 = 1->0, 2 = 1->2, 3 = 2->3, 4 = 3->0, 5 = 0->3, 6 = 1->4, 7 = 4->1.
    assert_eq!(net.geometry[0], [0.0, 0.0, 100.0, 0.0]);
    assert_eq!(net.geometry[3], [100.0, 100.0, 0.0, 100.0]);
    assert_eq!(net.length[0], 100.0);
    assert_eq!(net.midpoint[0], [50.0, 0.0]);
    let expected = [
        row([(2, 2), (4, 6)]),       // east at 1: left onto 1->2, straight onto 1->4
        row([(6, 5), (0, NO_EXIT)]), // west at 0: right onto 0->3 (straight 0->5 dropped)
        row([(2, 3), (0, NO_EXIT)]), // north at 2: left onto the one-way 2->3
        row([(2, 4), (0, NO_EXIT)]), // west at 3: left, south
        row([(2, 0), (0, NO_EXIT)]), // south at 0: left, east
        row([(0, 4), (0, NO_EXIT)]), // north at 3: only turning round (2->3 is one-way)
        row([(0, 7), (0, NO_EXIT)]), // the dead end 4
        row([(4, 1), (6, 2)]),       // west at 1: straight onto 1->0, right onto 1->2
    ];
    assert_eq!(net.next, expected);
    let data = fairl_mdp::env::road::road_transitions(&net).unwrap();
    for (s, row) in expected.iter().enumerate() {
        for (a, &to) in row.iter().enumerate() {
            let (next, probs) = data.successors(s, a);
            if to == NO_EXIT {
                assert!(next.is_empty());
            } else {
                assert_eq!((next, probs), (&[to][..], &[1.0f32][..]));
            }
        }
    }
}

#[test]
fn oneway_tags_and_classes() {
    let dir = |tags: &[(&str, &str)]| way(&[0, 1], tags).direction;
    assert_eq!(
        dir(&[("highway", "primary"), ("oneway", "-1")]),
        Direction::Backward
    );
    assert_eq!(
        dir(&[("highway", "primary"), ("oneway", "true")]),
        Direction::Forward
    );
    assert_eq!(
        dir(&[("highway", "primary"), ("junction", "roundabout")]),
        Direction::Forward
    );
    assert_eq!(dir(&[("highway", "motorway")]), Direction::Forward);
    assert_eq!(
        dir(&[("highway", "motorway"), ("oneway", "no")]),
        Direction::Both
    );
    assert_eq!(dir(RESIDENTIAL), Direction::Both);
    let w = way(
        &[0, 1],
        &[
            ("highway", "trunk_link"),
            ("maxspeed", "50 mph"),
            ("lanes", "4"),
        ],
    );
    assert_eq!(w.class, RoadClass::Trunk);
    assert!((w.maxspeed - 80.4672).abs() < 1e-9);
    assert_eq!((w.lanes_forward, w.lanes_backward), (2.0, 2.0));
    let w = way(&[0, 1], &[("highway", "service"), ("maxspeed", "walk")]);
    assert_eq!(w.maxspeed, RoadClass::Service.default_speed());
    for tags in [
        &[("highway", "footway")][..],
        &[("highway", "residential"), ("area", "yes")],
        &[("highway", "service"), ("access", "private")],
        &[("highway", "primary"), ("motor_vehicle", "no")],
    ] {
        assert!(RoadWay::from_tags(vec![0, 1], tags).is_none(), "{tags:?}");
    }
}

#[test]
fn turn_classes_bin_angles_and_shift_collisions() {
    let classes: Vec<usize> = [0.0, 25.0, -25.0, 90.0, -90.0, 150.0, -150.0, 175.0, -179.0]
        .iter()
        .map(|&a| turn_class(a))
        .collect();
    assert_eq!(classes, [4, 3, 5, 2, 6, 1, 7, 0, 0]);
    // A fork 10 degrees left and 15 degrees right of straight on: the nearer keeps "straight",
    // the other moves one class to the right.
    let (t10, t15) = (10f64.to_radians().tan(), 15f64.to_radians().tan());
    let graph = RoadGraph {
        nodes: vec![
            [-100.0, 0.0],
            [0.0, 0.0],
            [100.0, 100.0 * t10],
            [100.0, -100.0 * t15],
        ],
        ways: vec![
            way(&[0, 1], RESIDENTIAL),
            way(&[1, 2], RESIDENTIAL),
            way(&[1, 3], RESIDENTIAL),
        ],
    };
    let net = RoadNetwork::build(graph).unwrap();
    assert_eq!(net.stats.dropped, 0, "a two-way tree is strongly connected");
    assert_eq!(net.stats.dead_ends, 3);
    let east = 0; // 0 -> 1
    assert_eq!(net.next[east][4], 2, "1 -> 2 keeps straight");
    assert_eq!(net.next[east][5], 4, "1 -> 3 moves to slight right");
    assert_eq!(net.stats.shifted, 1);
}

#[test]
fn a_graph_without_a_cycle_is_refused() {
    let graph = RoadGraph {
        nodes: vec![[0.0, 0.0], [1.0, 0.0]],
        ways: vec![way(&[0, 1], ONEWAY)],
    };
    let err = RoadNetwork::build(graph).unwrap_err().to_string();
    assert!(err.contains("nothing to drive on"), "{err}");
}

fn city(blocks: usize, noise: f64, seed: u64) -> CityConfig {
    CityConfig {
        blocks,
        trips: 40,
        heldout: 10,
        destinations: 4,
        noise,
        seed,
        ..CityConfig::default()
    }
}

/// The cheapest total cost -r of entering states from every state until entering `goal`.
fn shortest(data: &Dataset, goal: u32) -> Vec<f64> {
    let reward = data.reward.as_ref().unwrap();
    let n = data.mdp.states();
    let mut dist = vec![f64::INFINITY; n];
    dist[goal as usize] = 0.0;
    // Bellman-Ford: small graphs only.
    for _ in 0..n {
        let mut changed = false;
        for s in 0..n {
            if s == goal as usize {
                continue;
            }
            for a in data.mdp.transitions.actions_of(s) {
                let t = data.mdp.transitions.successors(s, a).0[0] as usize;
                let d = -reward[t] + dist[t];
                if d < dist[s] - 1e-12 {
                    dist[s] = d;
                    changed = true;
                }
            }
        }
        if !changed {
            break;
        }
    }
    dist
}

#[test]
fn city_sizes_actions_and_trips_that_enter_their_goals() {
    let out = city(8, 0.5, 3).build().unwrap();
    let data = &out.dataset;
    let n = data.mdp.states();
    assert_eq!(n, out.stats.directed - out.stats.dropped);
    assert!(
        out.stats.directed <= 4 * 8 * 7 && n > 150,
        "{:?}",
        out.stats
    );
    assert_eq!(data.mdp.actions(), 8);
    assert_eq!(out.geometry.len(), n);
    assert_eq!(data.features.states(), n);
    // x and y, then the landmark columns, each a distance in [0, 1] that is 0 only at its own
    // landmark (every segment entered costs a little), with 1 reached by one of them.
    let names = data.features.names();
    let k = 2 * DEFAULT_LANDMARKS;
    assert_eq!(&names[names.len() - k - 2..names.len() - k], ["x", "y"]);
    assert_eq!(&names[names.len() - k..], landmark_names(DEFAULT_LANDMARKS));
    let mut top = 0.0f32;
    for (j, name) in names.iter().enumerate().skip(names.len() - k) {
        let column: Vec<f32> = (0..n).map(|s| data.features.row(s)[j]).collect();
        assert!(column.iter().all(|v| (0.0..=1.0).contains(v)), "{name}");
        assert_eq!(column.iter().filter(|&&v| v == 0.0).count(), 1, "{name}");
        top = column.iter().fold(top, |a, &b| a.max(b));
    }
    assert_eq!(top, 1.0);
    let plain = CityConfig {
        landmarks: 0,
        ..city(8, 0.5, 3)
    };
    let plain = plain.build().unwrap().dataset;
    assert_eq!(plain.features.names().last().unwrap(), "y");
    assert_eq!(
        plain.demos, data.demos,
        "landmarks change the features alone"
    );
    for s in 0..n {
        assert!(data.mdp.transitions.action_count(s) >= 1, "state {s}");
    }
    assert!(data.reward.as_ref().unwrap().iter().all(|&r| r < 0.0));
    assert_eq!((data.demos.len(), out.heldout.len()), (40, 10));
    assert_eq!(out.destinations.len(), 4);
    for t in data
        .demos
        .trajectories
        .iter()
        .chain(&out.heldout.trajectories)
    {
        let goal = t.goal().unwrap();
        assert!(out.destinations.contains(&goal));
        let last = t.steps.last().unwrap();
        let into = data
            .mdp
            .transitions
            .successors(last.state as usize, last.action as usize)
            .0;
        assert_eq!(into, [goal], "trip {} ends by entering its goal", t.id);
        for w in t.steps.windows(2) {
            let next = data
                .mdp
                .transitions
                .successors(w[0].state as usize, w[0].action as usize);
            assert_eq!(next.0, [w[1].state]);
        }
    }
}

#[test]
fn noiseless_drivers_take_shortest_routes() {
    let out = city(6, 0.0, 1).build().unwrap();
    let data = &out.dataset;
    let reward = data.reward.as_ref().unwrap();
    for t in &data.demos.trajectories {
        let dist = shortest(data, t.goal().unwrap());
        let cost: f64 = t
            .steps
            .iter()
            .map(|s| {
                let next = data
                    .mdp
                    .transitions
                    .successors(s.state as usize, s.action as usize);
                -reward[next.0[0] as usize]
            })
            .sum();
        let best = dist[t.steps[0].state as usize];
        assert!(
            (cost - best).abs() < 1e-9 * best,
            "trip {}: {cost} vs {best}",
            t.id
        );
    }
}

fn files(dir: &Path) -> Vec<(String, Vec<u8>)> {
    let mut out: Vec<_> = std::fs::read_dir(dir)
        .unwrap()
        .map(|e| {
            let p = e.unwrap().path();
            (
                p.file_name().unwrap().to_string_lossy().into_owned(),
                std::fs::read(&p).unwrap(),
            )
        })
        .collect();
    out.sort();
    out
}

#[test]
fn the_seed_fixes_the_bytes_and_the_files_read_back() {
    let tmp = tempfile::tempdir().unwrap();
    let write = |name: &str, seed: u64| {
        let dir = tmp.path().join(name);
        city(6, 0.5, seed).build().unwrap().write(&dir).unwrap();
        dir
    };
    let (a, b, c) = (write("a", 7), write("b", 7), write("c", 8));
    assert_eq!(files(&a), files(&b));
    assert_ne!(files(&a), files(&c));
    let back = Dataset::read(&a).unwrap();
    let heldout = back.read_heldout(&a).unwrap().unwrap();
    assert_eq!(heldout.len(), 10);
    assert!(heldout.has_goals() && back.demos.has_goals());
    let geometry = read_geometry(&a).unwrap().unwrap();
    assert_eq!(geometry.len(), back.mdp.states());
    assert_eq!(read_geometry(tmp.path()).unwrap(), None);
}

#[test]
fn geometry_errors_name_the_file_and_line() {
    let tmp = tempfile::tempdir().unwrap();
    write_geometry(tmp.path(), &[[0.0, 0.0, 1.0, 1.0], [1.005, 2.0, 3.0, 4.0]]).unwrap();
    assert_eq!(
        read_geometry(tmp.path()).unwrap().unwrap(),
        [[0.0, 0.0, 1.0, 1.0], [1.0, 2.0, 3.0, 4.0]]
    );
    let file = tmp.path().join("geometry.csv");
    std::fs::write(&file, "state,x0,y0,x1,y1\n0,1,2,3,4\n1,1,x,3,4\n").unwrap();
    let err = read_geometry(tmp.path()).unwrap_err().to_string();
    assert!(
        err.contains("geometry.csv:3") && err.contains("`x`"),
        "{err}"
    );
}

fn helsinki() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("data/osm/helsinki.osm.pbf")
}

#[test]
fn the_shipped_helsinki_extract_gives_valid_trips() {
    let config = RoadConfig {
        osm: helsinki(),
        trips: 60,
        heldout: 10,
        destinations: 5,
        ..RoadConfig::default()
    };
    let out = config.build().unwrap();
    let data = &out.dataset;
    data.validate().unwrap();
    assert!(data.mdp.states() > 1000, "{}", out.summary_line());
    assert_eq!(out.destinations.len(), 5);
    let tmp = tempfile::tempdir().unwrap();
    out.write(tmp.path()).unwrap();
    let back = Dataset::read(tmp.path()).unwrap();
    assert_eq!(back.read_heldout(tmp.path()).unwrap().unwrap(), out.heldout);
}

#[test]
fn a_file_that_is_not_pbf_is_refused_with_its_name() {
    let tmp = tempfile::tempdir().unwrap();
    let path = tmp.path().join("bad.osm.pbf");
    std::fs::write(&path, b"this is not a protocol buffer, just some text\n").unwrap();
    let err = read_osm(&path).unwrap_err().to_string();
    assert!(
        err.contains("bad.osm.pbf") && err.contains(".osm.pbf extract"),
        "{err}"
    );
    let err = read_osm(&tmp.path().join("missing.osm.pbf"))
        .unwrap_err()
        .to_string();
    assert!(
        err.contains("missing.osm.pbf") && err.contains("does not exist"),
        "{err}"
    );
    let err = read_osm(tmp.path()).unwrap_err().to_string();
    assert!(err.contains("is not a file"), "{err}");
}

#[test]
fn experiment_configs_generate_roads_and_cities_inline() {
    use fairl_mdp::env::GenerateConfig;
    let city: GenerateConfig =
        toml::from_str("env = \"city\"\nblocks = 5\ntrips = 7\ndestinations = 2\nseed = 4")
            .unwrap();
    city.validate().unwrap();
    let data = city.generate().unwrap();
    assert_eq!(
        (data.demos.len(), data.mdp.name.as_deref()),
        (7, Some("city"))
    );
    let road = format!(
        "env = \"road\"\nosm = \"{}\"\ntrips = 5\nheldout = 0\ndestinations = 2",
        helsinki().display()
    );
    let road: GenerateConfig = toml::from_str(&road).unwrap();
    assert_eq!(road.generate().unwrap().demos.len(), 5);
    // With the files `fairl generate` writes beside the dataset.
    let (data, files) = city.generate_with_files().unwrap();
    let files = files.unwrap();
    assert_eq!(files.heldout.len(), CityConfig::default().heldout);
    assert_eq!(files.geometry.len(), data.mdp.states());
    let grid: GenerateConfig = toml::from_str("env = \"objectworld\"\ngrid = 5").unwrap();
    assert!(grid.generate_with_files().unwrap().1.is_none());
    let missing: GenerateConfig = toml::from_str("env = \"road\"").unwrap();
    assert!(missing.validate().unwrap_err().contains("osm"));
    let typo = toml::from_str::<GenerateConfig>("env = \"city\"\nblock = 5");
    assert!(typo.is_err());
}
