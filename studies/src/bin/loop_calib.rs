//! The study behind the eighth round of `loops` decisions (does the operating point transfer to
//! worlds nobody tuned on?). The solves and the ranking do not depend on the decision, so each
//! set is run once at the defaults and every frame's decision inputs are cached; decisions are
//! then rescored offline from the cache.
//!
//! * `cargo run --release -p l1place-studies --bin loop_calib -- cache DIR SETS`: runs the default detector on
//!   each set (SETS as in `loop_defaults`) and writes `DIR/SET.csv`: per frame whether it is
//!   scored (inside the ground truth), whether its hypothesis is correct, whether it has a loop,
//!   the default decision's ratio ρ (the best over the lengths of the `max` line over ē, the
//!   quantity `--decision explained` tests against τ), the ranking score, the explained share,
//!   the share of the line's evidence that falls on the hypothesis's place, and the margin's
//!   S₂ and μ over the place-level field; the header holds the ground truth's positives and the
//!   best recall at precision ≥ 0.9 of the ranking.
//! * `cargo run --release -p l1place-studies --bin loop_calib -- score DIR SETS RULE...`: for each rule, the
//!   precision / recall of each set's operating point and whether it meets the target
//!   (precision ≥ 0.85 and recall ≥ 0.7 × best recall), with the count of sets met. A RULE is
//!   `/`-separated `key=value`: `d` (fixed|recent|share|both|margin), `tau`, and the decision's
//!   own keys (see [`Rule`]); a value `a,b,c` expands the rule over each value.

use anyhow::{bail, Context, Result};
use l1place::tasks::loop_closure::{evaluate, LoopDetector, LoopSettings};
use std::fmt::Write as _;
use std::path::Path;

#[path = "loop_sets/mod.rs"]
mod loop_sets;
use loop_sets::{best_recall, line_scores, load};

/// One frame's decision inputs.
#[derive(Clone, Copy, Default)]
struct Frame {
    scored: bool,
    correct: bool,
    has_loop: bool,
    rho: f64,
    score: f64,
    explained: f64,
    share: f64,
    outside: f64,
    background: f64,
}

/// A cached run: its frames, positives and the best recall at precision ≥ 0.9.
struct Cached {
    frames: Vec<Frame>,
    positives: usize,
    best: f64,
}

/// The `max`-slack line of column `h` over `length` frames back from `i` with slope `slope`,
/// and the share of those frames' evidence within ±1 of the line.
fn line(rows: &[Vec<f64>], i: usize, h: usize, length: usize, slope: isize) -> (f64, f64) {
    let (mut total, mut place, mut mass) = (0.0, 0.0, 0.0);
    for k in 0..length.min(i + 1) {
        let row = &rows[i - k];
        let c = h as isize - slope * k as isize;
        if row.is_empty() {
            continue;
        }
        mass += row.iter().sum::<f64>();
        if c < 0 || c as usize >= row.len() {
            continue;
        }
        let c = c as usize;
        let near = &row[c.saturating_sub(1)..=(c + 1).min(row.len() - 1)];
        total += near.iter().copied().fold(0.0, f64::max);
        place += near.iter().sum::<f64>();
    }
    (
        total / length as f64,
        if mass > 0.0 { place / mass } else { 0.0 },
    )
}

/// The place-level field (mean over ±1, best of the lengths and of slopes ±1) of frame `i`.
fn field(means: &[Vec<f64>], i: usize, lengths: &[usize], columns: usize) -> Vec<f64> {
    let mut best = vec![0.0f64; columns];
    for &length in lengths {
        for (out, s) in best.iter_mut().zip(line_scores(means, i, length, columns)) {
            *out = out.max(s);
        }
    }
    best
}

fn file_of(dir: &str, set: &str) -> std::path::PathBuf {
    Path::new(dir).join(format!("{}.csv", set.replace([':', '@'], "_")))
}

fn cache(dir: &str, sets: &str) -> Result<()> {
    std::fs::create_dir_all(dir)?;
    for set in sets.split(',') {
        let (frames, truth_for) = load(set)?;
        let settings = LoopSettings::default();
        let tau = settings.tau;
        let lengths = settings.lengths();
        let truth = truth_for(settings.window)?;
        let mut detector = LoopDetector::new(settings, frames.dimension)?;
        let mut records = Vec::new();
        let mut rows: Vec<Vec<f64>> = Vec::new();
        let mut means: Vec<Vec<f64>> = Vec::new();
        let mut shares: Vec<f64> = Vec::new();
        let mut out = Vec::new();
        for (i, d) in frames.descriptors.iter().enumerate() {
            let record = detector.process(d)?;
            let row = detector.evidence().to_vec();
            means.push(
                (0..row.len())
                    .map(|c| {
                        row[c.saturating_sub(1)..=(c + 1).min(row.len() - 1)]
                            .iter()
                            .sum::<f64>()
                            / 3.0
                    })
                    .collect(),
            );
            rows.push(row);
            shares.push(1.0 - record.innovation_share);
            let mut f = Frame {
                scored: record.frame < truth.frames,
                has_loop: !truth.matches(record.frame).is_empty(),
                score: record.score,
                explained: 1.0 - record.innovation_share,
                ..Frame::default()
            };
            if let Some(h) = record.hypothesis {
                f.correct = truth.is_match(record.frame, h);
                if record.score > 0.0 && record.threshold.is_finite() && record.threshold > 0.0 {
                    f.rho = record.score * tau / record.threshold;
                }
                // The share of the line that decides: the (length, slope) with the best ρ.
                let mut top = -1.0;
                for &length in &lengths {
                    let n = length.min(i + 1);
                    let e = shares[i + 1 - n..].iter().sum::<f64>() / n as f64;
                    for slope in [1isize, -1] {
                        let (m, share) = line(&rows, i, h, length, slope);
                        let r = if e > 0.0 { m / e } else { 0.0 };
                        if r > top {
                            top = r;
                            f.share = share;
                        }
                    }
                }
                let columns = rows[i].len();
                let all = field(&means, i, &lengths, columns);
                f.outside = (0..columns)
                    .filter(|j| j.abs_diff(h) > 10)
                    .map(|j| all[j])
                    .fold(0.0, f64::max);
                f.background = all.iter().sum::<f64>() / columns.max(1) as f64;
            }
            out.push(f);
            records.push(record);
        }
        let e = evaluate(&records, &truth, tau);
        let best = best_recall(&e.pr, 0.9);
        let mut text = format!(
            "# positives {} best {best:.6} ap {:.6}\nscored,correct,has_loop,rho,score,explained,share,outside,background\n",
            truth.frames_with_match(),
            e.metrics.average_precision
        );
        for f in &out {
            writeln!(
                text,
                "{},{},{},{:.9},{:.9},{:.9},{:.9},{:.9},{:.9}",
                u8::from(f.scored),
                u8::from(f.correct),
                u8::from(f.has_loop),
                f.rho,
                f.score,
                f.explained,
                f.share,
                f.outside,
                f.background
            )?;
        }
        let path = file_of(dir, set);
        let temp = path.with_extension("tmp");
        std::fs::write(&temp, text)?;
        std::fs::rename(&temp, &path)?;
        println!(
            "{set}: {} frames, AP {:.3}, default P {:.3} R {:.3}, best R {best:.3}",
            out.len(),
            e.metrics.average_precision,
            e.metrics.precision,
            e.metrics.recall
        );
    }
    Ok(())
}

fn read(dir: &str, set: &str) -> Result<Cached> {
    let path = file_of(dir, set);
    let text = std::fs::read_to_string(&path).with_context(|| path.display().to_string())?;
    let mut lines = text.lines();
    let head: Vec<&str> = lines.next().context("header")?.split_whitespace().collect();
    let positives = head[2].parse()?;
    let best = head[4].parse()?;
    lines.next();
    let mut frames = Vec::new();
    for l in lines {
        let v: Vec<f64> = l.split(',').map(str::parse).collect::<Result<_, _>>()?;
        frames.push(Frame {
            scored: v[0] > 0.0,
            correct: v[1] > 0.0,
            has_loop: v[2] > 0.0,
            rho: v[3],
            score: v[4],
            explained: v[5],
            share: v[6],
            outside: v[7],
            background: v[8],
        });
    }
    Ok(Cached {
        frames,
        positives,
        best,
    })
}

/// A decision rule: `d` names it, `tau` its threshold, the rest its parameters.
#[derive(Clone, Debug)]
struct Rule {
    label: String,
    kind: String,
    tau: f64,
    /// Frames of the recent past read by `recent`.
    m: usize,
    /// `recent`: the quantile of the recent ρ that the threshold starts from.
    q: f64,
    /// `recent`: how far above the recent quantile, as a share of the room up to 1.
    c: f64,
    /// `both`: the share floor.
    s: f64,
    /// `recent`: frames before the calibration starts (fixed τ until then).
    warm: usize,
}

fn parse_rules(text: &str) -> Result<Vec<Rule>> {
    let mut rules = vec![String::new()];
    for pair in text.split('/') {
        let (key, values) = pair.split_once('=').context("key=value")?;
        rules = rules
            .into_iter()
            .flat_map(|r| {
                values.split(',').map(move |v| {
                    if r.is_empty() {
                        format!("{key}={v}")
                    } else {
                        format!("{r}/{key}={v}")
                    }
                })
            })
            .collect();
    }
    rules
        .into_iter()
        .map(|label| {
            let mut rule = Rule {
                label: label.clone(),
                kind: "fixed".into(),
                tau: 0.6,
                m: 100,
                q: 0.5,
                c: 0.5,
                s: 0.5,
                warm: 0,
            };
            for pair in label.split('/') {
                let (key, value) = pair.split_once('=').context("key=value")?;
                match key {
                    "d" => rule.kind = value.to_string(),
                    "tau" => rule.tau = value.parse()?,
                    "m" => rule.m = value.parse()?,
                    "q" => rule.q = value.parse()?,
                    "c" => rule.c = value.parse()?,
                    "s" => rule.s = value.parse()?,
                    "warm" => rule.warm = value.parse()?,
                    _ => bail!("unknown key {key}"),
                }
            }
            Ok(rule)
        })
        .collect()
}

/// The `q`-quantile of `values` (sorted copy).
fn quantile(values: &[f64], q: f64) -> f64 {
    let mut v = values.to_vec();
    v.sort_by(f64::total_cmp);
    v[((v.len() - 1) as f64 * q).round() as usize]
}

/// The accept decision of every frame of `run` under `rule` (causal: frame i reads frames < i).
fn decide(run: &Cached, rule: &Rule) -> Vec<bool> {
    let f = &run.frames;
    let mut accepted = vec![false; f.len()];
    for i in 0..f.len() {
        let x = &f[i];
        if x.score <= 0.0 {
            continue;
        }
        accepted[i] = match rule.kind.as_str() {
            "fixed" => x.rho >= rule.tau,
            "share" => x.share >= rule.tau,
            "both" => x.rho >= rule.tau && x.share >= rule.s,
            "prod" => x.rho * x.share.powf(rule.s) >= rule.tau,
            "margin" => {
                x.score > x.background
                    && 1.0 - (x.outside - x.background) / (x.score - x.background) >= rule.tau
            }
            "recent" => {
                // The threshold rises above τ when the recent frames' ρ are high: τ, or the
                // recent q-quantile lifted by c of its room up to 1, whichever is larger.
                let from = i.saturating_sub(rule.m);
                let past: Vec<f64> = f[from..i]
                    .iter()
                    .filter(|p| p.score > 0.0)
                    .map(|p| p.rho)
                    .collect();
                let threshold = if past.len() < rule.warm.max(1) {
                    rule.tau
                } else {
                    let base = quantile(&past, rule.q);
                    rule.tau.max(base + rule.c * (1.0 - base).max(0.0))
                };
                x.rho >= threshold
            }
            _ => false,
        };
    }
    accepted
}

/// Precision and recall of `accepted` on `run`.
fn point(run: &Cached, accepted: &[bool]) -> (usize, f64, f64) {
    let (mut acc, mut tp) = (0usize, 0usize);
    for (x, &a) in run.frames.iter().zip(accepted) {
        if x.scored && a {
            acc += 1;
            tp += usize::from(x.correct);
        }
    }
    let p = if acc == 0 {
        1.0
    } else {
        tp as f64 / acc as f64
    };
    (acc, p, tp as f64 / run.positives.max(1) as f64)
}

fn score(dir: &str, sets: &str, rules: &[String]) -> Result<()> {
    let runs: Vec<(String, Cached)> = sets
        .split(',')
        .map(|s| Ok((s.to_string(), read(dir, s)?)))
        .collect::<Result<_>>()?;
    for text in rules {
        for rule in parse_rules(text)? {
            let mut met = 0;
            let mut cells = String::new();
            let mut min_p = f64::INFINITY;
            for (_, run) in &runs {
                let accepted = decide(run, &rule);
                let (acc, p, r) = point(run, &accepted);
                let ok = p >= 0.85 && r >= 0.7 * run.best;
                met += usize::from(ok);
                min_p = min_p.min(p);
                let flag = match (p >= 0.85, r >= 0.7 * run.best) {
                    (true, true) => '+',
                    (false, _) => 'p',
                    (true, false) => 'r',
                };
                write!(cells, " {flag}{p:.2}/{r:.2}({acc})")?;
            }
            println!(
                "{:<44} met {met:>2}/{} minP {min_p:.3} |{cells}",
                rule.label,
                runs.len()
            );
        }
    }
    Ok(())
}

fn main() -> Result<()> {
    let args: Vec<String> = std::env::args().skip(1).collect();
    match args.first().map(String::as_str) {
        Some("cache") if args.len() == 3 => cache(&args[1], &args[2]),
        Some("score") if args.len() >= 3 => score(&args[1], &args[2], &args[3..]),
        Some("show") if args.len() == 3 => {
            for set in args[2].split(',') {
                let run = read(&args[1], set)?;
                println!("{set}: positives {} best {:.3}", run.positives, run.best);
            }
            Ok(())
        }
        _ => bail!("usage: loop_calib cache DIR SETS | score DIR SETS RULE..."),
    }
}
