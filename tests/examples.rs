//! The user examples in examples/ run here, each through the function its `main` calls, with
//! floors on what they find (the examples themselves are compiled by `cargo test` too).

use crate::common;

#[allow(dead_code)]
#[path = "../examples/engine.rs"]
mod engine;
#[allow(dead_code)]
#[path = "../examples/loop_closure.rs"]
mod loop_closure;

use l1place::datasets::GroundTruthSpec;

#[test]
fn the_engine_example_finds_the_revisited_column() {
    let (best, innovation) = engine::revisited_column().unwrap();
    assert_eq!(best, 3);
    assert!(innovation < 0.2, "{innovation}");
}

#[test]
fn the_loop_closure_example_closes_true_loops_on_rtabmap_corridor() {
    let Some(root) = common::dataset("rtabmap-corridor") else {
        return;
    };
    let loops = loop_closure::closed_loops(&root, "hog:64x48", &["ground_truth.bmp"]).unwrap();
    let spec: GroundTruthSpec = root
        .join("ground_truth.bmp")
        .display()
        .to_string()
        .parse()
        .unwrap();
    let gt = spec.load_loop(84, None, 0).unwrap();
    let correct = loops.iter().filter(|&&(i, j)| gt.is_match(i, j)).count();
    eprintln!("{} loops, {correct} correct", loops.len());
    assert!(loops.len() >= 25, "{} loops", loops.len());
    assert!(
        correct as f64 >= 0.9 * loops.len() as f64,
        "{correct} of {}",
        loops.len()
    );
}
