//! `match(reference, query)`: place recognition of query descriptors against a fixed
//! reference, with the CLI's `match` defaults on feature matrices (λ relative to λ₀,
//! `sequence="auto"`, margin decision, τ 0.45 for l1 and 0.25 for nn) through
//! [`PlaceMatcher`]; a 3-D reference gives each place a block of atoms
//! (`describe(..., atoms="crops:5x3@0.7")`); `region_reference` / `region_query` add the
//! CLI's default on image files, the per-set choice of [`choose_between`].

use crate::arrays;
use crate::settings::apply_kwargs;
use l1place::features::{DescriptorSpec, RegionGrid, RegionWindow};
use l1place::tasks::fusion::{
    choose_between, selected_records, Choice, Evidences, FuseTest, FUSE_REGION_DESCRIPTOR,
    FUSE_WINDOW,
};
use l1place::tasks::loop_closure::{LoopRecord, MATCH_TAU, MATCH_TAU_NN};
use l1place::tasks::places::{
    auto_sequence, auto_sequence_regions, Evidence, PlaceError, PlaceMatcher, PlaceSettings,
};
use l1place::tasks::regions::{RegionAtoms, RegionSettings, REGION_CANDIDATES};
use l1place::tasks::route::{self, RouteTest};
use l1place::tasks::Method;
use numpy::ndarray::Ix3;
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;
use pyo3::types::PyDict;

const KEYWORDS: &[&str] = &[
    "method",
    "lam",
    "lambda_rule",
    "sequence",
    "max_slope",
    "tau",
    "margin_radius",
    "evidence",
    "regions",
    "descriptor",
    "region_atoms",
    "region_candidates",
    "region_reference",
    "region_query",
    "region_descriptor",
    "fuse_test",
];

/// The reference as places of atoms: a (places, dim) array is one atom per place; a
/// (places, atoms, dim) array or a sequence of (atoms, dim) arrays a block per place.
fn places(reference: &Bound<'_, PyAny>) -> PyResult<Vec<Vec<Vec<f64>>>> {
    let ndim: Option<usize> = reference.getattr("ndim").and_then(|n| n.extract()).ok();
    match ndim {
        Some(3) => {
            let array = arrays::float64(reference, "reference", 3)?;
            let view = (array.as_array().into_dimensionality::<Ix3>())
                .map_err(|e| PyValueError::new_err(format!("reference: {e}")))?;
            Ok(view.outer_iter().map(arrays::owned_rows).collect())
        }
        None if !reference.is_instance_of::<pyo3::types::PyString>() => {
            let items: Vec<Bound<'_, PyAny>> = reference.try_iter()?.collect::<PyResult<_>>()?;
            items
                .iter()
                .map(|block| {
                    let array = arrays::float64(block, "reference block", 2)?;
                    Ok(arrays::owned_rows(arrays::matrix(
                        &array,
                        "reference block",
                    )?))
                })
                .collect()
        }
        _ => {
            let array = arrays::float64(reference, "reference", 2)?;
            let view = arrays::matrix(&array, "reference")?;
            Ok(arrays::owned_rows(view)
                .into_iter()
                .map(|r| vec![r])
                .collect())
        }
    }
}

/// The region keywords of `match`, as given.
struct RegionChoice {
    window: Option<String>,
    descriptor: Option<String>,
    atoms: RegionAtoms,
    candidates: usize,
}

impl Default for RegionChoice {
    fn default() -> Self {
        RegionChoice {
            window: None,
            descriptor: None,
            atoms: RegionAtoms::Regions,
            candidates: REGION_CANDIDATES,
        }
    }
}

impl RegionChoice {
    /// The region settings, `None` without `regions`; errors name the keyword at fault.
    fn settings(&self) -> PyResult<Option<RegionSettings>> {
        let Some(window) = &self.window else {
            if self.descriptor.is_some() {
                return Err(PyValueError::new_err(
                    "descriptor: only read with regions=\"DXxDY\"",
                ));
            }
            return Ok(None);
        };
        let bad =
            |name: &str, e: &dyn std::fmt::Display| PyValueError::new_err(format!("{name}: {e}"));
        let window: RegionWindow = window.parse().map_err(|e| bad("regions", &e))?;
        let Some(descriptor) = &self.descriptor else {
            return Err(PyValueError::new_err(
                "regions: give descriptor=\"hog:WxH\", the spec the descriptors were computed with",
            ));
        };
        let spec: DescriptorSpec = descriptor.parse().map_err(|e| bad("descriptor", &e))?;
        let grid = RegionGrid::of(&spec).map_err(|e| bad("descriptor", &e))?;
        if self.candidates == 0 {
            return Err(PyValueError::new_err("region_candidates: at least 1"));
        }
        Ok(Some(RegionSettings {
            grid,
            window,
            candidates: self.candidates,
            atoms: self.atoms,
            weighting: Default::default(),
        }))
    }
}

/// The second description of the same frames a fused `match` chooses from
/// (`region_reference`, `region_query`, `region_descriptor`, `fuse_test`).
#[derive(Default)]
struct FuseChoice {
    reference: Option<Py<PyAny>>,
    query: Option<Py<PyAny>>,
    descriptor: Option<String>,
    test: Option<FuseTest>,
}

impl FuseChoice {
    /// The two region arrays when both were given (either alone, or a fuse keyword without
    /// them, is refused naming it).
    fn arrays(&self) -> PyResult<Option<(&Py<PyAny>, &Py<PyAny>)>> {
        match (&self.reference, &self.query) {
            (Some(reference), Some(query)) => Ok(Some((reference, query))),
            (None, None) if self.descriptor.is_none() && self.test.is_none() => Ok(None),
            (None, None) => Err(PyValueError::new_err(
                "region_descriptor, fuse_test: only read with region_reference and region_query",
            )),
            _ => Err(PyValueError::new_err(
                "region_reference and region_query: give both (the same frames described with region_descriptor)",
            )),
        }
    }
}

/// The records of a fused match (the CLI's default on image files): the margin test (or
/// `fuse_test`) chooses, from nn answers on sampled query pairs, whether the whole-frame
/// arrays or the region arrays locate the queries; K comes from the whole-frame arrays.
struct Fused {
    places: Vec<Vec<Vec<f64>>>,
    queries: Vec<Vec<f64>>,
    region_settings: RegionSettings,
    test: FuseTest,
}

impl Fused {
    /// The chosen evidence and the records of `chosen` (its `sequence` already set).
    fn records(
        &self,
        chosen: &PlaceSettings,
        region_evidence: Evidence,
        whole: (&[Vec<Vec<f64>>], &[Vec<f64>]),
    ) -> Result<(Choice, Vec<LoopRecord>), Box<dyn std::error::Error + Send + Sync>> {
        let nn = PlaceSettings {
            method: Method::Nn,
            sequence: 1,
            evidence: Evidence::Abs,
            tau: MATCH_TAU_NN,
            ..chosen.clone()
        };
        let pair = |settings: &PlaceSettings, evidence| -> Result<_, PlaceError> {
            let regions = PlaceSettings {
                evidence,
                ..settings.clone()
            };
            Ok((
                PlaceMatcher::new(settings.clone(), whole.0)?,
                PlaceMatcher::with_regions(regions, &self.places, self.region_settings)?,
            ))
        };
        let queries = (whole.1, self.queries.as_slice());
        let (w, r) = pair(&nn, Evidence::Abs)?;
        let choice = choose_between(self.test, (&w, &r), queries)?;
        let whole_settings = PlaceSettings {
            evidence: Evidence::Abs,
            ..chosen.clone()
        };
        let (w, r) = pair(&whole_settings, region_evidence)?;
        let records = selected_records(choice.chosen, (&w, &r), queries, &|| {})?;
        Ok((choice, records))
    }
}

/// Place recognition (`l1place match`) of `query` against `reference`.
///
/// match(reference, query, *, method="l1"|"nn", lam, lambda_rule, sequence="auto"|K,
/// max_slope, tau, margin_radius, evidence="abs"|"positive", regions="DXxDY",
/// descriptor="hog:WxH", region_atoms="regions"|"aligned"|"shifts", region_candidates=10,
/// region_reference, region_query, region_descriptor="hog:160x88", fuse_test="margin"|"route")
/// -> dict
///
/// `reference` is (places, dim), one descriptor per reference frame, or blocks of atoms: a
/// (places, atoms, dim) array or a list of (atoms, dim) arrays (`describe(..., atoms=...)`); `query` is
/// (queries, dim), in playing order. Keywords left out take the CLI's `match` defaults:
/// `sequence="auto"` sums K queries when their nearest places step forward along the
/// reference (a route), else K = 1: K = 40 on a line centred on each query over the slopes
/// 1/1.1, 1, 1.1 (`max_slope=1.1`), or, for one atom per place with neither regions nor
/// fusion (as the CLI's whole-frame detector on descriptor files), K = 20 on a trailing line at
/// the unit slope; `tau` is 0.45 for l1 and 0.25 for nn. Returns a dict:
/// `hypothesis` (best place per query), `candidates` (up to 10 places, best first), `score`,
/// `accepted`, `innovation_share` (lists, one per query), `sequence` (the K used) and, under
/// `sequence="auto"`, `route` (`route`, `p_value`, `pace`); a pace beyond `max_slope` + 2/K
/// raises a UserWarning naming the `max_slope` that follows it.
/// `regions="7x1"` with `descriptor="hog:160x88"` (the spec both sets were described with)
/// matches by region windows as `match --regions` (one descriptor per place).
/// `region_reference` and `region_query` (the same frames described with `region_descriptor`)
/// give the CLI's default on image files (`match --fuse auto`): the margin test (or
/// `fuse_test`) chooses, from nn answers on 100 sampled query pairs, whether the whole-frame
/// arrays or the region windows (`regions`, default 7x1) locate the queries, and the dict adds
/// `fusion` (`chosen`, each evidence's statistic, `pairs`). The GIL is released while solving.
#[pyfunction(name = "match")]
#[pyo3(signature = (reference, query, **settings))]
pub fn match_places<'py>(
    py: Python<'py>,
    reference: &Bound<'py, PyAny>,
    query: &Bound<'py, PyAny>,
    settings: Option<&Bound<'py, PyDict>>,
) -> PyResult<Bound<'py, PyDict>> {
    let mut chosen = PlaceSettings::default();
    let (mut sequence, mut tau, mut max_slope) = (None, None, None);
    let mut region = RegionChoice::default();
    let mut fuse = FuseChoice::default();
    let mut evidence = None;
    apply_kwargs(settings, "match", KEYWORDS, |name, value| {
        match name {
            "method" => chosen.method = value.choice(name)?,
            "lam" => chosen.lambda = value.f64(name)?,
            "lambda_rule" => chosen.lambda_rule = value.choice(name)?,
            "sequence" => {
                sequence = match value.text(name) {
                    Ok(text) if text.eq_ignore_ascii_case("auto") => None,
                    Ok(text) => {
                        return Err(PyValueError::new_err(format!(
                            "sequence: {text:?} is neither a count K nor \"auto\""
                        )))
                    }
                    Err(_) => Some(value.usize(name)?),
                }
            }
            "max_slope" => max_slope = Some(value.f64(name)?),
            "tau" => tau = Some(value.f64(name)?),
            "margin_radius" => chosen.margin_radius = value.usize(name)?,
            "evidence" => evidence = Some(value.choice(name)?),
            "regions" => region.window = Some(value.text(name)?),
            "descriptor" => region.descriptor = Some(value.text(name)?),
            "region_atoms" => region.atoms = value.choice(name)?,
            "region_candidates" => region.candidates = value.usize(name)?,
            "region_reference" => fuse.reference = Some(value.object().unbind()),
            "region_query" => fuse.query = Some(value.object().unbind()),
            "region_descriptor" => fuse.descriptor = Some(value.text(name)?),
            "fuse_test" => fuse.test = Some(value.choice(name)?),
            _ => return Ok(false),
        }
        Ok(true)
    })?;
    chosen.tau = tau.unwrap_or(match chosen.method {
        Method::L1 => MATCH_TAU,
        Method::Nn => MATCH_TAU_NN,
    });
    let fused = match fuse.arrays()? {
        Some(arrays) => Some(fused_inputs(py, arrays, &fuse, &region, evidence)?),
        None => None,
    };
    chosen.evidence = evidence.unwrap_or(chosen.evidence);
    let regions = match fused {
        Some(_) => None,
        None => region.settings()?,
    };
    let places = places(reference)?;
    // One atom per place alone answers as the CLI's whole-frame detector (its trailing line).
    if fused.is_none() && regions.is_none() && places.iter().all(|block| block.len() == 1) {
        let whole = PlaceSettings::whole_frame();
        (chosen.line, chosen.max_slope) = (whole.line, whole.max_slope);
    }
    chosen.max_slope = max_slope.unwrap_or(chosen.max_slope);
    let array = arrays::float64(query, "query", 2)?;
    let queries = arrays::owned_rows(arrays::matrix(&array, "query")?);
    let answers = py.detach(|| -> Result<_, Box<dyn std::error::Error + Send + Sync>> {
        let route = match (sequence, regions) {
            (Some(_), _) => None,
            (None, Some(r)) => Some(auto_sequence_regions(
                &places,
                &queries,
                chosen.max_slope,
                r,
            )?),
            (None, None) => Some(auto_sequence(
                &places,
                &queries,
                chosen.max_slope,
                chosen.route_sequence(),
            )?),
        };
        chosen.sequence = route.map_or(sequence.unwrap_or(1), |(k, _)| k);
        let route = route.map(|(_, test)| test);
        if let Some((fused, region_evidence)) = &fused {
            let (choice, records) =
                fused.records(&chosen, *region_evidence, (&places, &queries))?;
            return Ok((records, chosen.sequence, route, Some(choice)));
        }
        let matcher = match regions {
            Some(r) => PlaceMatcher::with_regions(chosen.clone(), &places, r)?,
            None => PlaceMatcher::new(chosen.clone(), &places)?,
        };
        Ok((
            matcher.locate_all(&queries, &|| {})?,
            chosen.sequence,
            route,
            None,
        ))
    });
    let (records, k, route, choice) =
        answers.map_err(|e| crate::errors::to_py(e.as_ref(), None))?;
    let out = answer(py, &records, k)?;
    if let Some(test) = route {
        out.set_item(
            "route",
            route_info(py, &test, chosen.max_slope, chosen.sequence)?,
        )?;
    }
    if let Some(choice) = choice {
        let fusion = PyDict::new(py);
        fusion.set_item("chosen", choice_name_of(choice.chosen))?;
        fusion.set_item("whole", choice.whole)?;
        fusion.set_item("regions", choice.regions)?;
        fusion.set_item("pairs", choice.pairs)?;
        out.set_item("fusion", fusion)?;
    }
    Ok(out)
}

/// `"whole"` or `"regions"`, as `summary.json` names them.
fn choice_name_of(chosen: Evidences) -> &'static str {
    match chosen {
        Evidences::Whole => "whole",
        Evidences::Regions => "regions",
    }
}

/// The fused match's region side: the region arrays, their settings (the window `regions`,
/// default 7x1, over `region_descriptor`, default hog:160x88) and the test; the region
/// evidence is `evidence` when given, else positive (as the CLI's).
fn fused_inputs(
    py: Python<'_>,
    (reference, query): (&Py<PyAny>, &Py<PyAny>),
    fuse: &FuseChoice,
    region: &RegionChoice,
    evidence: Option<Evidence>,
) -> PyResult<(Fused, Evidence)> {
    if region.descriptor.is_some() {
        return Err(PyValueError::new_err(
            "descriptor: with region_reference, name the region arrays' spec as region_descriptor",
        ));
    }
    let side = RegionChoice {
        window: Some(region.window.clone().unwrap_or(FUSE_WINDOW.into())),
        descriptor: Some(
            fuse.descriptor
                .clone()
                .unwrap_or(FUSE_REGION_DESCRIPTOR.into()),
        ),
        ..*region
    };
    let Some(region_settings) = side.settings()? else {
        return Err(PyValueError::new_err(
            "regions: the fused window is missing",
        ));
    };
    let array = arrays::float64(query.bind(py), "region_query", 2)?;
    let fused = Fused {
        places: places(reference.bind(py))?,
        queries: arrays::owned_rows(arrays::matrix(&array, "region_query")?),
        region_settings,
        test: fuse.test.unwrap_or(FuseTest::Margin),
    };
    Ok((fused, evidence.unwrap_or(Evidence::Positive)))
}

/// `sequence="auto"`'s route test as a dict (`route`, `p_value`, `pace`), with a `UserWarning`
/// naming the `max_slope` that follows a pace the searched slopes cannot (as the CLI's line).
fn route_info<'py>(
    py: Python<'py>,
    test: &RouteTest,
    max_slope: f64,
    k: usize,
) -> PyResult<Bound<'py, PyDict>> {
    let info = PyDict::new(py);
    info.set_item("route", test.route)?;
    info.set_item("p_value", test.p_value)?;
    info.set_item("pace", test.pace)?;
    if let Some((pace, slope)) = route::pace_slope(test, max_slope, k) {
        let message = format!(
            "match: the queries move {pace:.2} reference frames each, beyond the searched \
             slopes (up to {max_slope}); max_slope={slope:.2} follows it (at the unit slope 7 of 8 \
             such routes tried were answered at precision 0.06-0.57: \
             docs/decisions/24-match-slope-pace.md)"
        );
        let category = py.get_type::<pyo3::exceptions::PyUserWarning>();
        PyErr::warn(py, &category, &std::ffi::CString::new(message)?, 1)?;
    }
    Ok(info)
}

/// The dict `match` returns: per-query lists and the K used.
fn answer<'py>(py: Python<'py>, records: &[LoopRecord], k: usize) -> PyResult<Bound<'py, PyDict>> {
    let out = PyDict::new(py);
    out.set_item(
        "hypothesis",
        records.iter().map(|r| r.hypothesis).collect::<Vec<_>>(),
    )?;
    out.set_item(
        "candidates",
        records
            .iter()
            .map(|r| r.candidates.clone())
            .collect::<Vec<_>>(),
    )?;
    out.set_item("score", records.iter().map(|r| r.score).collect::<Vec<_>>())?;
    out.set_item(
        "accepted",
        records.iter().map(|r| r.accepted).collect::<Vec<_>>(),
    )?;
    out.set_item(
        "innovation_share",
        records
            .iter()
            .map(|r| r.innovation_share)
            .collect::<Vec<_>>(),
    )?;
    out.set_item("sequence", k)?;
    Ok(out)
}
