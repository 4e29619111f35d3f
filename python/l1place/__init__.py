"""Sparse l1 data association for robotics.

One lasso engine, ``min lam*||alpha||_1 + 1/2 ||[A I] alpha - b||^2``, answers three
questions a mapping system asks of every new observation:

* loop closure: ``LoopDetector(dim).add(descriptor)``, with maps shared with the CLI;
* place categorization: ``Categorizer(train, labels).predict(descriptors)``;
* place recognition: ``match(reference, query)`` on descriptors, ``match_images(reference,
  query)`` on image folders, as ``l1place match``;
* keyframe discovery: ``keyframes(descriptors)``.

``solve`` runs the engine on its own and ``describe`` computes the CLI's image descriptors.
Arrays are float64 (C or Fortran order, used without a copy); other real dtypes are
converted, anything else raises ValueError. Library errors raise ValueError or OSError with
the command line's one-line message.
"""

from ._l1place import (
    REGION_DESCRIPTOR,
    Categorizer,
    LoopDetector,
    Solution,
    __version__,
    describe,
    keyframes,
    match,
    solve,
    synthetic_route,
)

__all__ = [
    "Categorizer",
    "LoopDetector",
    "Solution",
    "__version__",
    "describe",
    "keyframes",
    "match",
    "match_images",
    "solve",
    "synthetic_route",
]


def match_images(reference, query, *, descriptor="hog:64x48", **settings):
    """Place recognition of image folders / files / .txt lists, as `l1place match` on image
    files at its defaults: both sets described whole (`descriptor`) and as HOG region windows
    (`hog:160x88`), and the query set located by whichever evidence the margin test trusts.
    `settings` are `match`'s keywords; the result adds `fusion` (the choice)."""
    region_descriptor = settings.pop("region_descriptor", REGION_DESCRIPTOR)
    return match(
        describe(reference, descriptor=descriptor),
        describe(query, descriptor=descriptor),
        region_reference=describe(reference, descriptor=region_descriptor),
        region_query=describe(query, descriptor=region_descriptor),
        region_descriptor=region_descriptor,
        **settings,
    )
