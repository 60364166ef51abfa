//! Fully-available MDPs plan with the same bits as before variable action sets (issue #34): the
//! hashes below were recorded with crates/mdp/src of commit b691377, before availability existed,
//! so any change to the arithmetic of the fully-available path shows up here. (They pin f64 bits
//! of exp, ln and powf, so another platform's libm may need them recorded again.)

use fairl_mdp::env::gridworld::GridworldConfig;
use fairl_mdp::env::objectworld::ObjectworldConfig;
use fairl_mdp::metrics::expected_value_difference;
use fairl_mdp::planning::{
    boltzmann_policy, greedy_policy, greedy_policy_from_values, policy_evaluation, q_values,
    value_iteration, Policy,
};
use fairl_mdp::{Backup, Dataset};

/// FNV-1a over the bit patterns of `xs`.
fn hash(xs: impl IntoIterator<Item = u64>) -> u64 {
    let mut h = 0xcbf2_9ce4_8422_2325u64;
    for x in xs {
        for b in x.to_le_bytes() {
            h ^= b as u64;
            h = h.wrapping_mul(0x0100_0000_01b3);
        }
    }
    h
}

fn bits(xs: &[f64]) -> impl Iterator<Item = u64> + '_ {
    xs.iter().map(|x| x.to_bits())
}

/// One hash over every planning result of `data` with each backup.
fn planning_hash(data: &Dataset) -> u64 {
    let (mdp, reward) = (&data.mdp, data.reward.as_ref().unwrap());
    let actions = mdp.actions();
    let mut all = Vec::new();
    for backup in [
        Backup::Max,
        Backup::LogSumExp,
        Backup::GSoft { k: 10.0 },
        Backup::PNorm { k: 10.0 },
    ] {
        let vi = value_iteration(mdp, reward, backup, 1e-10, 5_000);
        all.push(hash(bits(&vi.values)));
        all.push(vi.iterations as u64);
        let q = q_values(mdp, reward, &vi.values);
        all.push(hash(bits(&q)));
        all.push(hash(bits(&boltzmann_policy(&q, actions, 2.0))));
        all.push(hash(bits(&boltzmann_policy(&q, actions, 0.0))));
        let greedy = greedy_policy(&q, actions);
        assert_eq!(greedy, greedy_policy_from_values(mdp, reward, &vi.values));
        all.push(hash(greedy.iter().map(|&a| a as u64)));
        let pi = boltzmann_policy(&q, actions, 1.0);
        let pe = policy_evaluation(mdp, reward, Policy::Stochastic(&pi), 1e-10, 5_000);
        all.push(hash(bits(&pe.values)));
    }
    // A learned reward that differs from the true one, so that the two greedy policies differ.
    let learned: Vec<f64> = reward
        .iter()
        .enumerate()
        .map(|(s, r)| r + 0.3 * ((s * 7919 % 13) as f64 - 6.0))
        .collect();
    all.push(expected_value_difference(mdp, reward, &learned).to_bits());
    hash(all)
}

#[test]
fn fully_available_objectworld_plans_with_todays_bits() {
    let data = ObjectworldConfig::default().generate().unwrap();
    assert_eq!(planning_hash(&data), OBJECTWORLD);
}

#[test]
fn fully_available_gridworld_plans_with_todays_bits() {
    let data = GridworldConfig::default().generate().unwrap();
    assert_eq!(planning_hash(&data), GRIDWORLD);
}

const OBJECTWORLD: u64 = 0x4426_702c_bdc4_3488;
const GRIDWORLD: u64 = 0xd25d_dd11_4f68_cc9f;

/// FNV-1a over the bytes of every file `data` writes, in name order.
fn written_hash(data: &Dataset) -> u64 {
    let tmp = tempfile::tempdir().unwrap();
    data.write(tmp.path()).unwrap();
    let mut names: Vec<_> = std::fs::read_dir(tmp.path())
        .unwrap()
        .map(|e| e.unwrap().file_name())
        .collect();
    names.sort();
    let bytes = names.iter().flat_map(|n| {
        let mut b = n.to_string_lossy().into_owned().into_bytes();
        b.extend(std::fs::read(tmp.path().join(n)).unwrap());
        b
    });
    hash(bytes.map(u64::from))
}

#[test]
fn generated_datasets_write_todays_bytes() {
    // The demonstrations come from the greedy policy and the sampler's random actions, both of
    // which now look at availability: the same draws and the same files as before (hashes
    // recorded with the whole of crates/mdp/src at b691377).
    let ow = ObjectworldConfig::default().generate().unwrap();
    let gw = GridworldConfig::default().generate().unwrap();
    let h = (written_hash(&ow), written_hash(&gw));
    assert_eq!(h, (OBJECTWORLD_FILES, GRIDWORLD_FILES));
}

const OBJECTWORLD_FILES: u64 = 0x1774_5fe6_a9a9_2d56;
const GRIDWORLD_FILES: u64 = 0xe836_d798_c01d_474f;

#[test]
fn backups_and_their_weights_keep_todays_bits_on_finite_rows() {
    // BGI's gradient goes through apply_with_weights, whose pnorm arm now skips -inf entries.
    let mut x = 0x2545_f491_4f6c_dd1du64;
    let mut next = || {
        x ^= x << 13;
        x ^= x >> 7;
        x ^= x << 17;
        (x >> 11) as f64 / (1u64 << 53) as f64 * 8.0 - 3.0
    };
    let mut all = Vec::new();
    for backup in [
        Backup::Max,
        Backup::LogSumExp,
        Backup::GSoft { k: 10.0 },
        Backup::PNorm { k: 10.0 },
        Backup::PNorm { k: 1.5 },
    ] {
        for len in [1, 2, 5, 9] {
            for _ in 0..50 {
                let q: Vec<f64> = (0..len).map(|_| next()).collect();
                let mut w = vec![0.0; len];
                all.push(backup.apply(&q).to_bits());
                all.push(backup.apply_with_weights(&q, &mut w).to_bits());
                all.push(hash(bits(&w)));
            }
        }
    }
    assert_eq!(hash(all), BACKUPS);
}

const BACKUPS: u64 = 0x4daf_a06d_528d_e601;
