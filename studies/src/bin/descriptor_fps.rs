//! Frames per second of each descriptor, decoding included, on folders of images:
//! `cargo run --release -p l1place-studies --bin descriptor_fps -- DIR...` (all rayon threads; set
//! `RAYON_NUM_THREADS=1` for one core).

use std::path::PathBuf;
use std::time::Instant;

use l1place::features::{load_grey, DescriptorSpec, Extractor};
use rayon::prelude::*;

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let dirs: Vec<PathBuf> = std::env::args_os().skip(1).map(PathBuf::from).collect();
    let mut paths = Vec::new();
    for dir in &dirs {
        let mut files: Vec<PathBuf> = std::fs::read_dir(dir)?
            .filter_map(|e| e.ok().map(|e| e.path()))
            .filter(|p| {
                !p.to_string_lossy().contains("ground_truth")
                    && matches!(
                        p.extension().and_then(|e| e.to_str()),
                        Some("png" | "jpg" | "jpeg" | "bmp" | "pgm" | "ppm")
                    )
            })
            .collect();
        files.sort();
        paths.extend(files);
    }
    let first = load_grey(&paths[0])?;
    println!(
        "{} frames of {}x{}, {} threads",
        paths.len(),
        first.width,
        first.height,
        rayon::current_num_threads()
    );
    // Twice: the first pass also warms the file cache.
    for pass in ["decode only (cold)", "decode only (warm)"] {
        let start = Instant::now();
        let decoded: usize = paths
            .par_iter()
            .map(|p| load_grey(p).map(|i| i.pixels.len()).unwrap_or(0))
            .sum();
        let secs = start.elapsed().as_secs_f64();
        println!(
            "{pass:<22} {:>9.1} fps  ({decoded} pixels)",
            paths.len() as f64 / secs
        );
    }
    for spec in ["thumb:8x6", "thumb:32x24:patch5", "hog:64x48", "gist"] {
        let spec: DescriptorSpec = spec.parse()?;
        let extractor = Extractor::new(spec)?;
        let start = Instant::now();
        let frames = extractor.describe_paths(&paths, true, &|_| {})?;
        let secs = start.elapsed().as_secs_f64();
        println!(
            "{:<22} {:>9.1} fps  ({} described, {} skipped, {:.2} s)",
            spec.to_string(),
            paths.len() as f64 / secs,
            frames.descriptors.len(),
            frames.skipped.len(),
            secs
        );
    }
    Ok(())
}
