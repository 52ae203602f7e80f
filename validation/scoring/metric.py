"""The one metric constructor of metrics.json and envelope_metrics.json (docs/validation.md)."""

from __future__ import annotations

import math


def metric(value, unit: str, definition: str, kind: str = "value") -> dict:
    """{"value", "unit", "definition", "kind"}: ``value`` as a float, None where it is missing or
    not finite (a missing metric, never NaN); ``kind`` is "error", "value", "count" or "cost"."""
    v = None if value is None or (isinstance(value, float) and not math.isfinite(value)) else float(value)
    return {"value": v, "unit": unit, "definition": definition, "kind": kind}
