"""The envelope's ROM FRC, continued until its peak and folds are captured (docs/validation.md,
"Envelope", "Scored").

The FRC is first the ±3 % window swept upward (rom.frc.FrcOptions' default). It is captured
when it has two folds, or no fold and its largest amplitude inside the window. Otherwise the
window is widened, on the side where the largest stable amplitude sits at the window's end, to
the detunings of :data:`SPANS` (at most ±36 %), and swept from both ends (upward from the
lower end, downward from the upper end: a softened response can have a second stable branch
that a sweep from one end does not reach). The largest stable amplitude of the sweeps then
classifies the peak (:func:`classify`): ``fold`` (at a fold), ``vertex`` (a smooth maximum),
``stability-loss`` (the stable branch ends at a period doubling, Neimark-Sacker or branch
point before any fold or maximum) or ``gap-limit`` (it grows until the orbit reaches the gap
limit): the response has no resonance peak, a physical result, the peak errors are undefined; or ``out-of-range`` (still at the window's end at ±36 %: the
peak errors are missing, the point says so).
"""

from __future__ import annotations

import numpy as np

from gyroval.rom.frc import FrcOptions, default_range_hz, frequency_response

#: detunings |f / f_lin - 1| of the window's ends tried on a side, in order (f_lin: the drive
#: axis's linear resonance at V_DC; the first is rom.frc's default window)
SPANS = (0.03, 0.12, 0.36)
#: collocation intervals per period of the envelope's FRCs (rom.frc.FrcOptions' default is 40):
#: at 20 the folds, probes and peak classes of the ROM points agree with 40's to < 1e-9 relative
#: (docs/validation.md, "Envelope"), at two thirds of the cost
NTST = 20
#: two folds closer than this (relative frequency) are one fold seen by both sweeps
SAME_FOLD_RTOL = 1e-7


def all_folds(curves) -> list[dict]:
    out: list[dict] = []
    for c in curves:
        for sp in c.folds():
            if all(abs(sp["freq_hz"] - o["freq_hz"]) > SAME_FOLD_RTOL * o["freq_hz"] for o in out):
                out.append(sp)
    return sorted(out, key=lambda sp: sp["freq_hz"])


def classify(curves, window_hz: tuple[float, float]) -> dict:
    """Where the largest stable amplitude of ``curves`` (FrcCurves over ``window_hz``) lies:
    {"at": fold | vertex | stability-loss | gap-limit | edge, "curve": index, "index": point index,
    "side": -1 / +1 at an edge, "reason": text}."""
    best = None
    for ci, c in enumerate(curves):
        q = c.array("q_max") - c.array("q_min")
        for k, pt in enumerate(c.points):
            if pt.stable and (best is None or q[k] > best[0]):
                best = (float(q[k]), ci, k)
    folds = all_folds(curves)
    fold_q = max((sp["q_max"] - sp["q_min"] for sp in folds), default=-np.inf)
    if best is None:
        return {"at": "stability-loss", "curve": None, "index": None, "side": 0,
                "reason": "no stable orbit on the FRC"}
    qmax, ci, k = best
    if folds and fold_q >= qmax * (1 - 1e-6):
        return {"at": "fold", "curve": None, "index": None, "side": 0, "reason": None}
    c = curves[ci]
    f = c.array("freq_hz")
    if k == len(c.points) - 1 and c.stop_reason.startswith("pull-in"):
        return {"at": "gap-limit", "curve": ci, "index": k, "side": 0,
                "reason": f"the stable response grows until the gap limit ({c.stop_reason}): no resonance peak"}
    span = window_hz[1] - window_hz[0]
    for side, end in ((-1, window_hz[0]), (1, window_hz[1])):
        if abs(f[k] - end) <= 1e-9 * span:
            return {"at": "edge", "curve": ci, "index": k, "side": side,
                    "reason": f"the largest stable amplitude (q_pp {qmax:.4g} g) is at the window's "
                              f"{'lower' if side < 0 else 'upper'} end {end:.6f} Hz"}
    q = c.array("q_max") - c.array("q_min")
    if 0 < k < len(q) - 1 and c.points[k - 1].stable and c.points[k + 1].stable and q[k - 1] <= q[k] >= q[k + 1]:
        return {"at": "vertex", "curve": ci, "index": k, "side": 0, "reason": None}
    # the bifurcation where the stable branch ends: the non-fold special point next to its last stable point
    near = [sp for sp in c.special_points if sp["type"] not in ("fold", "endpoint")]
    step = max(abs(f[min(k + 1, len(f) - 1)] - f[k]), abs(f[k] - f[max(k - 1, 0)]))
    sp = min(near, key=lambda sp: abs(sp["freq_hz"] - f[k]), default=None)
    what = (f"a {sp['type']} at {sp['freq_hz']:.6f} Hz" if sp is not None and abs(sp["freq_hz"] - f[k]) <= 2 * step
            else "a stability change")
    return {"at": "stability-loss", "curve": ci, "index": k, "side": 0,
            "reason": f"the stable branch ends at {f[k]:.6f} Hz (q_pp {qmax:.4g} g) in {what} "
                      f"before any fold or maximum: no resonance peak"}


def _first_window_captured(curve) -> bool:
    """Today's ±3 % FRC is captured: two folds, or none and its largest amplitude inside."""
    folds = curve.folds()
    if len(folds) >= 2:
        return True
    if folds:
        return False
    q = curve.array("q_max") - curve.array("q_min")
    i = int(np.argmax(q))
    return 0 < i < len(q) - 1


def spans_up_to(max_span: float) -> tuple[float, ...]:
    """:data:`SPANS` below ``max_span``, then ``max_span`` (the widest window's detuning)."""
    return tuple(x for x in SPANS if x < max_span) + (float(max_span),)


def captured_frc(rom, v_ac_v: float, extend: bool = True, max_span: float = SPANS[-1]) -> dict:
    """The FRC of ``rom`` at ``v_ac_v`` continued until captured (module docstring). Returns
    {"curves": [FrcCurve, ...], "window_hz": (lo, hi), "spans": (below, above), "peak": classify's
    dict (at "out-of-range" when the widest window still ends at the peak; without ``extend`` the
    first window's classification as today's), "folds": [...], "first_window_folds": the number of
    folds of the first (±3 %) sweep (the fold map's start FRC, rom.frc.fold_map),
    "stop_reason": the first curve's or a pull-in's}; a curve without points or ending in pull-in is
    returned alone (the caller's dynamic-pull-in)."""
    first = frequency_response(rom, v_ac_v, FrcOptions(span=SPANS[0], ntst=NTST))
    window = default_range_hz(rom, SPANS[0])
    out = {"curves": [first], "window_hz": window, "spans": (SPANS[0], SPANS[0]), "stop_reason": first.stop_reason,
           "first_window_folds": len(first.folds())}
    if not first.points or first.stop_reason.startswith("pull-in"):
        return {**out, "peak": None, "folds": []}
    if _first_window_captured(first) or not extend:
        at = "fold" if first.folds() else "vertex"
        return {**out, "peak": {"at": at, "curve": 0, "index": None, "side": 0, "reason": None},
                "folds": all_folds([first])}
    peak = classify([first], window)
    if max_span <= SPANS[0]:   # no widening allowed
        if peak["at"] == "edge":
            peak = {**peak, "at": "out-of-range", "reason": f"{peak['reason']} (the window is limited to "
                                                           f"{SPANS[0]:.0%})"}
        return {**out, "peak": peak, "folds": all_folds([first])}
    if peak["at"] == "edge":
        side = peak["side"]
    else:   # one fold inside: widen where the curve ends higher (below for a softened response)
        q = first.array("q_max") - first.array("q_min")
        side = -1 if q[0] >= q[-1] else 1
    f_lin = 0.5 * (window[0] + window[1])
    spans = spans_up_to(max_span)
    lo_i = hi_i = 0
    curves = [first]
    while True:
        if side < 0 and lo_i + 1 < len(spans):
            lo_i += 1
        elif side > 0 and hi_i + 1 < len(spans):
            hi_i += 1
        elif len(curves) > 1:
            break   # that side is at its widest already: out of range
        window = (f_lin * (1 - spans[lo_i]), f_lin * (1 + spans[hi_i]))
        curves = [frequency_response(rom, v_ac_v, FrcOptions(freq_min_hz=window[0], freq_max_hz=window[1], sweep=s,
                                                             ntst=NTST))
                  for s in ("up", "down")]
        # a sweep whose start fails is dropped; one that ends at the gap limit ends its branch there
        if not all(c.points for c in curves):
            curves = [c for c in curves if c.points]
            if not curves:
                return {**out, "curves": [first], "window_hz": window, "peak": None, "folds": [],
                        "stop_reason": "no orbit reachable at either end of the widened window"}
        peak = classify(curves, window)
        if peak["at"] != "edge":
            break
        side = peak["side"]
    if peak["at"] == "edge":
        peak = {**peak, "at": "out-of-range",
                "reason": f"{peak['reason']} after widening to {spans[lo_i]:.0%} below / {spans[hi_i]:.0%} above"}
    return {**out, "curves": curves, "window_hz": window, "spans": (spans[lo_i], spans[hi_i]), "peak": peak,
            "folds": all_folds(curves), "stop_reason": "; ".join(c.stop_reason for c in curves)}
