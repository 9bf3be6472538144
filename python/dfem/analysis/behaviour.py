"""Behaviour maps with their uncertainty: class probabilities per (angle, speed) cell.

One run per cell is not a measurement: the paper's two beds, AA and BB, give
visibly different maps (its Fig. 4). dfem runs replicates per cell (aim
offsets along the surface, several beds) and reports, per cell, how often each
class occurred, and per angle the speed of the full-stop / ricochet boundary
with its spread.

Input rows are plain dicts, one per run, with at least ``angle_deg`` (degrees
below the horizontal), ``speed_m_s``, ``class`` (a label of
:data:`dfem.analysis.classify.CLASSES`) and ``status`` (``"ok"`` or
``"failed"``); optional ``bed``, ``replicate`` and ``crater_depth_m``. A failed
run, or an ``unresolved`` one (``class`` "unresolved" or None), is counted
apart and never as a class: probabilities are over the resolved runs of the
cell.

The boundary. At each angle, P(ricochet)(v) is estimated per speed (the
fraction of the cell's resolved runs whose class is in ``ricochet_classes``,
by default ``ricochet`` alone) and made non-decreasing in speed by a weighted
isotonic fit (pool-adjacent-violators, weights = runs per cell): at a fixed
angle a faster shot is not less likely to ricochet, and the fit keeps one
crossing where the raw estimates may wiggle. The boundary speed is where the
fit crosses 0.5, linear between the two speeds around the crossing;
``p25_m_s`` and ``p75_m_s`` are the 0.25 and 0.75 crossings (the width of the
transition). Its spread is a bootstrap over the replicates: the runs of each
cell are resampled with replacement ``n_boot`` times (seeded), the boundary
found again each time, and ``low_m_s`` / ``high_m_s`` are the 16th and 84th
percentiles of those boundary speeds (one standard deviation for a normal
spread); ``boot_found`` is the fraction of resamples that crossed 0.5 inside
the speed range at all. No crossing inside the sampled speeds gives NaN and
says which side (``"below"``: ricochet already at the slowest speed;
``"above"``: never reached).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from .classify import CLASSES, RICOCHET, UNRESOLVED

__all__ = ["Cell", "Boundary", "BehaviourMap", "behaviour_statistics", "cell_statistics", "ricochet_boundary"]

STATUSES = ("ok", "failed")


@dataclass(frozen=True)
class Cell:
    """Statistics of one (angle, speed) cell.

    angle_deg : degrees. speed_m_s : m/s. n : resolved runs (the denominator of
    the probabilities). n_runs : all rows of the cell. n_unresolved, n_failed :
    runs that are no class. counts : class -> resolved runs. probability : class
    -> counts / n (every label of CLASSES but unresolved; 0 when absent, NaN
    when n = 0). majority : the most frequent class (ties: the earlier in
    CLASSES), None when n = 0. agreement : majority count / n (NaN when n = 0).
    beds : the distinct ``bed`` values. crater_depth_mean_m, crater_depth_std_m :
    over the resolved runs that give one (NaN otherwise).
    """

    angle_deg: float
    speed_m_s: float
    n: int
    n_runs: int
    n_unresolved: int
    n_failed: int
    counts: dict = field(default_factory=dict)
    probability: dict = field(default_factory=dict)
    majority: str | None = None
    agreement: float = math.nan
    beds: tuple = ()
    crater_depth_mean_m: float = math.nan
    crater_depth_std_m: float = math.nan


@dataclass(frozen=True)
class Boundary:
    """The full-stop / ricochet boundary at one angle.

    angle_deg : degrees. speed_m_s : m/s where the isotonic P(ricochet) crosses
    0.5 (NaN if it does not inside the sampled speeds; ``side`` then says
    "below" or "above"). p25_m_s, p75_m_s : its 0.25 and 0.75 crossings (NaN
    likewise). low_m_s, high_m_s : 16th and 84th percentiles of the bootstrap
    boundary speeds. boot_found : fraction of bootstrap resamples with a
    crossing. speeds : (k,) m/s, the cells' speeds; p_ricochet : (k,) raw
    estimates; p_fit : (k,) the isotonic fit; n : (k,) resolved runs per cell.
    """

    angle_deg: float
    speed_m_s: float
    p25_m_s: float
    p75_m_s: float
    low_m_s: float
    high_m_s: float
    boot_found: float
    side: str
    speeds: np.ndarray
    p_ricochet: np.ndarray
    p_fit: np.ndarray
    n: np.ndarray


@dataclass(frozen=True)
class BehaviourMap:
    """Cells (sorted by angle, then speed), boundaries (one per angle), and the classes counted as ricochet."""

    cells: tuple
    boundaries: tuple
    ricochet_classes: tuple


def _check_rows(rows):
    out = []
    labels = set(CLASSES)
    for i, row in enumerate(rows):
        for key in ("angle_deg", "speed_m_s", "status"):
            if key not in row:
                raise ValueError(f"rows[{i}]: missing {key!r} (a row needs angle_deg, speed_m_s, class and status)")
        status = row["status"]
        if status not in STATUSES:
            raise ValueError(f"rows[{i}]: status = {status!r}: must be 'ok' or 'failed'")
        cls = row.get("class")
        if status == "ok" and cls is not None and cls not in labels:
            raise ValueError(f"rows[{i}]: class = {cls!r}: must be one of {', '.join(CLASSES)} (or None: unresolved)")
        a, v = row["angle_deg"], row["speed_m_s"]
        if not all(isinstance(x, (int, float, np.floating, np.integer)) and math.isfinite(x) for x in (a, v)):
            raise ValueError(f"rows[{i}]: angle_deg = {a!r}, speed_m_s = {v!r}: must be finite numbers")
        out.append(row)
    return out


def _key(row):
    return (round(float(row["angle_deg"]), 9), round(float(row["speed_m_s"]), 9))


def _resolved(row):
    return row["status"] == "ok" and row.get("class") not in (None, UNRESOLVED)


def cell_statistics(rows):
    """Per (angle, speed) cell: class counts and probabilities, majority and agreement (see :class:`Cell`).

    rows : iterable of dicts (keys in the module doc). Returns a list of Cell sorted by angle, then speed.
    Raises ValueError naming the first malformed row.
    """
    rows = _check_rows(rows)
    groups: dict = {}
    for row in rows:
        groups.setdefault(_key(row), []).append(row)
    cells = []
    classes = [c for c in CLASSES if c != UNRESOLVED]
    for (a, v), rs in sorted(groups.items()):
        ok = [r for r in rs if _resolved(r)]
        counts = {c: sum(1 for r in ok if r["class"] == c) for c in classes}
        counts = {c: k for c, k in counts.items() if k}
        n = len(ok)
        prob = {c: (counts.get(c, 0) / n if n else math.nan) for c in classes}
        majority = max(counts, key=lambda c: (counts[c], -classes.index(c))) if counts else None
        depths = [float(r["crater_depth_m"]) for r in ok if r.get("crater_depth_m") is not None
                  and math.isfinite(float(r["crater_depth_m"]))]
        cells.append(Cell(
            angle_deg=a, speed_m_s=v, n=n, n_runs=len(rs),
            n_unresolved=sum(1 for r in rs if r["status"] == "ok" and r.get("class") in (None, UNRESOLVED)),
            n_failed=sum(1 for r in rs if r["status"] == "failed"),
            counts=counts, probability=prob, majority=majority,
            agreement=counts[majority] / n if majority else math.nan,
            beds=tuple(sorted({str(r["bed"]) for r in rs if r.get("bed") is not None})),
            crater_depth_mean_m=float(np.mean(depths)) if depths else math.nan,
            crater_depth_std_m=float(np.std(depths, ddof=1)) if len(depths) > 1 else math.nan,
        ))
    return cells


def _isotonic(p, w):
    """Weighted non-decreasing least-squares fit of p (pool-adjacent-violators)."""
    blocks = []  # [value, weight, count]
    for pi, wi in zip(p, w):
        blocks.append([pi, wi, 1])
        while len(blocks) > 1 and blocks[-2][0] > blocks[-1][0]:
            v2, w2, c2 = blocks.pop()
            v1, w1, c1 = blocks.pop()
            wt = w1 + w2
            blocks.append([(v1 * w1 + v2 * w2) / wt if wt > 0 else 0.5 * (v1 + v2), wt, c1 + c2])
    return np.concatenate([[v] * c for v, _, c in blocks]) if blocks else np.zeros(0)


def _crossing(speeds, fit, level):
    """First speed where the non-decreasing `fit` reaches `level` (linear between cells), and the side."""
    if fit.size == 0:
        return math.nan, "above"
    if fit[0] >= level:
        return (float(speeds[0]) if fit[0] == level else math.nan), ("at" if fit[0] == level else "below")
    above = np.flatnonzero(fit >= level)
    if above.size == 0:
        return math.nan, "above"
    j = int(above[0])
    s0, s1, f0, f1 = speeds[j - 1], speeds[j], fit[j - 1], fit[j]
    return float(s0 + (level - f0) * (s1 - s0) / (f1 - f0)), "inside"


def ricochet_boundary(cells_rows, angle, ricochet_classes=(RICOCHET,), n_boot=1000, seed=0):
    """The full-stop / ricochet boundary at `angle` (degrees) from the rows of that angle (see the module doc).

    cells_rows : dict speed (m/s) -> list of class labels of the resolved runs of that cell.
    Returns Boundary.
    """
    speeds = np.array(sorted(cells_rows), dtype=float)
    labels = [np.asarray([c in ricochet_classes for c in cells_rows[s]], dtype=float) for s in sorted(cells_rows)]
    n = np.array([len(x) for x in labels])
    keep = n > 0
    speeds, labels, n = speeds[keep], [x for x, k in zip(labels, keep) if k], n[keep]
    p = np.array([x.mean() for x in labels]) if labels else np.zeros(0)
    fit = _isotonic(p, n)
    v50, side = _crossing(speeds, fit, 0.5)
    v25, _ = _crossing(speeds, fit, 0.25)
    v75, _ = _crossing(speeds, fit, 0.75)
    rng = np.random.default_rng(seed)
    boot = []
    for _ in range(int(n_boot) if labels else 0):
        pb = np.array([rng.choice(x, size=x.size, replace=True).mean() for x in labels])
        vb, sb = _crossing(speeds, _isotonic(pb, n), 0.5)
        if sb in ("inside", "at"):
            boot.append(vb)
    lo, hi = (np.percentile(boot, [16, 84]) if boot else (math.nan, math.nan))
    return Boundary(angle_deg=float(angle), speed_m_s=v50, p25_m_s=v25, p75_m_s=v75, low_m_s=float(lo), high_m_s=float(hi),
                    boot_found=len(boot) / n_boot if n_boot and labels else 0.0,
                    side="inside" if side == "at" else side, speeds=speeds, p_ricochet=p, p_fit=fit, n=n)


def behaviour_statistics(rows, ricochet_classes=(RICOCHET,), n_boot=1000, seed=0):
    """Cells and per-angle full-stop / ricochet boundaries of a set of runs (see the module doc).

    rows : iterable of dicts. ricochet_classes : labels counted as ricochet in P(ricochet).
    n_boot : bootstrap resamples for the boundary's spread (0: none). seed : of the bootstrap.
    Returns BehaviourMap.
    """
    rows = _check_rows(list(rows))
    bad = [c for c in ricochet_classes if c not in CLASSES or c == UNRESOLVED]
    if bad or not ricochet_classes:
        raise ValueError(f"ricochet_classes = {tuple(ricochet_classes)!r}: must be one or more of "
                         f"{', '.join(c for c in CLASSES if c != UNRESOLVED)}")
    cells = cell_statistics(rows)
    by_angle: dict = {}
    for row in rows:
        if _resolved(row):
            a, v = _key(row)
            by_angle.setdefault(a, {}).setdefault(v, []).append(row["class"])
    boundaries = tuple(ricochet_boundary(by_angle[a], a, tuple(ricochet_classes), n_boot, seed) for a in sorted(by_angle))
    return BehaviourMap(cells=tuple(cells), boundaries=boundaries, ricochet_classes=tuple(ricochet_classes))
