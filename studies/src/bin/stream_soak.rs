//! Stream soak: pipes N JSON lines (default 100,000), 1 % of them malformed, through
//! `l1place stream` and checks one answer per line, in order, none lost; samples the stream's
//! resident memory as it goes and compares its growth with the raw size of the map it holds.
//!
//! `cargo build --release && cargo run --release -p l1place-studies --bin stream_soak -- [LINES] [l1|nn] [N]`
//! (the binary is taken from beside this study's, `target/release/l1place`).

use std::io::{BufRead, BufReader, Write};
use std::process::{Command, Stdio};
use std::time::Instant;

fn descriptor(seed: u64, n: usize) -> Vec<f64> {
    let mut x = seed.wrapping_mul(0x9E37_79B9_7F4A_7C15) | 1;
    (0..n)
        .map(|_| {
            x ^= x << 13;
            x ^= x >> 7;
            x ^= x << 17;
            (x >> 11) as f64 / (1u64 << 53) as f64 - 0.5
        })
        .collect()
}

fn rss_kb(pid: u32) -> Option<u64> {
    let status = std::fs::read_to_string(format!("/proc/{pid}/status")).ok()?;
    status
        .lines()
        .find(|l| l.starts_with("VmRSS:"))
        .and_then(|l| l.split_whitespace().nth(1))
        .and_then(|v| v.parse().ok())
}

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let total: usize = args.get(1).and_then(|a| a.parse().ok()).unwrap_or(100_000);
    let method = args.get(2).cloned().unwrap_or_else(|| "nn".into());
    let n: usize = args.get(3).and_then(|a| a.parse().ok()).unwrap_or(8);
    let exe = std::env::current_exe().expect("own path");
    let binary = exe
        .parent()
        .map(|release| release.join("l1place"))
        .expect("target/release");
    let mut child = Command::new(&binary)
        .args(["stream", "--descriptor", "file", "--method", &method])
        .stdin(Stdio::piped())
        .stdout(Stdio::piped())
        .spawn()
        .unwrap_or_else(|e| panic!("{}: {e}", binary.display()));
    let pid = child.id();
    let mut stdin = child.stdin.take().expect("stdin");
    let writer = std::thread::spawn(move || {
        let mut out = std::io::BufWriter::new(&mut stdin);
        for k in 0..total {
            if k % 100 == 37 {
                writeln!(out, "{{\"id\": \"bad{k}\", \"descriptor\": [1, 2,").unwrap();
            } else {
                let d = descriptor(k as u64, n);
                writeln!(
                    out,
                    "{}",
                    serde_json::json!({"id": format!("f{k}"), "descriptor": d})
                )
                .unwrap();
            }
        }
    });
    let started = Instant::now();
    let reader = BufReader::new(child.stdout.take().expect("stdout"));
    let (mut answers, mut errors, mut frames, mut wrong) = (0usize, 0usize, 0usize, 0usize);
    let mut samples = Vec::new();
    let first_rss = rss_kb(pid).unwrap_or(0);
    for line in reader.lines() {
        let line = line.expect("a line");
        let reply: serde_json::Value = serde_json::from_str(&line).expect("JSON");
        let k = answers;
        answers += 1;
        if k % 100 == 37 {
            errors += 1;
            wrong += usize::from(reply["line"] != k + 1);
        } else {
            wrong += usize::from(reply["id"] != format!("f{k}") || reply["frame"] != frames);
            frames += 1;
        }
        if answers % (total / 10).max(1) == 0 {
            samples.push((answers, frames, rss_kb(pid).unwrap_or(0)));
        }
    }
    writer.join().expect("writer");
    let status = child.wait().expect("exit");
    println!(
        "{total} lines ({method}, n = {n}): {answers} answers, {frames} frames, {errors} errors, \
         {wrong} out of order or wrong, exit {status}, {:.1} s",
        started.elapsed().as_secs_f64()
    );
    println!("  rss at start {first_rss} KB");
    for (answers, frames, rss) in &samples {
        let map_kb = frames * (8 * n + 8) / 1024;
        println!("  after {answers:>7} lines: rss {rss:>7} KB, raw map {map_kb:>6} KB");
    }
    if let (Some(a), Some(b)) = (samples.first(), samples.last()) {
        let growth = b.2.saturating_sub(a.2) as f64 * 1024.0 / (b.1 - a.1).max(1) as f64;
        println!(
            "  rss growth {growth:.0} bytes/frame from the first sample to the last; the map's \
             descriptors take {} bytes/frame",
            8 * n
        );
    }
    assert_eq!(answers, total, "answers lost");
    assert_eq!(wrong, 0, "answers out of order");
}
