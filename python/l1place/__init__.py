"""Sparse l1 data association for robotics.

One lasso engine, ``min lam*||alpha||_1 + 1/2 ||[A I] alpha - b||^2``, answers three
questions a mapping system asks of every new observation:

* loop closure: ``LoopDetector(dim).add(descriptor)``, with maps shared with the CLI;
* place categorization: ``Categorizer(train, labels).predict(descriptors)``;
* place recognition: ``match(reference, query)``, as ``l1place match``;
* keyframe discovery: ``keyframes(descriptors)``.

``solve`` runs the engine on its own and ``describe`` computes the CLI's image descriptors.
Arrays are float64 (C or Fortran order, used without a copy); other real dtypes are
converted, anything else raises ValueError. Library errors raise ValueError or OSError with
the command line's one-line message.
"""

from ._l1place import (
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
    "solve",
    "synthetic_route",
]
