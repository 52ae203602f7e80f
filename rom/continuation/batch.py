"""Batches of independent period-map evaluations (the one interface to parallel periods).

A period map (newton_krylov.MapValue maps x -> value, newton_picard's maps (x, lam) -> value)
may offer ``map_many(items)``: the values of the independent evaluations ``fmap(*item)`` for
each argument tuple in ``items``, in order. The engine asks for them through
:func:`evaluate_many` wherever it needs several evaluations that do not depend on one another
(the columns of a finite-difference monodromy, the p products of a Newton-Picard subspace step,
the two halves of a central difference); a map without ``map_many`` is evaluated one item after
another. A map that runs them on an executor must return the same values as the serial calls
(fem.parallel: the FEM's process pool; the values agree bit for bit).
"""

from __future__ import annotations

from typing import Any, Callable, Sequence

__all__ = ["evaluate_many"]


def evaluate_many(fmap: Callable[..., Any], items: Sequence[tuple]) -> list:
    """[fmap(*item) for item in items], through ``fmap.map_many(items)`` when the map has it."""
    items = [tuple(it) for it in items]
    many = getattr(fmap, "map_many", None)
    if many is None or len(items) < 2:
        return [fmap(*it) for it in items]
    out = list(many(items))
    if len(out) != len(items):
        raise RuntimeError(f"map_many returned {len(out)} values for {len(items)} items")
    return out
