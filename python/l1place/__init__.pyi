"""Type stubs of the l1place bindings (the Rust extension l1place._l1place)."""

import os
from typing import Any, Hashable, Literal, Optional, Sequence, TypedDict, Union, overload

import numpy as np
import numpy.typing as npt

from .shards import ShardedMap

__version__: str
#: The region side's descriptor of `match_images` and `match(region_reference=...)`: the CLI's `--region-descriptor` default.
REGION_DESCRIPTOR: str

ArrayLike = npt.ArrayLike
PathLike = Union[str, os.PathLike[str]]

class Solution:
    """The result of one solve: coefficients, innovation and the solver's diagnostics."""

    @property
    def x(self) -> npt.NDArray[np.float64]:
        """Coefficients of the columns of A (length m)."""
    @property
    def e(self) -> npt.NDArray[np.float64]:
        """Coefficients of the identity block (length n; empty without identity)."""
    @property
    def objective(self) -> float:
        """Objective value of the problem solved."""
    @property
    def status(self) -> Literal["solved", "max_iterations", "degenerate", "infeasible", "numerical_error"]:
        """How the solve ended."""
    @property
    def kkt_violation(self) -> float:
        """Worst violation of the lasso optimality conditions (0 when not a lasso)."""
    @property
    def steps(self) -> int:
        """Homotopy breakpoints or interior-point iterations."""
    @property
    def active(self) -> int:
        """Number of non-zero coefficients."""
    @property
    def duality_gap(self) -> Optional[float]:
        """Duality gap where the solver reports one."""
    @property
    def innovation_share(self) -> float:
        """||e||_1 / ||alpha||_1 in [0, 1]."""
    @property
    def seconds(self) -> float:
        """Wall time of the solve in seconds."""
    @property
    def rounds(self) -> int:
        """Working-set rounds (each one certificate pass over the map)."""
    @property
    def passes(self) -> int:
        """Passes that read the whole map."""

def solve(
    a: ArrayLike,
    b: ArrayLike,
    lam: float = 0.05,
    identity: bool = True,
    problem: Literal["lasso", "bp", "bpdn"] = "lasso",
    epsilon: Optional[float] = None,
    normalize: bool = True,
    solver: Literal["auto", "homotopy", "clarabel"] = "auto",
) -> Solution:
    """Solve the lasso (or basis pursuit, or BPDN with `epsilon`) of b over D = [A I].

    A is n x m with one atom per column (normalised unless normalize=False); b has length n.
    Raises ValueError for bad input. The GIL is released during the solve.
    """

@overload
def describe(
    paths: Union[PathLike, Sequence[PathLike]],
    descriptor: str = "hog:64x48",
    exclude: Sequence[PathLike] = (),
    atoms: Literal["one"] = "one",
) -> npt.NDArray[np.float64]:
    """Descriptors of image folders / files / .txt lists / "synthetic", shape (frames, dim).

    The same numbers as `l1place describe`. descriptor: "thumb:WxH[:patchK]",
    "hog:WxH[:shiftS|:shiftAxB][:patchK]" or "gist". Raises OSError for missing files and
    ValueError for undecodable images or specs.
    """

@overload
def describe(
    paths: Union[PathLike, Sequence[PathLike]],
    descriptor: str = "hog:64x48",
    exclude: Sequence[PathLike] = (),
    atoms: str = ...,
) -> list[npt.NDArray[np.float64]]:
    """atoms="crops:CxR@S[:mirror][:whole]": one (atoms, dim) array per image, as
    `match --atoms` (a constant crop is left out)."""

class FusionChoice(TypedDict):
    chosen: Literal["whole", "regions"]
    whole: float
    regions: float
    pairs: int

class RouteInfo(TypedDict):
    route: bool
    p_value: float
    pace: Optional[float]

class Matches(TypedDict, total=False):
    hypothesis: list[int]
    candidates: list[list[int]]
    score: list[float]
    accepted: list[bool]
    innovation_share: list[float]
    sequence: int
    route: RouteInfo
    fusion: FusionChoice

def match(
    reference: Union[ArrayLike, Sequence[ArrayLike]],
    query: ArrayLike,
    *,
    method: Literal["l1", "nn"] = ...,
    lam: float = ...,
    lambda_rule: Literal["absolute", "relative"] = ...,
    sequence: Union[int, Literal["auto"]] = ...,
    max_slope: float = ...,
    tau: float = ...,
    margin_radius: int = ...,
    evidence: Literal["abs", "positive"] = ...,
    regions: str = ...,
    descriptor: str = ...,
    region_atoms: Literal["regions", "aligned", "shifts"] = ...,
    region_candidates: int = ...,
    region_reference: Optional[ArrayLike] = ...,
    region_query: Optional[ArrayLike] = ...,
    region_descriptor: str = ...,
    fuse_test: Literal["margin", "route"] = ...,
) -> Matches:
    """Place recognition as `l1place match`: reference (places, dim), (places, atoms, dim) or a
    list of (atoms, dim) blocks; query (queries, dim) in playing order. `regions="7x1"` with
    `descriptor="hog:160x88"` (the spec both were described with) matches by region windows,
    as `match --regions` (one descriptor per place). `region_reference` / `region_query` (the
    same frames described with `region_descriptor`, default hog:160x88) give the CLI's default
    on image files: the margin test chooses the whole frame or the region windows for the
    query set, and the result adds `fusion`. `sequence="auto"` sums K queries on a route: 40 on
    a line centred on each query over the slopes up to `max_slope=1.1`, or 20 on a trailing line
    at the unit slope for one atom per place with neither regions nor fusion (the CLI's
    whole-frame detector); the result adds `route` (the route test and the pace, reference frames
    per query), and a pace beyond `max_slope` + 2/K raises a UserWarning naming the `max_slope`
    that follows it."""

def match_images(
    reference: Union[PathLike, Sequence[PathLike]],
    query: Union[PathLike, Sequence[PathLike]],
    *,
    descriptor: str = ...,
    **settings: Any,
) -> Matches:
    """Place recognition of image folders / files / lists as `l1place match` on image files:
    the whole frame or HOG region windows (hog:160x88), whichever the margin test trusts;
    `settings` are `match`'s keywords."""

class Scores(TypedDict):
    coefficient: float
    explained: float
    sequence: float
    cosine: float

class LoopRecord(TypedDict):
    frame: int
    id: str
    hypothesis: Optional[int]
    hypothesis_id: Optional[str]
    score: float
    accepted: bool
    threshold: float
    tau_limit: Optional[float]
    tau: float
    recent_past: Optional[int]
    status: str
    innovation_share: float
    candidates: list[int]
    scores: Scores
    dictionary_size: int
    steps: int
    solve_seconds: float

class LoopDetector:
    """Online loop-closure detection over descriptors of length `dim`.

    Keywords (left out: the library's defaults, shown by `settings`): descriptor="file",
    method="l1"|"nn", lam, lambda_rule="relative"|"absolute", tau,
    decision="explained"|"concentrated"|"score"|"margin", window, exclusion="measured"|"fixed"|"adaptive", recent_span, connect,
    max_window, score="coefficient"|"explained"|"sequence", sequence, long_sequence,
    slack="max"|"place"|"place-rank", max_slope, backward, keep_candidates, pattern_threshold, margin_radius, hypotheses="supported"|"all", place_share, consistent (the K frames before point to the same place; on), center (against the map's running mean; off; "whiten" also read), chain_bonus (τ's bonus for a chain of consistent hypotheses; 0.15), chain_span (its length in half-drops; 1.25), camera_step (K, L and W read in the camera's measured step: the lag at which similarity falls below this fraction of a frame's own; 0, off), atoms ("one", or "crops:CxR@S[:mirror][:whole]": each frame enters the map as the block of atoms passed to add(atoms=...); "one"), chance_width (the line's share read above chance, (r − w/m)/(1 − w/m) on a map of m frames; 5; 0 off), tau_floor (the lowest τ the run's own null may lower τ to: each frame's τ is clamp(median τ limit of the earlier frames that passed every test not reading τ + null_offset, tau_floor, tau) after 50 limits; 1, off, τ fixed; 0.45 follows the run), null_offset (0.15). Each record carries `tau`, the τ it was compared with. `lam` is relative to lam0 = max|D^T b| of each frame
    unless lambda_rule="absolute".

    `map`: an empty `l1place.shards.ShardedMap` built with normalize=False; the detector's
    columns then live on its Dask workers (each new one on the smallest shard), with the
    records of the one-process detector. `center` and `save` are refused there (ValueError).
    """

    def __init__(
        self,
        dim: int,
        map: Optional[ShardedMap] = None,
        *,
        descriptor: str = ...,
        method: Literal["l1", "nn"] = ...,
        lam: float = ...,
        lambda_rule: Literal["relative", "absolute"] = ...,
        tau: float = ...,
        decision: Literal["concentrated", "explained", "score", "margin"] = ...,
        window: int = ...,
        exclusion: Literal["measured", "fixed", "adaptive"] = ...,
        connect: float = ...,
        max_window: int = ...,
        recent_span: float = ...,
        score: Literal["coefficient", "explained", "sequence"] = ...,
        sequence: int = ...,
        long_sequence: int = ...,
        slack: Literal["max", "place", "place-rank"] = ...,
        max_slope: float = ...,
        backward: bool = ...,
        keep_candidates: int = ...,
        pattern_threshold: float = ...,
        margin_radius: int = ...,
        hypotheses: Literal["supported", "all"] = ...,
        place_share: float = ...,
        consistent: bool = ...,
        center: bool = ...,
        chain_bonus: float = ...,
        chain_span: float = ...,
        camera_step: float = ...,
        atoms: str = ...,
        chance_width: float = ...,
        tau_floor: float = ...,
        null_offset: float = ...,
    ) -> None: ...
    def add(
        self,
        descriptor: ArrayLike,
        id: Optional[Any] = None,
        allow_duplicates: bool = False,
        atoms: Optional[ArrayLike] = None,
    ) -> LoopRecord:
        """Process the next frame's descriptor (with its block of atoms, one row each, when the
        setting atoms is not "one") and return its record."""
    def save(self, path: PathLike) -> None:
        """Save the map in the CLI's --map format, atomically."""
    @classmethod
    def load(
        cls,
        path: PathLike,
        *,
        descriptor: str = ...,
        method: Literal["l1", "nn"] = ...,
        lam: float = ...,
        lambda_rule: Literal["relative", "absolute"] = ...,
        tau: float = ...,
        decision: Literal["concentrated", "explained", "score", "margin"] = ...,
        window: int = ...,
        exclusion: Literal["measured", "fixed", "adaptive"] = ...,
        connect: float = ...,
        max_window: int = ...,
        recent_span: float = ...,
        score: Literal["coefficient", "explained", "sequence"] = ...,
        sequence: int = ...,
        long_sequence: int = ...,
        slack: Literal["max", "place", "place-rank"] = ...,
        max_slope: float = ...,
        backward: bool = ...,
        keep_candidates: int = ...,
        pattern_threshold: float = ...,
        margin_radius: int = ...,
        hypotheses: Literal["supported", "all"] = ...,
        place_share: float = ...,
        consistent: bool = ...,
        center: bool = ...,
        chain_bonus: float = ...,
        chain_span: float = ...,
        camera_step: float = ...,
        atoms: str = ...,
        chance_width: float = ...,
        tau_floor: float = ...,
        null_offset: float = ...,
    ) -> "LoopDetector":
        """Continue from a map written by save() or by the CLI's --map."""
    @property
    def frames(self) -> int:
        """Frames processed so far."""
    @property
    def dim(self) -> int:
        """Descriptor length."""
    @property
    def descriptor(self) -> str:
        """The descriptor name stored in saved maps."""
    @property
    def settings(self) -> dict[str, Any]:
        """The settings in use."""
    def __len__(self) -> int: ...

class Categorizer:
    """Place categorization by sparse representation over labelled training descriptors.

    Keywords (left out: the library's defaults, shown by `settings`): method="l1"|"nn",
    rule="sum"|"residual", lam, abstain, center, pca (None or the number of principal
    components the descriptors are projected on), descriptor (the spec the rows were described
    with: as in the CLI, the code then works in the χ² kernel's coordinates over its CENTRIST
    parts), kernel="chi2"|"linear".
    """

    def __init__(
        self,
        train: ArrayLike,
        labels: Sequence[Hashable],
        *,
        method: Literal["l1", "nn"] = ...,
        rule: Literal["sum", "residual"] = ...,
        lam: float = ...,
        abstain: bool = ...,
        center: bool = ...,
        pca: Optional[int] = ...,
        descriptor: Optional[str] = ...,
        kernel: Literal["chi2", "linear"] = ...,
    ) -> None: ...
    def predict(self, descriptors: ArrayLike) -> list[Optional[Hashable]]:
        """One label per row, or None for no decision."""
    @property
    def classes(self) -> list[Hashable]:
        """The class labels in order of first appearance."""
    @property
    def dim(self) -> int:
        """Descriptor length."""
    @property
    def settings(self) -> dict[str, Any]:
        """The settings in use."""

def keyframes(
    descriptors: ArrayLike,
    *,
    selector: Literal["content-stride", "l1"] = ...,
    content_stride: int = ...,
    lam: float = ...,
    tau: float = ...,
    rule: Literal["concentration", "innovation"] = ...,
    lambda_rule: Literal["per-coordinate", "relative", "absolute"] = ...,
) -> list[int]:
    """Sorted indices of the frames kept as keyframes, as `l1place keyframes` keeps them: by
    default the content stride (a frame every content_stride=6 frames that moved, one per
    still run); with selector="l1" (or any of lam, tau, rule, lambda_rule) the l1 selector
    (the rule's share above tau). A setting of the selector not used is a ValueError."""

class Route(TypedDict):
    poses: npt.NDArray[np.float64]
    odometry: npt.NDArray[np.float64]
    dead_reckoning: npt.NDArray[np.float64]

def synthetic_route(
    translation: float = 0.05, rotation: float = 0.02, seed: int = 7
) -> Route:
    """The route of describe("synthetic")'s frames: true poses (frames, 3) as (x, y, theta),
    noisy odometry (frames - 1, 3) from frame i to i + 1 in frame i's coordinates, and the
    dead-reckoning trajectory (frames, 3) the odometry composes to."""
