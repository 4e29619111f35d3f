//! `l1place solve`: the engine on its own. Reads a dictionary and observations from .npy/.csv
//! (one atom / one observation per column, or per row with `--layout rows`, the layout
//! `describe` writes), solves each observation with the chosen solver(s) and reports
//! coefficients, objective, status, steps, KKT violation and the median solve time over
//! `--repeat` runs (solve only, I/O excluded), behind a progress bar.

use super::common::{self, emit};
use anyhow::{bail, Context, Result};
use clap::{Args, ValueEnum};
use l1place::datasets::matrix::{read_matrix, FeatureMatrix, Orientation};
use l1place::engine::{
    certificate::correlate, ClarabelSolver, Dictionary, Formulation, Homotopy, Normalization,
    Problem, Solution, Solver, Status,
};
use serde::Serialize;
use std::path::PathBuf;
use std::time::Instant;

/// Arguments of `l1place solve`.
#[derive(Debug, Args)]
pub struct SolveArgs {
    /// Dictionary A (n×m): .npy or .csv with one atom per column (per row with --layout rows).
    #[arg(long)]
    dict: PathBuf,
    /// Observations B (n×k): .npy or .csv with one observation per column (per row with
    /// --layout rows); a 1-D .npy is one observation.
    #[arg(long)]
    obs: PathBuf,
    /// How --dict and --obs hold their vectors: columns (n×m, the mathematical layout) or rows
    /// (m×n: one atom / observation per row, as `l1place describe` writes).
    #[arg(long, value_enum, default_value_t = Layout::Columns)]
    layout: Layout,
    /// Lasso weight λ (> 0), absolute: the engine's own parameter (see the defaults rule).
    #[arg(long, default_value_t = 0.05, allow_negative_numbers = true)]
    lambda: f64,
    /// Solve over D = A instead of D = [A I].
    #[arg(long)]
    no_identity: bool,
    /// Require unit-norm atoms instead of normalising them.
    #[arg(long, conflicts_with = "no_normalize")]
    require_unit_norm: bool,
    /// Solve on A exactly as given (columns of any non-zero norm): the general lasso.
    #[arg(long)]
    no_normalize: bool,
    /// Which problem: lasso (6), basis pursuit (4) or BPDN (5).
    #[arg(long, value_enum, default_value_t = ProblemKind::Lasso)]
    problem: ProblemKind,
    /// Residual bound ε for BPDN (≥ 0).
    #[arg(long, default_value_t = 0.1, allow_negative_numbers = true)]
    epsilon: f64,
    /// Solver; auto = homotopy, or clarabel for basis pursuit.
    #[arg(long, value_enum, default_value_t = SolverKind::Auto)]
    solver: SolverKind,
    /// Repeat each solve K times and report the median time.
    #[arg(long, default_value_t = 1, value_parser = clap::value_parser!(u32).range(1..))]
    repeat: u32,
    /// Print the full result as JSON on stdout.
    #[arg(long)]
    json: bool,
}

/// How the matrix files hold their vectors.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum, Serialize)]
#[serde(rename_all = "snake_case")]
enum Layout {
    /// One atom / observation per column (n×m).
    Columns,
    /// One atom / observation per row (m×n), as `describe` writes.
    Rows,
}

impl Layout {
    /// The reader's orientation for this layout.
    fn orientation(self) -> Orientation {
        match self {
            Layout::Columns => Orientation::ColumnPerFrame,
            Layout::Rows => Orientation::RowPerFrame,
        }
    }

    /// "column" or "row".
    fn noun(self) -> &'static str {
        match self {
            Layout::Columns => "column",
            Layout::Rows => "row",
        }
    }
}

/// Problem choice.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
enum ProblemKind {
    /// min λ‖α‖₁ + ½‖Dα − b‖².
    Lasso,
    /// min ‖α‖₁ s.t. Dα = b.
    Bp,
    /// min ‖α‖₁ s.t. ‖Dα − b‖ ≤ ε.
    Bpdn,
}

/// Solver choice.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
enum SolverKind {
    /// Homotopy, or Clarabel where the homotopy does not apply (basis pursuit).
    Auto,
    /// LARS-lasso homotopy.
    Homotopy,
    /// Clarabel interior point.
    Clarabel,
    /// Both, with their differences.
    Both,
}

/// A concrete solver.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
enum Engine {
    Homotopy,
    Clarabel,
}

/// One solver's answer for one observation.
#[derive(Debug, Serialize)]
struct SolverReport {
    solver: Engine,
    #[serde(flatten)]
    solution: Solution,
    /// Dictionary column with the largest |x_j|.
    argmax_x: Option<usize>,
    /// Median solve time over the repeats, seconds.
    median_seconds: f64,
    /// Whether the solver certified its answer (status `solved`); when false, x and e are
    /// the last iterate of a solve that failed, not an answer.
    certified: bool,
}

/// Differences between the two solvers.
#[derive(Debug, Serialize)]
struct Difference {
    objective: f64,
    relative_objective: f64,
    max_coefficient: f64,
}

/// Everything reported for one observation.
#[derive(Debug, Serialize)]
struct ObservationReport {
    column: usize,
    results: Vec<SolverReport>,
    #[serde(skip_serializing_if = "Option::is_none")]
    difference: Option<Difference>,
}

/// The whole answer.
#[derive(Debug, Serialize)]
struct SolveReport {
    dictionary: PathBuf,
    observations: PathBuf,
    rows: usize,
    atoms: usize,
    /// How the files were read: one vector per column or per row.
    layout: Layout,
    identity: bool,
    formulation: Formulation,
    repeat: u32,
    /// Median time of one dense product `Aᵀv` (the homotopy's per-step floor), seconds.
    product_seconds: f64,
    reports: Vec<ObservationReport>,
}

/// Runs `l1place solve`.
pub fn run(args: SolveArgs) -> Result<()> {
    let formulation = match args.problem {
        ProblemKind::Lasso => Formulation::Lasso {
            lambda: args.lambda,
        },
        ProblemKind::Bp => Formulation::BasisPursuit,
        ProblemKind::Bpdn => Formulation::Bpdn {
            epsilon: args.epsilon,
        },
    };
    let (dictionary, b) = read_problem(&args)?;
    let solvers: &[Engine] = match (args.solver, args.problem) {
        (SolverKind::Auto, ProblemKind::Bp) | (SolverKind::Clarabel, _) => &[Engine::Clarabel],
        (SolverKind::Auto | SolverKind::Homotopy, _) => &[Engine::Homotopy],
        (SolverKind::Both, _) => &[Engine::Homotopy, Engine::Clarabel],
    };
    let mut reports = Vec::with_capacity(b.cols);
    let bar = common::progress_bar(b.cols * solvers.len() * args.repeat as usize, "solve");
    for column in 0..b.cols {
        let observation = b.column(column);
        let problem = Problem::new(&dictionary, observation, formulation)
            .with_context(|| format!("{} column {column}", args.obs.display()))?
            .with_identity(!args.no_identity);
        let mut results = Vec::new();
        for &name in solvers {
            results.push(timed_solve(name, &problem, args.repeat, &bar)?);
        }
        let difference = match results.as_slice() {
            [h, c] => Some(difference(&h.solution, &c.solution)),
            _ => None,
        };
        reports.push(ObservationReport {
            column,
            results,
            difference,
        });
    }
    bar.finish_and_clear();
    let product_seconds = time_product(&dictionary, args.repeat.max(5));
    let report = SolveReport {
        dictionary: args.dict,
        observations: args.obs,
        rows: dictionary.rows(),
        atoms: dictionary.cols(),
        layout: args.layout,
        identity: !args.no_identity,
        formulation,
        repeat: args.repeat,
        product_seconds,
        reports,
    };
    if args.json {
        emit(&serde_json::to_string_pretty(&report)?);
    } else {
        print_human(&report);
    }
    Ok(())
}

/// The dictionary (normalised as asked) and the observations, one per column, of `args`;
/// observations whose length is not the atoms' are an error naming both files.
fn read_problem(args: &SolveArgs) -> Result<(Dictionary, FeatureMatrix)> {
    let a = read_matrix(&args.dict, args.layout.orientation())?;
    let b = read_matrix(&args.obs, args.layout.orientation())?;
    if b.rows != a.rows {
        bail!(
            "{}: observations have {} values but the atoms of {} have {} (read one vector per \
             {}; --layout {} reads the other way)",
            args.obs.display(),
            b.rows,
            args.dict.display(),
            a.rows,
            args.layout.noun(),
            match args.layout {
                Layout::Columns => "rows",
                Layout::Rows => "columns",
            }
        );
    }
    let normalization = match (args.require_unit_norm, args.no_normalize) {
        (true, _) => Normalization::Require,
        (_, true) => Normalization::AsGiven,
        _ => Normalization::Normalize,
    };
    let dictionary = Dictionary::from_col_major(a.rows, a.cols, &a.data, normalization)
        .with_context(|| args.dict.display().to_string())?;
    Ok((dictionary, b))
}

/// Solves `repeat` times (one `bar` step each), each time with a fresh solver so that no
/// repeat starts from the support of the one before (the times are cold solves, as the peers'
/// are), and keeps the last solution with the median time.
fn timed_solve(
    name: Engine,
    problem: &Problem<'_>,
    repeat: u32,
    bar: &indicatif::ProgressBar,
) -> Result<SolverReport> {
    let mut times = Vec::with_capacity(repeat as usize);
    let mut last = None;
    for _ in 0..repeat {
        let mut solver: Box<dyn Solver> = match name {
            Engine::Homotopy => Box::new(Homotopy::default()),
            Engine::Clarabel => Box::new(ClarabelSolver::default()),
        };
        let solution = solver
            .solve(problem)
            .with_context(|| format!("{name:?} solver"))?;
        times.push(solution.seconds);
        last = Some(solution);
        bar.inc(1);
    }
    let solution = last.context("no repeat ran")?;
    times.sort_by(f64::total_cmp);
    let argmax_x = solution
        .x
        .iter()
        .enumerate()
        .filter(|(_, v)| **v != 0.0)
        .max_by(|p, q| p.1.abs().total_cmp(&q.1.abs()))
        .map(|(j, _)| j);
    Ok(SolverReport {
        solver: name,
        median_seconds: times[times.len() / 2],
        argmax_x,
        certified: solution.status == Status::Solved,
        solution,
    })
}

/// Median over `repeat` runs of one product `Aᵀv` with a unit v.
/// Untimed products before [`time_product`] times its own.
const WARM_PRODUCTS: usize = 3;

fn time_product(dictionary: &Dictionary, repeat: u32) -> f64 {
    let n = dictionary.rows();
    let v = vec![1.0 / (n.max(1) as f64).sqrt(); n];
    let mut out = vec![0.0; dictionary.cols()];
    // Untimed first: the solves may have read only the map's f32 copy, leaving the f64 columns
    // colder in the caches than a solve that streams them would.
    for _ in 0..WARM_PRODUCTS {
        correlate(dictionary, &v, &mut out);
    }
    let mut times: Vec<f64> = (0..repeat)
        .map(|_| {
            let started = Instant::now();
            correlate(dictionary, &v, &mut out);
            started.elapsed().as_secs_f64()
        })
        .collect();
    times.sort_by(f64::total_cmp);
    times[times.len() / 2]
}

fn difference(h: &Solution, c: &Solution) -> Difference {
    let max_coefficient =
        h.x.iter()
            .chain(&h.e)
            .zip(c.x.iter().chain(&c.e))
            .map(|(p, q)| (p - q).abs())
            .fold(0.0, f64::max);
    let objective = h.objective - c.objective;
    Difference {
        objective,
        relative_objective: objective.abs() / c.objective.abs().max(1e-300),
        max_coefficient,
    }
}

fn print_human(report: &SolveReport) {
    emit(&format!(
        "{} atoms of length {} (one per {} of {}){}, {}",
        report.atoms,
        report.rows,
        report.layout.noun(),
        report.dictionary.display(),
        if report.identity {
            " plus identity"
        } else {
            ""
        },
        report.formulation.name()
    ));
    emit(&format!(
        "one dense product Aᵀv: {:.3} ms (the per-step floor)",
        report.product_seconds * 1e3
    ));
    for observation in &report.reports {
        for r in &observation.results {
            let s = &r.solution;
            emit(&format!(
                "obs {:>4} {:<9} objective {:.10e}  {:?}  steps {:>4}  active {:>4}  kkt {:.1e}  argmax {}  innovation {:.3}  {:.3} ms",
                observation.column,
                format!("{:?}", r.solver).to_lowercase(),
                s.objective,
                s.status,
                s.steps,
                s.active,
                s.kkt_violation,
                r.argmax_x.map_or("-".to_string(), |j| j.to_string()),
                s.innovation_share(),
                r.median_seconds * 1e3
            ));
            if !r.certified {
                emit(&format!(
                    "         NOT CERTIFIED ({:?}): this solver's x and e are its last iterate, not an answer",
                    s.status
                ));
            }
        }
        if let Some(d) = &observation.difference {
            emit(&format!(
                "         difference: objective {:.2e} (relative {:.2e}), max coefficient {:.2e}",
                d.objective, d.relative_objective, d.max_coefficient
            ));
        }
    }
}
