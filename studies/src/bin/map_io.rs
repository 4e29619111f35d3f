//! Map save and load speed (the timing limits that used to live in `tests/map.rs`): a map of
//! 100,000 frames of 48 values is saved whole, appended to in 100-frame segments, and loaded;
//! prints each time and exits non-zero when a whole save or a load takes a second or more.
//!
//! `cargo run --release -p l1place-studies --bin map_io`

use l1place::datasets::map::{MapAppender, MapDelta, MapState, PlaceMap};
use std::time::Instant;

fn main() {
    let (frames, n) = (100_000usize, 48usize);
    let mut x = 0x2545_F491_4F6C_DD1Du64;
    let mut value = || {
        x ^= x << 13;
        x ^= x >> 7;
        x ^= x << 17;
        (x >> 11) as f64 / (1u64 << 53) as f64 - 0.5
    };
    let columns: Vec<f64> = (0..(frames - 10) * n).map(|_| value()).collect();
    let pending: Vec<Vec<f64>> = (0..10).map(|_| (0..n).map(|_| value()).collect()).collect();
    let map = PlaceMap {
        spec: "thumb:8x6".into(),
        ids: (0..frames)
            .map(|k| format!("images/frame-{k:06}.png"))
            .collect(),
        settings_json: "{}".into(),
        state: MapState {
            dimension: n,
            frames,
            first_frame: 0,
            columns,
            pending,
            history: Vec::new(),
            explained: Vec::new(),
            chain: Default::default(),
            blocks: Vec::new(),
            null_limits: Vec::new(),
        },
        sources: Vec::new(),
    };
    let dir = tempfile::tempdir().expect("a temporary folder");
    let path = dir.path().join("big.map");
    let (mut writer, _) = MapAppender::open(&path).expect("lock");

    let started = Instant::now();
    writer.save(&map).expect("save");
    let save = started.elapsed().as_secs_f64();

    let new_columns: Vec<f64> = (0..100 * n).map(|_| value()).collect();
    let ids: Vec<String> = (0..100).map(|k| format!("new-{k}")).collect();
    let started = Instant::now();
    for round in 0..10 {
        writer
            .append(&MapDelta {
                frames: frames + 100 * (round + 1),
                first_frame: 0,
                new_columns: &new_columns,
                new_ids: &ids,
                pending: &map.state.pending,
                history: &[],
                explained: &[],
                chain: &Default::default(),
                blocks: &[],
                new_null_limits: &[],
                new_sources: &[],
            })
            .expect("append");
    }
    let append = started.elapsed().as_secs_f64() / 10.0;

    let started = Instant::now();
    let loaded = PlaceMap::load(&path).expect("load");
    let load = started.elapsed().as_secs_f64();
    assert_eq!(loaded.state.frames, frames + 1000);
    println!(
        "100k x 48 map ({:.1} MB): whole save {:.0} ms, 100-frame append {:.1} ms, load with 10 \
         segments {:.0} ms",
        std::fs::metadata(&path).map(|m| m.len()).unwrap_or(0) as f64 / 1e6,
        save * 1e3,
        append * 1e3,
        load * 1e3
    );
    if save >= 1.0 || load >= 1.0 {
        eprintln!("too slow: a whole save and a load must each take under a second");
        std::process::exit(1);
    }
}
