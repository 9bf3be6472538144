"""The yield point of a plate push and the model's own yield strain (paper sec. 3.2.2).

The paper calibrates the skin zone's strain threshold with a quasi-static plate
push: "Reading the reaction force against the plate reveals the time at which
the surface yields and then post-processing the grain displacement data at that
frame gives the local strain corresponding to the yield". It does not say how
the yield is read off the curve. dfem's rule, *the end of the elastic rise*:

1. the force is smoothed by a centred moving average over ``smooth`` metres of
   travel (contact forces on a rigid plate come in bursts);
2. the first peak is the first local maximum of the smoothed force that
   reaches ``min_peak`` (N; the plate push passes the weight of the grain
   column under the plate: the first time the plate bears on the bed itself
   rather than on loose top grains, and the bed gives way) or, without it,
   ``peak_fraction`` of the curve's maximum; on a curve that rises and then
   flattens, the start of the plateau;
3. the elastic rise is the run of samples leading to that peak from the last
   one below ``rise_low`` of the peak force; the elastic tangent is the
   least-squares line F = k1 (d - d0) through its samples between ``rise_low``
   and ``rise_high`` of the peak force (the toe, where the plate meets the
   loose top grains one by one, lies below it and is left out);
4. the yield point is the first sample, from the top of that fit window on,
   where the smoothed force falls more than ``departure`` (a fraction) below
   the elastic tangent: F < (1 - departure) k1 (d - d0); linear interpolation
   between samples gives d_y.

On a line rising from d0 with slope k1 to a plateau at d_k, the rule gives
d_y = d0 + (d_k - d0) / (1 - departure); on a rise ending in a sudden load drop
at d_k, d_y = d_k (within the smoothing). A curve that only rises, or that
never comes back below its tangent, has no yield point (``found`` False and why).

The model's yield strain is then the von Mises distortion (Almansi strain from
grain-centroid displacements, :mod:`dfem.analysis.strain`) between the frame
before the push and the yield frame ("post-processing the grain displacement
data at that frame"), summarised over the grains *under the plate*: centroids
within the plate's width and no deeper than half its width below the original
surface (the zone a footing loads most; Boussinesq's vertical stress under a
strip falls to about half by a depth of one width). The summary is the median
over those grains (robust to the few grains the plate's corners shear);
quartiles are reported with it. It includes the toe, the loose top grains the
plate pushes aside before it bears on the bed: that is how the surface yields
under a plate, and the steadier of the two measures over push rates on the
small bed (docs/yield-and-skin.md); the strain over the elastic rise alone is
reported beside it by :mod:`dfem.plate`.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np
from scipy import ndimage

from . import defaults
from .geometry import as_vertices, free_surface_profile, grain_centroids
from .strain import grain_strain


class YieldPoint(NamedTuple):
    """Yield point of a force-travel curve (module doc). SI units.

    found : bool. reason : str, why not (empty if found).
    displacement : m, d_y (NaN if not found). force : N, smoothed force at d_y.
    index : int, first sample at or past d_y (-1 if not found).
    rise_start : m, where the elastic rise starts (d0 of the tangent; NaN if none).
    elastic_slope : N/m, k1. peak_displacement : m and peak_force : N, the first peak.
    smoothed : (n,) N, the smoothed force.
    """

    found: bool
    reason: str
    displacement: float
    force: float
    index: int
    rise_start: float
    elastic_slope: float
    peak_displacement: float
    peak_force: float
    smoothed: np.ndarray


def yield_point(displacement, force, min_peak=None, smooth=defaults.YIELD_SMOOTHING,
                peak_fraction=defaults.YIELD_PEAK_FRACTION, rise_low=defaults.YIELD_RISE_LOW,
                rise_high=defaults.YIELD_RISE_HIGH, departure=defaults.YIELD_DEPARTURE, min_rise_samples=3):
    """Yield point of a plate push: the end of the elastic rise (module doc).

    displacement : (n,) float64, m, plate travel, strictly increasing, evenly spaced.
    force : (n,) float64, N, reaction of the bed on the plate (positive pushing back).
    min_peak : N, the force the first peak must reach (default ``peak_fraction`` x the maximum).
    smooth : m of travel of the moving average (0: none).
    peak_fraction, rise_low, rise_high, departure : fractions in (0, 1), rise_low < rise_high.
    min_rise_samples : int >= 2, samples the elastic tangent needs; a peak reached in fewer
        (a collision spike, e.g. the plate meeting the first grain) is passed over.
    Returns YieldPoint.
    """
    d = np.asarray(displacement, dtype=float)
    f = np.asarray(force, dtype=float)
    if d.ndim != 1 or d.shape != f.shape:
        raise ValueError(f"displacement and force must be 1-D arrays of one length, got {d.shape} and {f.shape}")
    if d.size < 3:
        raise ValueError(f"need at least 3 samples, got {d.size}")
    if not (np.isfinite(d).all() and np.isfinite(f).all()):
        raise ValueError("displacement and force must be finite (no NaN or inf)")
    step = np.diff(d)
    if not (step > 0).all():
        raise ValueError("displacement must be strictly increasing (m)")
    for name, v in (("peak_fraction", peak_fraction), ("rise_low", rise_low), ("rise_high", rise_high),
                    ("departure", departure)):
        if not 0.0 < v < 1.0:
            raise ValueError(f"{name} = {v}: must be in (0, 1)")
    if not rise_low < rise_high:
        raise ValueError(f"rise_low = {rise_low} must be below rise_high = {rise_high}")
    if int(min_rise_samples) < 2:
        raise ValueError(f"min_rise_samples = {min_rise_samples}: must be at least 2")
    if not smooth >= 0.0:
        raise ValueError(f"smooth = {smooth}: must be >= 0 (m)")
    n_avg = max(1, int(round(smooth / float(np.median(step)))))
    s = ndimage.uniform_filter1d(f, n_avg, mode="nearest") if n_avg > 1 else f.copy()
    nan = float("nan")

    def none(reason, d0=nan, k1=nan, dp=nan, fp=nan):
        return YieldPoint(False, reason, nan, nan, -1, d0, k1, dp, fp, s)

    top = float(s.max())
    if not top > 0.0:
        return none("the plate never felt the bed (no positive force)")
    is_max = np.r_[s[:-1] >= s[1:], True] & np.r_[True, s[1:] >= s[:-1]]
    if min_peak is not None and not (np.isfinite(min_peak) and min_peak > 0):
        raise ValueError(f"min_peak = {min_peak}: must be a finite force > 0 (N)")
    level = peak_fraction * top if min_peak is None else float(min_peak)
    cand = np.flatnonzero(is_max & (s >= level))
    if cand.size == 0:
        return none(f"the force never reaches {level:.3g} N (max {top:.3g} N)")
    last = "no peak"
    for p in cand:  # the first peak with a resolved elastic rise (a collision spike has none)
        p = int(p)
        fp, dp = float(s[p]), float(d[p])
        below = np.flatnonzero(s[: p + 1] < rise_low * fp)
        if below.size == 0:
            last = "the force starts above the rise's lower bound: no elastic rise recorded"
            continue
        a = int(below[-1])
        seg = np.arange(a + 1, p + 1)
        win = seg[(s[seg] >= rise_low * fp) & (s[seg] <= rise_high * fp)]
        if win.size < min_rise_samples:
            last = f"only {win.size} samples on the elastic rise to the peak at {dp:.4g} m (need {min_rise_samples})"
            continue
        k1, c = np.polyfit(d[win], s[win], 1)
        if not k1 > 0.0:
            last = f"no elastic rise to the peak at {dp:.4g} m: slope {k1:.3g} N/m"
            continue
        d0 = -c / k1
        gap = s - (1.0 - departure) * k1 * (d - d0)
        after = np.flatnonzero((np.arange(d.size) > win[-1]) & (gap < 0.0))
        if after.size == 0:
            last = f"the force never falls {departure:.0%} below its elastic tangent"
            continue
        break
    else:
        return none(f"no peak above {level:.3g} N with a resolved elastic rise ({last})")
    i = int(after[0])
    w = gap[i - 1] / (gap[i - 1] - gap[i])  # gap[i-1] >= 0 > gap[i]
    dy = float(d[i - 1] + w * (d[i] - d[i - 1]))
    fy = float(s[i - 1] + w * (s[i] - s[i - 1]))
    return YieldPoint(True, "", dy, fy, i, float(d0), float(k1), dp, fp, s)


class YieldStrain(NamedTuple):
    """Distortion of the grains under the plate at one frame (module doc).

    median, q25, q75, q90 : dimensionless. n_grains : int, grains counted.
    mask : (n_grains,) bool, the grains counted.
    """

    median: float
    q25: float
    q75: float
    q90: float
    n_grains: int
    mask: np.ndarray


def grains_under_plate(vertices_ref, plate_x, plate_width, depth=None):
    """Grains whose reference centroid lies under the plate, (n_grains,) bool.

    vertices_ref : (n_grains, 3, 2) float64, m, the bed before the push.
    plate_x : m, plate centre. plate_width : m.
    depth : m below the free surface counted (default half the plate width).
    """
    v = as_vertices(vertices_ref)
    if not plate_width > 0:
        raise ValueError(f"plate_width = {plate_width}: must be > 0 (m)")
    depth = 0.5 * plate_width if depth is None else float(depth)
    c = grain_centroids(v)
    half = 0.5 * plate_width
    profile = free_surface_profile(v, plate_x - half, plate_x + half)
    top = float(profile.y.max())
    return (np.abs(c[:, 0] - plate_x) <= half) & (c[:, 1] >= top - depth)


def yield_strain(vertices_ref, vertices_yield, plate_x, plate_width, depth=None):
    """The model's yield strain: von Mises distortion of the grains under the plate
    between the frame before the push and the yield frame (module doc).

    vertices_ref, vertices_yield : (n_grains, 3, 2) float64, m.
    plate_x, plate_width, depth : m (see :func:`grains_under_plate`).
    Returns YieldStrain.
    """
    mask = grains_under_plate(vertices_ref, plate_x, plate_width, depth)
    eps = grain_strain(vertices_ref, vertices_yield).distortion
    vals = eps[mask & np.isfinite(eps)]
    if vals.size == 0:
        raise ValueError(f"no grain with a strain fit under the plate at x = {plate_x} m, width {plate_width} m")
    q25, q50, q75, q90 = np.percentile(vals, [25, 50, 75, 90])
    return YieldStrain(float(q50), float(q25), float(q75), float(q90), int(vals.size), mask)
