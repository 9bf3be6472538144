"""The skin zone: bed strained beyond the quasi-static flow strain, connected to the surface.

Paper sec. 3.2.2. How dfem measures it (a raster, labelled with scipy.ndimage):

1. the free surface of the current frame is the upper envelope of the grains,
   binned in x at ``pitch`` (:func:`dfem.analysis.geometry.free_surface_profile`);
   the bins are the raster's columns; this is the upper skin-zone line and
   includes ejecta resting on the bed, as in the paper;
2. raster pixels (square, side ``pitch``) between the floor and the surface take
   the distortion of the nearest grain centroid (grains with an
   ill-conditioned strain fit are skipped);
3. the skin mask is the pixels above ``threshold`` that belong to an
   8-connected component touching the surface (a component containing the top
   bed pixel of some column);
4. the lower line in each column is the bottom edge of the lowest skin pixel
   (the surface itself where the column has none), and the skin depth is
   surface - lower;
5. depth(x) is smoothed with a moving average of ``window`` metres;
6. the mean skin depth is the mean raw depth over the columns where the depth
   is positive (the skin's horizontal extent); the mean over every column of
   the bed is reported too;
7. validity: a skin zone that fills the bed is not a skin zone. It is
   *saturated* when more than ``saturated_fraction`` of the analysed grains
   (inside the bin, with a strain fit) are above the threshold, or when its
   lower line comes within ``floor_margin`` of the floor in some column (the
   zone is then bounded by the bin, not by the bed's response). A saturated
   zone has ``valid`` False and a ``reason``; its depths describe the bin, not
   a result (the report gives no depth for it).
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np
from scipy import ndimage
from scipy.spatial import cKDTree

from . import defaults
from .geometry import as_vertices, free_surface_profile, grain_centroids, grain_size, inside_bin
from .strain import von_mises_distortion


class SkinZone(NamedTuple):
    """Skin zone of one frame. Lengths in metres.

    x : (n_cols,) column centres; surface : (n_cols,) upper line; lower :
    (n_cols,) lower line; depth : (n_cols,) surface - lower; depth_smoothed :
    (n_cols,) moving average of depth; mean_depth : float, mean depth where
    depth > 0 (NaN if the zone is empty); mean_depth_all : float, mean over all
    columns; max_depth : float; width : float, horizontal extent (columns with
    depth > 0 times pitch); area : float, m^2, skin pixels times pitch^2;
    grid_y : (n_rows,) row centres; distortion_grid : (n_rows, n_cols), NaN
    above the surface; mask : (n_rows, n_cols) bool skin pixels;
    threshold, pitch, window : floats used.
    strained_fraction : float, fraction of the analysed grains above the threshold;
    n_grains : int, grains analysed; touches_floor : bool, the lower line comes
    within the floor margin somewhere; saturated : bool; valid : bool (not
    saturated and not empty); reason : str, why not valid ("" if valid).
    """

    x: np.ndarray
    surface: np.ndarray
    lower: np.ndarray
    depth: np.ndarray
    depth_smoothed: np.ndarray
    mean_depth: float
    mean_depth_all: float
    max_depth: float
    width: float
    area: float
    grid_y: np.ndarray
    distortion_grid: np.ndarray
    mask: np.ndarray
    threshold: float
    pitch: float
    window: float
    strained_fraction: float = float("nan")
    n_grains: int = 0
    touches_floor: bool = False
    saturated: bool = False
    valid: bool = True
    reason: str = ""


def moving_average(values, size):
    """Centred moving average of ``values`` (n,) over ``size`` samples (edges repeat the end value)."""
    size = max(1, int(size))
    return ndimage.uniform_filter1d(np.asarray(values, dtype=float), size, mode="nearest")


def skin_zone(vertices, distortion, bin_bounds, threshold=defaults.SKIN_STRAIN_THRESHOLD,
              pitch=None, window=None, saturated_fraction=defaults.SKIN_SATURATED_FRACTION, floor_margin=None):
    """Skin zone, skin depth versus x and mean skin depth of one frame (module doc).

    vertices : (n_grains, 3, 2) float64, metres, the frame whose strain is given
        (normally the final frame).
    distortion : (n_grains,) float64, von Mises distortion of each grain (NaN = no fit).
    bin_bounds : (x_min, x_max, y_floor), metres.
    threshold : float, distortion threshold (paper: 3e-4).
    pitch : float, metres, raster pitch (default ``SKIN_GRID_FACTOR`` x grain size).
    window : float, metres, moving-average width (default ``SKIN_SMOOTHING_FACTOR`` x grain size).
    saturated_fraction : float in (0, 1], strained fraction of the grains above which the zone is saturated.
    floor_margin : float, metres, a lower line this close to the floor saturates the zone
        (default ``SKIN_FLOOR_MARGIN`` x grain size).
    Returns SkinZone.
    """
    if not (np.isfinite(threshold) and threshold > 0):
        raise ValueError(f"threshold = {threshold}: must be a finite distortion > 0")
    if not 0.0 < saturated_fraction <= 1.0:
        raise ValueError(f"saturated_fraction = {saturated_fraction}: must be in (0, 1]")
    v = as_vertices(vertices)
    eps = np.asarray(distortion, dtype=float)
    size = grain_size(v)
    pitch = defaults.SKIN_GRID_FACTOR * size if pitch is None else float(pitch)
    window = defaults.SKIN_SMOOTHING_FACTOR * size if window is None else float(window)
    floor_margin = defaults.SKIN_FLOOR_MARGIN * size if floor_margin is None else float(floor_margin)
    x_min, x_max, y_floor = map(float, bin_bounds)
    c = grain_centroids(v)
    inside = inside_bin(c, bin_bounds)
    profile = free_surface_profile(v[inside], x_min, x_max, dx=pitch)
    x = profile.x
    dx = x[1] - x[0] if x.size > 1 else pitch
    n_rows = max(1, int(np.ceil((profile.y.max() - y_floor) / dx)))
    grid_y = y_floor + (np.arange(n_rows) + 0.5) * dx
    bed = grid_y[:, None] <= profile.y[None, :]

    good = inside & np.isfinite(eps)
    grid = np.full(bed.shape, np.nan)
    if good.any():
        tree = cKDTree(c[good])
        gx, gy = np.meshgrid(x, grid_y)
        _, nearest = tree.query(np.column_stack([gx[bed], gy[bed]]))
        grid[bed] = eps[good][nearest]

    strained = bed & (grid > threshold)
    labels, _ = ndimage.label(strained, structure=np.ones((3, 3), dtype=bool))
    n_bed = bed.sum(axis=0)
    cols = np.nonzero(n_bed > 0)[0]
    top_labels = labels[n_bed[cols] - 1, cols]
    surface_labels = np.unique(top_labels[top_labels > 0])
    mask = np.isin(labels, surface_labels) & strained

    has = mask.any(axis=0)
    lowest = np.argmax(mask, axis=0)  # first True from the floor up
    lower = np.where(has, grid_y[lowest] - 0.5 * dx, profile.y)
    depth = profile.y - lower
    smooth = moving_average(depth, round(window / dx))
    positive = depth > 0
    n_good = int(good.sum())
    fraction = float((eps[good] > threshold).mean()) if n_good else float("nan")
    touches = bool((has & (lower <= y_floor + floor_margin)).any())
    reasons = []
    if n_good and fraction > saturated_fraction:
        reasons.append(f"{fraction:.1%} of the {n_good} grains are above the threshold {threshold:.3g} "
                       f"(saturated above {saturated_fraction:.0%})")
    if touches:
        reasons.append(f"the zone reaches the floor (lower line within {floor_margin * 1e3:.3g} mm of it)")
    saturated = bool(reasons)
    if not saturated and not positive.any():
        reasons.append("no grain connected to the surface is above the threshold")
    return SkinZone(
        x=x,
        surface=profile.y,
        lower=lower,
        depth=depth,
        depth_smoothed=smooth,
        mean_depth=float(depth[positive].mean()) if positive.any() else float("nan"),
        mean_depth_all=float(depth.mean()),
        max_depth=float(depth.max()),
        width=float(positive.sum() * dx),
        area=float(mask.sum() * dx * dx),
        grid_y=grid_y,
        distortion_grid=np.where(bed, grid, np.nan),
        mask=mask,
        threshold=float(threshold),
        pitch=float(dx),
        window=float(window),
        strained_fraction=fraction,
        n_grains=n_good,
        touches_floor=touches,
        saturated=saturated,
        valid=not reasons,
        reason="; ".join(reasons),
    )


class BedSettlement(NamedTuple):
    """How the bed settled as a whole between two frames, away from the impact.

    strain : vertical compaction strain, dimensionless (positive: the bed got shorter):
        the least-squares slope, through the floor (which does not move), of the
        downward displacement of the far grains against their height above the floor
        (medians over ten height bands, so ejecta and stray grains do not weigh);
    surface_drop : m, median downward displacement of the far grains within two grain
        sizes of the far surface (measured, not from the slope);
    distortion : von Mises distortion of that uniform vertical strain alone ((2/3) |strain|):
        what the strain measure reads everywhere in a bed that only compacted;
    median_distortion : median measured distortion of the far grains;
    n_grains : far grains used; clearance : m, their least horizontal distance from the
        impact point.
    """

    strain: float
    surface_drop: float
    distortion: float
    median_distortion: float
    n_grains: int
    clearance: float


def bed_settlement(vertices_ref, vertices_cur, distortion, bin_bounds, impact_x, clearance, min_grains=50):
    """The bed's settlement as a whole, read from the grains farther than `clearance` (m)
    horizontally from `impact_x` (m) that moved less than a grain size sideways (the
    crater's ejecta and mound are left out). A skin zone can only be a zone where the
    measure reads more than the bed's own compaction.

    vertices_ref, vertices_cur : (n_grains, 3, 2) float64, m. distortion : (n_grains,) as
    measured between them (NaN = no fit). bin_bounds : (x_min, x_max, y_floor), m.
    Returns BedSettlement, or None when fewer than `min_grains` far grains are left.
    """
    v0, v1 = as_vertices(vertices_ref), as_vertices(vertices_cur)
    if not (np.isfinite(impact_x) and np.isfinite(clearance) and clearance >= 0):
        raise ValueError(f"impact_x = {impact_x}, clearance = {clearance}: must be finite (m), clearance >= 0")
    y_floor = float(bin_bounds[2])
    c0, c1 = grain_centroids(v0), grain_centroids(v1)
    u = c1 - c0
    size = grain_size(v0)
    far = (np.abs(c0[:, 0] - impact_x) > clearance) & inside_bin(c0, bin_bounds) & (np.abs(u[:, 0]) < size)
    n = int(far.sum())
    if n < min_grains:
        return None
    h = c0[far, 1] - y_floor
    down = -u[far, 1]
    top = float(h.max())
    band = np.minimum((10 * h / top).astype(int), 9)
    bands = [band == k for k in range(10) if (band == k).any()]
    hs = np.array([np.median(h[b]) for b in bands])
    ds = np.array([np.median(down[b]) for b in bands])
    ns = np.array([b.sum() for b in bands])
    strain = float((ns * hs * ds).sum() / (ns * hs * hs).sum())
    near_top = h >= top - 2 * size
    uniform = np.zeros((2, 2))
    uniform[1, 1] = -strain
    eps = np.asarray(distortion, dtype=float)[far]
    return BedSettlement(strain=strain, surface_drop=float(np.median(down[near_top])),
                         distortion=float(von_mises_distortion(uniform)),
                         median_distortion=float(np.nanmedian(eps)) if np.isfinite(eps).any() else float("nan"),
                         n_grains=n, clearance=float(clearance))
