//! Writes the seed corpora of the cargo-fuzz targets (docs/fuzzing.md): valid inputs of each
//! decoder, from which libFuzzer's mutations start. `cargo run --release --example fuzz_seeds DIR`
//! writes DIR/<target>/seed-NN; tools/fuzz.sh runs it into fuzz/corpus before fuzzing. The
//! messages are drawn from teleswarm-fuzzkit's strategies with proptest's deterministic runner,
//! so the same seeds come out every time.

use proptest::strategy::{Strategy, ValueTree};
use proptest::test_runner::TestRunner;
use std::path::{Path, PathBuf};
use teleswarm_fuzzkit::messages::{envelope, observation, peer};
use teleswarm_proto::SimTime;
use teleswarm_wire::clock::{
    Delivery, Done, Grant, Handed, decode_done, decode_grant, encode_done, encode_grant, encode_obs_sample,
};
use teleswarm_wire::{encode_envelope, encode_observation};

/// `n` values of `strategy`, the same ones on every run.
fn draw<S: Strategy>(strategy: S, n: usize) -> Vec<S::Value> {
    let mut runner = TestRunner::deterministic();
    (0..n).map(|_| strategy.new_tree(&mut runner).expect("a value").current()).collect()
}

fn write_all(dir: &Path, target: &str, seeds: Vec<Vec<u8>>) -> std::io::Result<()> {
    let dir = dir.join(target);
    std::fs::create_dir_all(&dir)?;
    for (i, seed) in seeds.iter().enumerate() {
        std::fs::write(dir.join(format!("seed-{i:02}")), seed)?;
    }
    println!("{}: {} seeds", dir.display(), seeds.len());
    Ok(())
}

fn grants() -> Vec<Vec<u8>> {
    let ms = SimTime::from_millis;
    let envelopes = draw(envelope(), 8);
    let peers = draw(peer(), 8);
    (0..8)
        .map(|n| {
            let deliveries = (0..n)
                .map(|k| Delivery {
                    at: ms(17 + k as u64),
                    what: if k % 2 == 0 {
                        Handed::Carried(envelopes[k].clone())
                    } else {
                        Handed::Queried { src: peers[k], seq: k as u64 }
                    },
                })
                .collect();
            let bytes = encode_grant(&Grant { from: ms(17), to: ms(40), deliveries });
            assert!(decode_grant(&bytes).is_ok(), "a seed grant the decoder refuses");
            bytes.to_bytes().into_owned()
        })
        .collect()
}

fn dones() -> Vec<Vec<u8>> {
    let envelopes = draw(envelope(), 8);
    let peers = draw(peer(), 8);
    (0..6)
        .map(|n| {
            let sent = (0..n).map(|k| (peers[k], envelopes[k].clone())).collect();
            let done = Done { t: SimTime::from_millis(40), next_send: SimTime::from_millis(45), queried: 1, sent };
            assert!(decode_done(&encode_done(&done)).is_ok(), "a seed done the decoder refuses");
            encode_done(&done).to_bytes().into_owned()
        })
        .collect()
}

fn main() -> std::io::Result<()> {
    let dir = PathBuf::from(std::env::args().nth(1).unwrap_or_else(|| "fuzz/corpus".into()));
    write_all(&dir, "envelope", draw(envelope(), 16).iter().map(encode_envelope).collect())?;
    let observations = draw(observation(), 8);
    let mut obs: Vec<Vec<u8>> = observations.iter().map(encode_observation).collect();
    obs.extend(observations.iter().map(|o| encode_obs_sample(SimTime::from_millis(5), o).to_bytes().into_owned()));
    write_all(&dir, "observation", obs)?;
    write_all(&dir, "grant", grants())?;
    write_all(&dir, "done", dones())?;
    let scenarios = std::fs::read_dir("config/scenarios")?
        .map(|e| std::fs::read(e?.path()))
        .collect::<std::io::Result<Vec<_>>>()?;
    write_all(&dir, "scenario", scenarios)?;
    // The first byte picks the format: even is CSV, odd is JSON.
    let csv = "\0id,x,y,z\n1,3,3,2.5\n2,0,0,0\n3,6,4,0\n4,0,5,0\n";
    let json = "\u{1}[{\"id\": 1, \"x\": 3, \"y\": 3, \"z\": 2.5}, {\"id\": 2, \"x\": 0, \"y\": 0, \"z\": 0}]";
    write_all(&dir, "positions", vec![csv.into(), json.into()])?;
    let overrides = ["gains.k_c=0.3", "duration_s=500\nseed=7", "uavs[1].initial_position_m=[0.0, 0.0, 0.5]"];
    let mut sets: Vec<Vec<u8>> = overrides.iter().map(|o| o.as_bytes().to_vec()).collect();
    sets.push(b"formation.template_m[2]=[5.0, 0.0, 0.0]\nmetrics.final_hover_s=2.0".to_vec());
    write_all(&dir, "set_override", sets)?;
    Ok(())
}
