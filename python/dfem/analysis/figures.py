"""Figures of the analysis, one function per figure, each returning a matplotlib Figure.

Figures are built with :class:`matplotlib.figure.Figure` directly, never through
pyplot, so nothing is registered globally and no GUI backend is needed; save
them with ``fig.savefig(path)``. Lengths on axes are in metres, colour limits
and thresholds are parameters whose defaults are the paper's (see
:mod:`dfem.analysis.defaults`).
"""

from __future__ import annotations

import math

import numpy as np
from matplotlib.collections import LineCollection, PolyCollection
from matplotlib.colors import ListedColormap, LogNorm, Normalize
from matplotlib.figure import Figure

from . import defaults
from .classify import (
    FULL_STOP,
    FULL_STOP_ROLL_OUT,
    NO_CONTACT,
    RICOCHET,
    ROLL_OUT,
    ROLL_OUT_RICOCHET,
    UNRESOLVED,
    froude_number,
)
from .geometry import as_vertices, grain_centroids, inside_bin
from .stress import force_network, normalised_von_mises

#: Marker style of each impact class: the paper's Fig. 3 (red squares ricochet,
#: blue diamonds roll-out, black circles full stop, red diamonds ro/ric, blue
#: squares fs/ro); dfem's extra labels in grey.
CLASS_MARKERS = {
    RICOCHET: dict(marker="s", color="red", label="ricochet (ric)"),
    ROLL_OUT: dict(marker="D", color="blue", label="roll-out (ro)"),
    FULL_STOP: dict(marker="o", color="black", label="full stop (fs)"),
    ROLL_OUT_RICOCHET: dict(marker="D", color="red", label="ro/ric"),
    FULL_STOP_ROLL_OUT: dict(marker="s", color="blue", label="fs/ro"),
    UNRESOLVED: dict(marker="x", color="grey", label="unresolved"),
    NO_CONTACT: dict(marker="+", color="grey", label="no contact"),
}

#: Colours and markers of successive series (angles, beds): the paper's red then blue.
SERIES_STYLES = (("red", "s"), ("blue", "o"), ("green", "^"), ("purple", "v"), ("orange", "D"), ("brown", "P"))

_GREY = (0.8, 0.8, 0.8, 1.0)


def _new_axes(ax=None, figsize=(8.0, 4.5)):
    if ax is not None:
        return ax.figure, ax
    fig = Figure(figsize=figsize, layout="constrained")
    return fig, fig.subplots()


def _bed_axes(ax, vertices, bounds=None):
    """Equal axes around the grains; with `bounds` (x_min, x_max, y_floor, m) around the bin,
    the grains whose centroid has left it (ejecta over a wall) counted in a note."""
    v = as_vertices(vertices)
    ax.set_aspect("equal")
    if bounds is None:
        ax.set_xlim(v[:, :, 0].min(), v[:, :, 0].max())
        ax.set_ylim(v[:, :, 1].min(), v[:, :, 1].max())
    else:
        x_min, x_max, y_floor = map(float, bounds)
        inside = inside_bin(grain_centroids(v), bounds)
        ax.set_xlim(x_min, x_max)
        ax.set_ylim(y_floor, v[inside, :, 1].max() if inside.any() else v[:, :, 1].max())
        if not inside.all():
            ax.text(0.99, 0.99, f"{int((~inside).sum())} grains outside the bin not shown", transform=ax.transAxes,
                    ha="right", va="top", fontsize=8)
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")


def _grain_collection(vertices, values, mask, cmap, norm):
    """PolyCollection of the grains in ``mask`` coloured by ``values``, plus grey ones for the rest."""
    v = as_vertices(vertices)
    mask = np.asarray(mask, dtype=bool)
    coloured = PolyCollection(v[mask], array=np.asarray(values)[mask], cmap=cmap, norm=norm, linewidths=0)
    grey = PolyCollection(v[~mask], facecolors=[_GREY], linewidths=0)
    return coloured, grey


def packing_map(vertices, phi, valid=None, ax=None, vmin=0.5, vmax=1.0, cmap="viridis", title=None, bounds=None):
    """Map of the local packing fraction of every grain (paper Fig. 5a).

    vertices : (n_grains, 3, 2) float64, metres. phi : (n_grains,) float64.
    valid : (n_grains,) bool, grains to colour (others grey; default finite phi).
    bounds : (x_min, x_max, y_floor), m: draw the bin only (default: every grain).
    Returns Figure (two PolyCollections and a colour bar).
    """
    phi = np.asarray(phi, dtype=float)
    valid = np.isfinite(phi) if valid is None else np.asarray(valid, dtype=bool) & np.isfinite(phi)
    fig, ax = _new_axes(ax)
    coloured, grey = _grain_collection(vertices, phi, valid, cmap, Normalize(vmin, vmax))
    ax.add_collection(grey)
    ax.add_collection(coloured)
    fig.colorbar(coloured, ax=ax, label=r"local packing fraction $\phi$")
    _bed_axes(ax, vertices, bounds)
    ax.set_title(title or "Set Voronoi local packing fraction")
    return fig


def packing_histogram(phi_pre, phi_post=None, pre_valid=None, post_valid=None, bins=40,
                      value_range=(0.4, 1.0), ax=None, labels=("pre-impact", "post-impact")):
    """Histogram of local packing fractions, pre (black) and post (red) overlaid (paper Fig. 5b).

    phi_pre, phi_post : (n_grains,) float64 (post optional). *_valid : bool masks.
    Returns Figure (one bar container per frame; legend with mean and std).
    """
    fig, ax = _new_axes(ax, figsize=(6.0, 4.0))
    for phi, valid, colour, label, alpha in (
        (phi_pre, pre_valid, "black", labels[0], 0.8),
        (phi_post, post_valid, "red", labels[1], 0.6),
    ):
        if phi is None:
            continue
        phi = np.asarray(phi, dtype=float)
        m = np.isfinite(phi) if valid is None else np.asarray(valid, dtype=bool) & np.isfinite(phi)
        sel = phi[m]
        ax.hist(sel, bins=bins, range=value_range, color=colour, alpha=alpha,
                label=f"{label}: mean {sel.mean():.3f}, std {sel.std():.3f}" if sel.size else label)
    ax.set_xlabel(r"local packing fraction $\phi$")
    ax.set_ylabel("number of grains")
    ax.legend()
    return fig


def packing_change_map(vertices, delta, valid=None, limit=defaults.PACKING_CHANGE_LIMIT, ax=None, cmap="RdBu_r",
                       title=None, bounds=None):
    """Map of the per-grain change of packing fraction, post - pre (paper Figs. 7, 8).

    vertices : (n_grains, 3, 2) float64, metres (drawn in this frame, normally post-impact).
    delta : (n_grains,) float64. limit : colour limit, +-limit (paper: 0.087).
    bounds : (x_min, x_max, y_floor), m: draw the bin only (default: every grain).
    Returns Figure.
    """
    delta = np.asarray(delta, dtype=float)
    valid = np.isfinite(delta) if valid is None else np.asarray(valid, dtype=bool) & np.isfinite(delta)
    fig, ax = _new_axes(ax)
    coloured, grey = _grain_collection(vertices, delta, valid, cmap, Normalize(-limit, limit))
    ax.add_collection(grey)
    ax.add_collection(coloured)
    fig.colorbar(coloured, ax=ax, label=r"$\Delta\phi$ = $\phi_{post} - \phi_{pre}$", extend="both")
    _bed_axes(ax, vertices, bounds)
    ax.set_title(title or "relative packing change (positive: tighter)")
    return fig


def strain_contour(skin, ax=None, title=None):
    """Two-colour strain map with the two skin-zone lines (paper Figs. 9, 10).

    White: von Mises distortion above the threshold, black: below; red lines:
    the free surface (upper) and the skin zone's lower boundary.
    skin : SkinZone. Returns Figure (one image, two red lines).
    """
    fig, ax = _new_axes(ax)
    dx = skin.pitch
    strained = np.where(np.isnan(skin.distortion_grid), np.nan, (skin.distortion_grid > skin.threshold).astype(float))
    extent = (skin.x[0] - dx / 2, skin.x[-1] + dx / 2, skin.grid_y[0] - dx / 2, skin.grid_y[-1] + dx / 2)
    cmap = ListedColormap(["black", "white"]).with_extremes(bad=_GREY)
    ax.imshow(strained, origin="lower", extent=extent, cmap=cmap, vmin=0, vmax=1, interpolation="nearest",
              aspect="equal")
    ax.plot(skin.x, skin.surface, color="red", lw=1.2, label="free surface")
    if getattr(skin, "valid", True):
        ax.plot(skin.x, skin.lower, color="red", lw=1.2, ls="--", label="skin zone lower boundary")
    else:  # no lower line presented as a result
        _invalid_note(ax, skin.reason)
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    ax.legend(loc="lower right", fontsize="small")
    ax.set_title(title or rf"von Mises distortion > {skin.threshold:.1e} (white)")
    return fig


def _invalid_note(ax, reason):
    """A boxed note across the axes: the quantity drawn is not a result, and why."""
    import textwrap

    ax.text(0.5, 0.5, "no skin depth:\n" + textwrap.fill(str(reason), 60), transform=ax.transAxes, ha="center",
            va="center", fontsize="small", color="darkred", bbox=dict(facecolor="white", edgecolor="darkred", alpha=0.9))


def skin_depth_curves(curves, smooth_window=None, align_left=True, ax=None, title=None, invalid=None):
    """Skin depth versus x for a set of runs (paper Fig. 11).

    curves : sequence of (label, x (k,) metres, depth (k,) metres); depth
        already smoothed, or raw with ``smooth_window`` samples of moving average.
    align_left : shift each curve so that its leftmost point is zero, as the paper does.
    invalid : None, or why the depths are not a result (a saturated skin zone): the
        curves are then drawn grey and dotted under a boxed note saying so.
    Returns Figure (one line per run).
    """
    from .skin import moving_average

    fig, ax = _new_axes(ax, figsize=(7.0, 4.0))
    colours = _sequential_colours(len(curves))
    for (label, x, depth), colour in zip(curves, colours):
        d = np.asarray(depth, dtype=float)
        if smooth_window:
            d = moving_average(d, smooth_window)
        if align_left and d.size:
            d = d - d[0]
        if invalid is None:
            ax.plot(np.asarray(x) * 1e3, d * 1e3, color=colour, label=str(label))
        else:
            ax.plot(np.asarray(x) * 1e3, d * 1e3, color="0.6", ls=":", label=f"{label} (not a result)")
    if invalid is not None:
        _invalid_note(ax, invalid)
    ax.set_xlabel("x (mm)")
    ax.set_ylabel("skin depth (mm)")
    if curves:
        ax.legend(fontsize="small")
    if title:
        ax.set_title(title)
    return fig


def _sequential_colours(n):
    from matplotlib import colormaps

    cmap = colormaps["viridis"]
    return [cmap(t) for t in np.linspace(0.0, 0.9, max(n, 1))][:n]


def depth_versus_speed(series, ax=None, title=None):
    """Mean skin depth (markers) and transient crater depth (dashed) versus speed (paper Fig. 12).

    series : sequence of (label, speed (k,) m/s, mean_skin_depth (k,) m,
        crater_depth (k,) m[, unresolved (k,) bool]), e.g. one per impact angle; the paper
        draws 30 deg in red squares and 60 deg in blue circles. A run flagged unresolved
        (its class undecided at its end: the disk still moved while its zone was read) has
        its MSD drawn hollow, in a line of its own labelled so.
    Returns Figure (per series: one marker line for MSD, one dashed line for TCD, and one
    hollow marker line when a run is unresolved).
    """
    fig, ax = _new_axes(ax, figsize=(8.0, 4.0))
    for item, (colour, marker) in zip(series, SERIES_STYLES * 4):
        label, speed, msd, tcd = item[:4]
        order = np.argsort(speed)
        s = np.asarray(speed, dtype=float)[order]
        d = np.asarray(msd, dtype=float)[order] * 1e3
        open_ = np.asarray(item[4], dtype=bool)[order] if len(item) > 4 else np.zeros(len(s), dtype=bool)
        ax.plot(s[~open_], d[~open_], ls="none", marker=marker, color=colour, label=f"MSD {label}")
        if open_.any():
            ax.plot(s[open_], d[open_], ls="none", marker=marker, color=colour, markerfacecolor="none",
                    label=f"MSD {label}, unresolved (disk still moving)")
        # with dots too: a series of one speed has no line to draw
        ax.plot(s, np.asarray(tcd, dtype=float)[order] * 1e3, ls="--", marker=".", color=colour, label=f"TCD {label}")
    ax.set_xlabel("impact speed (m/s)")
    ax.set_ylabel("depth (mm)")
    ax.legend(fontsize="small", loc="upper left", bbox_to_anchor=(1.01, 1.0))  # beside: never over a point
    if title:
        ax.set_title(title)
    return fig


def _map_axes(ax, radius, gravity, title, legend_size):
    """Labels of a behaviour map: speed and angle, the Froude number v / sqrt(g r) on top
    (radius m, gravity m/s^2), the legend and the title."""
    ax.set_xlabel("impact speed (m/s)")
    ax.set_ylabel("impact angle (deg from horizontal)")
    scale = float(froude_number(1.0, radius, gravity))
    top = ax.secondary_xaxis("top", functions=(lambda v: v * scale, lambda f: f / scale))
    top.set_xlabel(r"Froude number $v/\sqrt{g r}$")
    ax.legend(fontsize=legend_size, loc="best")
    if title:
        ax.set_title(title)


def behaviour_map(angles, speeds, labels, radius=defaults.PROJECTILE_RADIUS, gravity=defaults.GRAVITY, ax=None,
                  title=None):
    """Impact classes on the (speed, angle) plane, with the Froude number on a second axis (paper Fig. 3).

    angles : (k,) degrees from the horizontal. speeds : (k,) m/s. labels : (k,) class labels.
    radius : m, length of the Froude number v / sqrt(g r). gravity : m/s^2.
    Returns Figure (one scatter collection per class present, secondary x axis "Froude").
    """
    angles = np.asarray(angles, dtype=float)
    speeds = np.asarray(speeds, dtype=float)
    labels = np.asarray(labels, dtype=object)
    fig, ax = _new_axes(ax, figsize=(6.5, 4.5))
    for cls, style in CLASS_MARKERS.items():
        sel = labels == cls
        if sel.any():
            ax.scatter(speeds[sel], angles[sel], marker=style["marker"], c=style["color"], label=style["label"],
                       s=36, edgecolors="none" if style["marker"] not in "x+" else None)
    _map_axes(ax, radius, gravity, title, "small")
    return fig


#: Markers of the cells that hold no class: only unresolved runs, or only failed ones.
NO_CLASS_MARKERS = {
    "unresolved": dict(marker="x", color="grey", label="unresolved only"),
    "failed": dict(marker="X", color="darkorange", label="failed only"),
}


def behaviour_map_uncertain(behaviour, radius=defaults.PROJECTILE_RADIUS, gravity=defaults.GRAVITY, ax=None,
                            title=None, annotate=True, min_alpha=0.25):
    """Behaviour map with its uncertainty (paper Fig. 3, with replicates per cell).

    behaviour : :class:`dfem.analysis.behaviour.BehaviourMap`, or result rows (list of
        dicts, see :mod:`dfem.analysis.behaviour`) to compute it from.
    Each cell shows the paper's marker of its majority class with opacity equal to the
    agreement (majority fraction; at least ``min_alpha`` so that it stays visible) and,
    with ``annotate``, the count ``k/n`` when not unanimous and the numbers of unresolved
    (``u``) and failed (``f``) runs. Cells without a resolved run get their own grey /
    orange marker: unresolved and failed runs are never drawn as a class. The black line
    is the full-stop / ricochet boundary (P(ricochet) = 0.5) per angle, the grey band its
    bootstrap spread (16th-84th percentile). radius : m and gravity : m/s^2 of the
    Froude number v / sqrt(g r) on the top axis.
    Returns Figure.
    """
    from .behaviour import BehaviourMap, behaviour_statistics

    bm = behaviour if isinstance(behaviour, BehaviourMap) else behaviour_statistics(behaviour)
    fig, ax = _new_axes(ax, figsize=(7.0, 4.8))
    seen = set()
    for c in bm.cells:
        if c.majority is not None:
            style = CLASS_MARKERS[c.majority]
            label = style["label"] if c.majority not in seen else None
            seen.add(c.majority)
            alpha = max(min_alpha, float(c.agreement))
            ax.scatter([c.speed_m_s], [c.angle_deg], marker=style["marker"], c=style["color"], s=44, alpha=alpha,
                       label=label, edgecolors="none" if style["marker"] not in "x+" else None)
        else:
            kind = "failed" if c.n_failed and not c.n_unresolved else "unresolved"
            style = NO_CLASS_MARKERS[kind]
            ax.scatter([c.speed_m_s], [c.angle_deg], marker=style["marker"], c=style["color"], s=44,
                       label=style["label"] if kind not in seen else None)
            seen.add(kind)
        if annotate:
            notes = []
            if c.majority is not None and c.agreement < 1.0:
                notes.append(f"{c.counts[c.majority]}/{c.n}")
            if c.n_unresolved:
                notes.append(f"{c.n_unresolved}u")
            if c.n_failed:
                notes.append(f"{c.n_failed}f")
            if notes:
                ax.annotate(" ".join(notes), (c.speed_m_s, c.angle_deg), xytext=(0, -11), textcoords="offset points",
                            ha="center", va="top", fontsize=6, color="dimgrey")
    b = [x for x in bm.boundaries if math.isfinite(x.speed_m_s)]
    if b:
        ang = np.array([x.angle_deg for x in b])
        ax.plot([x.speed_m_s for x in b], ang, color="black", lw=1.2,
                label="boundary P(" + "+".join(bm.ricochet_classes) + ") = 0.5")
        lo = np.array([x.low_m_s for x in b])
        hi = np.array([x.high_m_s for x in b])
        ok = np.isfinite(lo) & np.isfinite(hi)
        if ok.any():
            ax.fill_betweenx(ang[ok], lo[ok], hi[ok], color="grey", alpha=0.3, lw=0, label="boundary spread (bootstrap 16-84 %)")
    _map_axes(ax, radius, gravity, title, "x-small")
    return fig


def stress_map(vertices, stress, modulus=defaults.GRAIN_YOUNG_MODULUS, ax=None,
               value_range=defaults.STRESS_MAP_RANGE, log=True, cmap="inferno", title=None):
    """Von Mises stress of every grain element normalised by Young's modulus (paper Appendix II).

    vertices : (n_grains, 3, 2) float64, metres. stress : (n_grains, 4) float64, Pa
        (sxx, syy, sxy, szz); extra rows (non-grain elements) are ignored.
    modulus : Pa. value_range : colour limits of sigma_vM / E. log : logarithmic colours.
    Returns Figure.
    """
    v = as_vertices(vertices)
    s = np.asarray(stress, dtype=float)[: v.shape[0]]
    value = normalised_von_mises(s, modulus)
    norm = LogNorm(*value_range) if log else Normalize(*value_range)
    shown = np.clip(value, value_range[0], None) if log else value
    fig, ax = _new_axes(ax)
    coloured = PolyCollection(v, array=shown, cmap=cmap, norm=norm, linewidths=0)
    ax.add_collection(coloured)
    fig.colorbar(coloured, ax=ax, label=r"$\sigma_{vM} / E$", extend="both")
    _bed_axes(ax, v)
    ax.set_title(title or "normalised von Mises stress")
    return fig


def force_network_map(vertices, contacts, ax=None, max_width=3.0, min_fraction=0.0, title=None):
    """Contact force network: centroid-to-contact segments, line width by normal force.

    vertices : (n_grains, 3, 2) float64, metres. contacts : dict of contact arrays
        (see :mod:`dfem.analysis.stress`). max_width : points, width of the
        strongest contact. min_fraction : hide contacts weaker than this fraction
        of the strongest.
    Returns Figure (grain outlines, one LineCollection).
    """
    v = as_vertices(vertices)
    net = force_network(contacts, grain_centroids(v))
    fmax = float(net.force.max()) if net.force.size else 1.0
    keep = net.force >= min_fraction * fmax
    widths = max_width * net.force[keep] / (fmax if fmax > 0 else 1.0)
    fig, ax = _new_axes(ax)
    ax.add_collection(PolyCollection(v, facecolors="none", edgecolors=[_GREY], linewidths=0.3))
    ax.add_collection(LineCollection(net.segments[keep], linewidths=widths, colors="black"))
    _bed_axes(ax, v)
    ax.set_title(title or f"contact force network (max normal force {fmax:.3g} N)")
    return fig


def kinetic_energy_plot(time, kinetic, ax=None, title=None):
    """Projectile kinetic energy versus time (paper Appendix I, Fig. 15).

    time : (n,) s. kinetic : (n,) J. Returns Figure (one line).
    """
    fig, ax = _new_axes(ax, figsize=(6.0, 4.0))
    ax.plot(np.asarray(time, dtype=float), np.asarray(kinetic, dtype=float), color="black")
    ax.set_xlabel("time (s)")
    ax.set_ylabel("kinetic energy (J)")
    if title:
        ax.set_title(title)
    return fig


def site_packing_versus_angle(series, ax=None, title=None):
    """Pre-impact mean packing of the impact site versus impact angle (paper Fig. 6).

    series : sequence of (label, angles (k,) deg, mean_phi (k,)), e.g. one per bed.
    Returns Figure (one line per series).
    """
    fig, ax = _new_axes(ax, figsize=(6.0, 4.0))
    for (label, angle, phi), (colour, marker) in zip(series, SERIES_STYLES * 4):
        order = np.argsort(angle)
        ax.plot(np.asarray(angle, dtype=float)[order], np.asarray(phi, dtype=float)[order], color=colour,
                marker=marker, label=str(label))
    ax.set_xlabel("impact angle (deg from horizontal)")
    ax.set_ylabel(r"impact-site mean packing fraction $\bar\phi$")
    ax.legend(fontsize="small")
    if title:
        ax.set_title(title)
    return fig


__all__ = [
    "CLASS_MARKERS",
    "packing_map",
    "packing_histogram",
    "packing_change_map",
    "strain_contour",
    "skin_depth_curves",
    "depth_versus_speed",
    "behaviour_map",
    "behaviour_map_uncertain",
    "NO_CLASS_MARKERS",
    "stress_map",
    "force_network_map",
    "kinetic_energy_plot",
    "site_packing_versus_angle",
]
