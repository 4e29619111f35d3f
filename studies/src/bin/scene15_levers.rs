//! Scene-15 descriptor levers, measured by cross-validation inside the 1,500 training images
//! only (the test split is not read unless `TEST` is given): for each configuration, λ is
//! chosen per rule by [`select_lambda`] and the CV mean per-class accuracy of the sum rule,
//! the residual rule and the cosine 1-NN are printed. A configuration is
//! `SPEC[@K[~W]][|mirror]`: `SPEC` any descriptor spec of the library, e.g. `centrist`,
//! `centrist+gist*0.6` or `centrist^0.5+gist^0.5*0.6` (a concatenation is combined from its
//! cached parts by `ConcatSpec::combine`, the code `describe` runs); `@K` a PCA to K axes fitted
//! on each fold's training part, `~W` its whitening strength; `|mirror` adds the left–right
//! mirrored training images as extra atoms of the same class (never held out: a held-out
//! image's mirror is not in its fold's dictionary). Descriptors are read from / written to
//! $STUDY_CACHE (default /tmp/scene15-cache), as `scene15_study` does.
//!
//! `cargo run --release -p l1place-studies --bin scene15_levers -- ROOT CONFIGS LAMBDAS FOLDS HELD [TEST]`,
//! e.g. `... ../shared/datasets/scene15 'centrist@256;centrist+gist*0.6@256~0.5'
//! 0.02,0.05,0.1 5 3` (configurations separated by `;`). With `TEST=1` the last
//! configuration is also trained on all 1,500 and evaluated once on the test split with the
//! CV-chosen λ of each rule, printing the time per test image; with `TEST=time` nothing is
//! selected (every rule runs at the first λ of the grid) and the test split is not scored:
//! every 50th test image (`$TIME_STEP`) is decoded, described and classified on one thread,
//! printing the CPU time of each stage and the end-to-end time (file → decision) per model;
//! with `$TIME_REPEAT=R` each stage counts its least CPU time of R runs. The ℓ1 rules are
//! `$STUDY_RULES` (default `sum,residual`).

use anyhow::{bail, Context, Result};
use l1place::datasets::{labelled_folders, read_matrix, write_npy, FeatureMatrix, Orientation};
use l1place::features::{load_grey, DescriptorSpec, Extractor};
use l1place::tasks::categorize::{
    evaluate, select_lambdas, CategorizeSettings, Categorizer, Method, Rule, SelectionSettings,
};
use rayon::prelude::*;
use std::path::{Path, PathBuf};
use std::time::Instant;

fn cached(
    spec: DescriptorSpec,
    paths: &[PathBuf],
    file: &Path,
    mirror: bool,
) -> Result<Vec<Vec<f64>>> {
    if let Ok(m) = read_matrix(file, Orientation::RowPerFrame) {
        return Ok((0..m.cols).map(|k| m.column(k).to_vec()).collect());
    }
    let started = Instant::now();
    let extractor = Extractor::new(spec)?;
    let described: Vec<Vec<f64>> = paths
        .par_iter()
        .map(|p| {
            let image = load_grey(p)?;
            let image = if mirror { image.mirrored() } else { image };
            Ok(extractor.describe(&image)?)
        })
        .collect::<Result<_>>()?;
    eprintln!(
        "described {} images with {spec}{} in {:.1} s",
        paths.len(),
        if mirror { " (mirrored)" } else { "" },
        started.elapsed().as_secs_f64()
    );
    let matrix = FeatureMatrix {
        rows: extractor.dim(),
        cols: described.len(),
        data: described.concat(),
    };
    write_npy(file, &matrix, Orientation::RowPerFrame)
        .with_context(|| format!("descriptor cache {}", file.display()))?;
    Ok(described)
}

struct Config {
    spec: DescriptorSpec,
    pca: Option<usize>,
    whiten: f64,
    mirror: bool,
}

fn parse(s: &str) -> Result<Config> {
    let (s, mirror) = match s.split_once('|') {
        Some((s, m)) => (s, m == "mirror"),
        None => (s, false),
    };
    let (s, pca, whiten) = match s.split_once('@') {
        Some((s, p)) => match p.split_once('~') {
            Some((k, w)) => (
                s,
                Some(k.parse().with_context(|| format!("PCA size {k:?}"))?),
                w.parse().with_context(|| format!("whitening {w:?}"))?,
            ),
            None => (
                s,
                Some(p.parse().with_context(|| format!("PCA size {p:?}"))?),
                0.0,
            ),
        },
        None => (s, None, 0.0),
    };
    Ok(Config {
        spec: s.parse().with_context(|| format!("descriptor {s:?}"))?,
        pca,
        whiten,
        mirror,
    })
}

struct Sets {
    cache: PathBuf,
    train: Vec<PathBuf>,
    test: Vec<PathBuf>,
}

impl Sets {
    /// A single descriptor of every image of `side` (train, test or mirror), cached.
    fn single(&self, spec: DescriptorSpec, side: &str) -> Result<Vec<Vec<f64>>> {
        let tag = spec.to_string().replace(':', "_");
        let (paths, mirror) = match side {
            "train" => (&self.train, false),
            "test" => (&self.test, false),
            _ => (&self.train, true),
        };
        let dim = spec
            .dim()
            .with_context(|| format!("{spec} has no fixed length"))?;
        let file = self.cache.join(format!("{tag}-{dim}-{side}.npy"));
        cached(spec, paths, &file, mirror)
    }

    /// The descriptors of `config.spec`: a concatenation is combined from its cached parts by
    /// the library's own [`ConcatSpec::combine`], so the study measures exactly the spec.
    fn descriptors(&self, config: &Config, side: &str) -> Result<Vec<Vec<f64>>> {
        let DescriptorSpec::Concat(concat) = config.spec else {
            return self.single(config.spec, side);
        };
        let parts: Vec<Vec<Vec<f64>>> = concat
            .parts()
            .map(|p| self.single(DescriptorSpec::from(p.kind), side))
            .collect::<Result<_>>()?;
        (0..parts.first().map_or(0, Vec::len))
            .map(|i| {
                let row: Vec<&[f64]> = parts.iter().map(|p| p[i].as_slice()).collect();
                Ok(concat.combine(&row)?)
            })
            .collect()
    }
}

/// Argument `i` of the command line, or an error with the usage.
fn arg(args: &[String], i: usize) -> Result<&str> {
    match args.get(i) {
        Some(a) => Ok(a),
        None => bail!("argument {i} is missing: ROOT CONFIGS LAMBDAS FOLDS HELD_OUT [1|time]"),
    }
}

fn main() -> Result<()> {
    let args: Vec<String> = std::env::args().collect();
    let root = PathBuf::from(arg(&args, 1)?);
    let configs: Vec<(String, Config)> = arg(&args, 2)?
        .split(';')
        .map(|s| Ok((s.to_string(), parse(s)?)))
        .collect::<Result<_>>()?;
    let grid: Vec<f64> = arg(&args, 3)?
        .split(',')
        .map(|s| s.parse().with_context(|| format!("lambda {s:?}")))
        .collect::<Result<_>>()?;
    let folds: usize = arg(&args, 4)?.parse().context("FOLDS")?;
    let held: usize = arg(&args, 5)?.parse().context("HELD_OUT")?;
    let mode = args.get(6).filter(|s| *s == "1" || *s == "time");
    let cache =
        PathBuf::from(std::env::var("STUDY_CACHE").unwrap_or_else(|_| "/tmp/scene15-cache".into()));
    std::fs::create_dir_all(&cache).with_context(|| format!("cache folder {}", cache.display()))?;
    let train = labelled_folders(&root.join("train"))?;
    let test = labelled_folders(&root.join("test"))?;
    let classes = train.classes.len();
    let labels: Vec<usize> = train.items.iter().map(|(_, c)| *c).collect();
    let test_labels: Vec<usize> = test.items.iter().map(|(_, c)| *c).collect();
    let sets = Sets {
        cache,
        train: train.items.iter().map(|(p, _)| p.clone()).collect(),
        test: test.items.iter().map(|(p, _)| p.clone()).collect(),
    };
    let selection = SelectionSettings {
        folds,
        grid: grid.clone(),
        held_out_per_class: Some(held),
    };
    // The ℓ1 rules to select λ for ($STUDY_RULES, default sum,residual), then the 1-NN.
    let rules: Vec<Rule> = std::env::var("STUDY_RULES")
        .unwrap_or_else(|_| "sum,residual".into())
        .split(',')
        .map(|r| {
            <Rule as clap::ValueEnum>::from_str(r, true)
                .map_err(|e| anyhow::anyhow!("rule {r}: {e}"))
        })
        .collect::<Result<_>>()?;
    println!(
        "config\t(rule: CV-chosen λ, CV mean class accuracy)…\tnn_cv\tfirst_rule_cv_grid\tseconds"
    );
    let mut last = None;
    for (name, config) in &configs {
        let started = Instant::now();
        let mut a = sets.descriptors(config, "train")?;
        let mut la = labels.clone();
        let extra = if config.mirror {
            Some(sets.descriptors(config, "mirror")?)
        } else {
            None
        };
        let settings = CategorizeSettings {
            pca: config.pca,
            whiten: config.whiten,
            ..CategorizeSettings::default()
        };
        let mut variants: Vec<(Method, Rule)> = rules.iter().map(|&r| (Method::L1, r)).collect();
        variants.push((Method::Nn, Rule::Sum));
        if mode.is_some_and(|m| m == "time") {
            // Timing only: no selection, every rule at the first λ of the grid.
            if let Some(m) = &extra {
                a.extend(m.iter().cloned());
                la.extend(labels.iter().copied());
            }
            let mut variants = vec![(Method::Nn, Rule::Sum)];
            variants.extend(rules.iter().map(|&r| (Method::L1, r)));
            let models: Vec<Categorizer> = variants
                .iter()
                .map(|&(method, rule)| {
                    let settings = CategorizeSettings {
                        method,
                        rule,
                        lambda: grid[0],
                        ..settings.clone()
                    };
                    Categorizer::new(settings, &a, &la, classes, None)
                })
                .collect::<Result<_, _>>()?;
            timing(config, &models, &sets.test)?;
            continue;
        }
        let mut chosen = select_lambdas(
            &settings,
            &selection,
            &a,
            &labels,
            extra.as_deref(),
            classes,
            &variants,
        )?;
        let Some(nn) = chosen.pop() else {
            bail!("the selection returned no variant");
        };
        let best = |s: &l1place::tasks::categorize::LambdaSelection| {
            s.grid
                .iter()
                .position(|&l| l == s.lambda)
                .map_or(f64::NAN, |k| s.mean_class_accuracy[k])
        };
        let cells: Vec<String> = rules
            .iter()
            .zip(&chosen)
            .map(|(r, s)| format!("{r:?}: {} {:.3}", s.lambda, best(s)))
            .collect();
        println!(
            "{name}\t{}\t{:.3}\t{:?}\t{:.0}",
            cells.join("\t"),
            nn.mean_class_accuracy[0],
            chosen[0]
                .mean_class_accuracy
                .iter()
                .map(|v| (v * 1e3).round() / 1e3)
                .collect::<Vec<_>>(),
            started.elapsed().as_secs_f64()
        );
        if let Some(m) = extra {
            a.extend(m);
            la.extend(labels.iter().copied());
        }
        let lambdas: Vec<f64> = chosen.iter().map(|s| s.lambda).collect();
        last = Some((config, a, la, lambdas));
    }
    if mode != Some(&"1".to_string()) {
        return Ok(());
    }
    let Some((config, a, la, lambdas)) = last else {
        bail!("no configuration to test");
    };
    let mut variants = vec![(Method::Nn, Rule::Sum, lambdas[0])];
    variants.extend(
        rules
            .iter()
            .zip(&lambdas)
            .map(|(&r, &l)| (Method::L1, r, l)),
    );
    let models: Vec<Categorizer> = variants
        .iter()
        .map(|&(method, rule, lambda)| {
            let settings = CategorizeSettings {
                method,
                rule,
                lambda,
                pca: config.pca,
                whiten: config.whiten,
                ..CategorizeSettings::default()
            };
            Categorizer::new(settings, &a, &la, classes, Some(&train.classes))
        })
        .collect::<Result<_, _>>()?;
    let b = sets.descriptors(config, "test")?;
    for (model, &(method, rule, lambda)) in models.iter().zip(&variants) {
        let started = Instant::now();
        let records = model.classify_all(&b, &|| {})?;
        let wall = started.elapsed().as_secs_f64();
        let m = evaluate(&records, &test_labels, &train.classes)?;
        let n = records.len() as f64;
        let ms = records.iter().map(|r| r.seconds).sum::<f64>() * 1e3 / n;
        let steps = records.iter().map(|r| r.steps).sum::<usize>() as f64 / n;
        println!(
            "TEST {method:?} {rule:?} λ={lambda}: mean class acc {:.4}, accuracy {:.4}, no decision {:.4}, {ms:.2} ms/image (summed per-image), {steps:.0} steps, wall {wall:.1} s for {} images, {} atoms",
            m.mean_class_accuracy, m.accuracy, m.no_decision_rate, records.len(), a.len()
        );
    }
    Ok(())
}

/// CPU time of the calling thread in seconds (POSIX `clock_gettime(CLOCK_THREAD_CPUTIME_ID)`,
/// exact to the nanosecond, unlike `/proc/thread-self/schedstat`, which advances by scheduler
/// ticks), so that a loaded machine does not inflate the per-image costs.
fn thread_cpu() -> f64 {
    #[repr(C)]
    struct Timespec {
        seconds: i64,
        nanoseconds: i64,
    }
    extern "C" {
        fn clock_gettime(clock: i32, time: *mut Timespec) -> i32;
    }
    const CLOCK_THREAD_CPUTIME_ID: i32 = 3;
    let mut t = Timespec {
        seconds: 0,
        nanoseconds: 0,
    };
    // SAFETY: `t` is a valid, writable timespec; the call only writes into it.
    let status = unsafe { clock_gettime(CLOCK_THREAD_CPUTIME_ID, &mut t) };
    if status == 0 {
        t.seconds as f64 + t.nanoseconds as f64 * 1e-9
    } else {
        f64::NAN
    }
}

/// Where the time per test image goes, on one thread, over every `$TIME_STEP`-th (default 50th) test image: decoding,
/// each descriptor part, and classification by each model (the 1-NN's time is the PCA
/// projection plus 1,500 dot products, so `l1 − nn` is the solve and the rule).
fn timing(config: &Config, models: &[Categorizer], test: &[PathBuf]) -> Result<()> {
    let parts: Vec<DescriptorSpec> = match config.spec {
        DescriptorSpec::Concat(c) => c.parts().map(|p| DescriptorSpec::from(p.kind)).collect(),
        single => vec![single],
    };
    let extractors: Vec<Extractor> = parts
        .iter()
        .map(|&p| Extractor::new(p))
        .collect::<Result<_, _>>()?;
    // One solver per model, reused across images as `classify_all` does on each thread.
    let mut solvers: Vec<_> = models
        .iter()
        .map(|_| l1place::engine::Homotopy::default())
        .collect();
    let step = std::env::var("TIME_STEP")
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or(50);
    let images: Vec<&PathBuf> = test.iter().step_by(step).collect();
    eprintln!("timing {} images", images.len());
    let mut decode = 0.0;
    let mut per_part = vec![0.0; parts.len()];
    let mut combine = 0.0;
    let mut per_model = vec![0.0; models.len()];
    let mut steps = vec![0usize; models.len()];
    // `TIME_REPEAT=R`: every stage of every image runs R times and its least CPU time counts,
    // so a stall caused by the other jobs on the machine (cache and memory traffic) is not
    // charged to the stage.
    let repeat: usize = std::env::var("TIME_REPEAT")
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or(1);
    let clock = thread_cpu;
    let least = |repeat: usize, run: &mut dyn FnMut()| -> f64 {
        let mut best = f64::INFINITY;
        for _ in 0..repeat.max(1) {
            let t = clock();
            run();
            best = best.min(clock() - t);
        }
        best
    };
    for (k, path) in images.iter().enumerate() {
        let mut image = None;
        decode += least(repeat, &mut || image = Some(load_grey(path)));
        let image = image.expect("ran once")?;
        let mut ds = Vec::new();
        for (e, acc) in extractors.iter().zip(per_part.iter_mut()) {
            let mut d = None;
            *acc += least(repeat, &mut || d = Some(e.describe(&image)));
            ds.push(d.expect("ran once")?);
        }
        let mut d = None;
        combine += least(repeat, &mut || {
            d = Some(match config.spec {
                DescriptorSpec::Concat(c) => {
                    let rows: Vec<&[f64]> = ds.iter().map(Vec::as_slice).collect();
                    c.combine(&rows)
                }
                _ => Ok(ds.last().cloned().unwrap_or_default()),
            })
        });
        let d = d.expect("ran once")?;
        for (((model, acc), st), solver) in models
            .iter()
            .zip(per_model.iter_mut())
            .zip(steps.iter_mut())
            .zip(solvers.iter_mut())
        {
            // Each repetition starts from the solver as the previous image left it.
            let before = solver.clone();
            let mut best = f64::INFINITY;
            let mut record = None;
            for _ in 0..repeat.max(1) {
                *solver = before.clone();
                let t = clock();
                let r = model.classify(solver, k, &d)?;
                best = best.min(clock() - t);
                record = Some(r);
            }
            *acc += best;
            *st += record.expect("ran once").steps;
        }
    }
    let n = images.len() as f64;
    let ms = |s: f64| s * 1e3 / n;
    println!(
        "TIME {} images, one thread, CPU ms per image: decode {:.2}",
        images.len(),
        ms(decode)
    );
    for (p, s) in parts.iter().zip(&per_part) {
        println!("TIME describe {p}: {:.2}", ms(*s));
    }
    println!("TIME combine: {:.2}", ms(combine));
    for ((m, s), count) in models.iter().zip(&per_model).zip(&steps) {
        let st = m.settings();
        println!(
            "TIME classify {:?} {:?} λ={} (pca {:?}): {:.2} ms, {:.1} steps",
            st.method,
            st.rule,
            st.lambda,
            st.pca,
            ms(*s),
            *count as f64 / n
        );
        let before = decode + per_part.iter().sum::<f64>() + combine;
        println!(
            "TIME end to end (file → descriptor → decision) {:?} {:?}: {:.2} ms",
            st.method,
            st.rule,
            ms(before + *s)
        );
    }
    Ok(())
}
