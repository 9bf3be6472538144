"""One call per impact: every metric and figure that applies, and cross-run figures.

:class:`ImpactRecord` holds what one impact provides (the HDF5 adapter builds
it); :func:`analyze` writes the figures (PNG) and ``metrics.json`` into a
directory and returns the metrics; :func:`analyze_many` draws the cross-run
figures (skin depth curves, depth versus speed, behaviour map, impact-site
packing versus angle) from records or from their metrics.

Sections (``only`` chooses among them): ``packing``, ``strain`` (strain and
the skin zone), ``crater``, ``class``, ``stress`` (stress maps and force
networks), ``energy``.

metrics.json (schema ``dfem.analysis.metrics/1``). Floats are SI; a value
that is not available (NaN, or a section not computed or not applicable) is
``null``. Every key below is always present:

- ``schema`` (str), ``label`` (str|null), ``bed_label`` (str|null)
- ``impact``: ``angle_deg``, ``speed_m_s``, ``gravity_m_s2``,
  ``projectile_radius_m``, ``grain_modulus_pa``, ``froude`` (v/sqrt(g r)),
  ``froude_diameter`` (v/sqrt(g 2r), the paper's printed convention),
  ``impact_x_m`` (aim point, else centre x at first contact), ``aim_x_m``
- ``class``: null or ``label`` (str, see dfem.analysis.classify.CLASSES),
  ``escaped_crater`` (bool), ``at_rest`` (bool), ``n_hops`` (int),
  ``longest_flight_m``, ``final_offset_m``, ``first_contact_time_s``,
  ``reason`` (str, why the label; for ``unresolved`` what is missing),
  ``provisional`` (str, the class the motion so far points to)
- ``crater``: null or ``transient_depth_m``, ``time_s``, ``x_m`` (projectile
  bottom below the pre-impact surface), ``surface_depth_m`` (grain surface
  below the pre-impact surface over the intermediate and final frames, within
  -4 r .. +8 r of the impact point)
- ``packing``: null or ``pre`` and ``post`` (each ``mean``, ``std``,
  ``n_grains`` (int), ``n_flagged`` (int)), ``change`` (``mean``, ``std``,
  ``n_grains``), ``impact_site`` (``mean_phi``, ``n_grains``, ``x_m``,
  ``y_m``, ``radius_m``; all null without an impact point), ``shrink``,
  ``spacing_m``
- ``skin``: null or ``threshold`` (the von Mises distortion threshold used),
  ``threshold_source`` (str: ``paper`` for the paper's 3e-4, calibrated on the
  paper's model, or the yield.json it was read from), ``valid`` (bool: a depth
  is a result), ``saturated`` (bool: the zone fills the bed), ``reason`` (str,
  why not valid; empty if valid), ``strained_fraction`` (of the analysed
  grains above the threshold), ``n_grains`` (int, grains analysed),
  ``touches_floor`` (bool), ``mean_depth_m`` (over the skin's extent),
  ``mean_depth_all_m`` (over the bed width), ``max_depth_m``, ``width_m``,
  ``area_m2`` (these five null unless valid), ``raw_mean_depth_m`` (the mean
  depth as measured, whatever its validity: diagnostics only),
  ``n_ill_conditioned`` (int), ``cutoff_m``, ``x_m``, ``depth_m``,
  ``depth_smoothed_m`` (lists of floats, as measured), ``bed_settlement`` (null
  without an impact point or enough far grains; else how the bed compacted as a
  whole beyond ``clearance_m`` of the impact: ``strain`` (vertical, positive when
  it compacted), ``surface_drop_m``, ``distortion`` (that strain's own von Mises
  distortion, what the measure reads in a bed that only compacted),
  ``median_distortion`` (measured, of those grains), ``n_grains``; a saturated
  zone's ``reason`` names them when the median is at least half the threshold)
- ``stress``: null or ``frames``: list of {``time_s``,
  ``max_von_mises_over_e``, ``mean_von_mises_over_e``, ``n_contacts`` (int|null)}
- ``energy``: null or ``kinetic_initial_j``, ``kinetic_max_j``, ``kinetic_final_j``
  (the disk's, J per metre of thickness, with the mass and inertia of its mesh),
  ``projectile_mass_kg``, ``projectile_inertia_kg_m2`` (from the mesh: the
  inscribed polygon's area, and the polar moment about its centroid of its lumped
  node masses, rigid or deformable; null if not given)
- ``figures``: list of PNG file names written
"""

from __future__ import annotations

import json
import math
import os
import re
from dataclasses import dataclass

import numpy as np

from . import defaults, figures
from .classify import Track, classify_impact, froude_number
from .crater import surface_crater_depth, transient_crater_depth
from .geometry import as_vertices, free_surface_profile, grain_size
from .packing import impact_site_packing, packing_change, packing_statistics
from .skin import bed_settlement, skin_zone
from .strain import grain_strain
from .stress import normalised_von_mises
from .voronoi import set_voronoi

SCHEMA = "dfem.analysis.metrics/1"
SECTIONS = ("packing", "strain", "crater", "class", "stress", "energy")

# Machine-readable form of the schema in the module docstring: key -> type
# ("float", "int", "bool", "str", "list[float]", "list[str]", "list[frame]")
# or a nested dict; a nested section may be null.
METRICS_SCHEMA = {
    "schema": "str",
    "label": "str",
    "bed_label": "str",
    "impact": {
        "angle_deg": "float", "speed_m_s": "float", "gravity_m_s2": "float", "projectile_radius_m": "float",
        "grain_modulus_pa": "float", "froude": "float", "froude_diameter": "float", "impact_x_m": "float",
        "aim_x_m": "float",
    },
    "class": {
        "label": "str", "escaped_crater": "bool", "at_rest": "bool", "n_hops": "int",
        "longest_flight_m": "float", "final_offset_m": "float", "first_contact_time_s": "float",
        "reason": "str", "provisional": "str",
    },
    "crater": {"transient_depth_m": "float", "time_s": "float", "x_m": "float", "surface_depth_m": "float"},
    "packing": {
        "pre": {"mean": "float", "std": "float", "n_grains": "int", "n_flagged": "int"},
        "post": {"mean": "float", "std": "float", "n_grains": "int", "n_flagged": "int"},
        "change": {"mean": "float", "std": "float", "n_grains": "int"},
        "impact_site": {"mean_phi": "float", "n_grains": "int", "x_m": "float", "y_m": "float", "radius_m": "float"},
        "shrink": "float", "spacing_m": "float",
    },
    "skin": {
        "threshold": "float", "threshold_source": "str", "valid": "bool", "saturated": "bool", "reason": "str",
        "strained_fraction": "float", "n_grains": "int", "touches_floor": "bool", "raw_mean_depth_m": "float",
        "mean_depth_m": "float", "mean_depth_all_m": "float", "max_depth_m": "float",
        "width_m": "float", "area_m2": "float", "n_ill_conditioned": "int", "cutoff_m": "float",
        "x_m": "list[float]", "depth_m": "list[float]", "depth_smoothed_m": "list[float]",
        "bed_settlement": {"strain": "float", "surface_drop_m": "float", "distortion": "float",
                           "median_distortion": "float", "n_grains": "int", "clearance_m": "float"},
    },
    "stress": {"frames": "list[frame]"},
    "energy": {"kinetic_initial_j": "float", "kinetic_max_j": "float", "kinetic_final_j": "float",
               "projectile_mass_kg": "float", "projectile_inertia_kg_m2": "float"},
    "figures": "list[str]",
}
STRESS_FRAME_SCHEMA = {"time_s": "float", "max_von_mises_over_e": "float", "mean_von_mises_over_e": "float",
                       "n_contacts": "int"}


@dataclass(frozen=True)
class FieldFrame:
    """Stress and contacts at one output time.

    time : s. vertices : (n_grains, 3, 2) float64, metres.
    stress : (n_grains, 4) float64, Pa (sxx, syy, sxy, szz), or None.
    contacts : dict of contact arrays (see dfem.analysis.stress), or None.
    """

    time: float
    vertices: np.ndarray
    stress: np.ndarray | None = None
    contacts: dict | None = None


@dataclass(frozen=True)
class ImpactRecord:
    """Everything one impact provides to the analysis. SI units.

    vertices_pre : (n_grains, 3, 2) float64, m, the bed before the impact.
    vertices_post : (n_grains, 3, 2) float64, m, the final frame.
    track : Track of the projectile; its last sample is the time of vertices_post
        (the projectile there bounds the post-impact Set Voronoi cells if it
        rests on or in the bed).
    bin_bounds : (x_min, x_max, y_floor), m.
    angle_deg : impact angle, degrees from the horizontal. speed : m/s.
    gravity : m/s^2 (magnitude). grain_modulus : Pa.
    projectile_radius : m (default: track.radius; must agree with it).
    aim_x : m, aimed impact point on the surface, or None.
    frames : sequence of (time s, vertices (n_grains, 3, 2) m), intermediate
        frames (used for the grain-surface crater depth).
    fields : sequence of FieldFrame (stress/contacts at some frames: stress maps,
        force networks).
    energy_time : (n,) s and kinetic : (n,) J, projectile kinetic energy, or None.
    projectile_mass : kg and projectile_inertia : kg m^2 (about its centroid), from the
        projectile's mesh (the kinetic energy uses them), or None.
    label, bed_label : names of the run and of its bed (for cross-run figures).
    rest_time : s, how long the disk must be still at the end of the track to be at rest
    (the run's ``run.rest_time``). left_bin : the record ended because the disk left the bin.
    decided_at : s, when the class was decided if the run then went on to the bed's rest.
    """

    vertices_pre: np.ndarray
    vertices_post: np.ndarray
    track: Track
    bin_bounds: tuple
    angle_deg: float
    speed: float
    gravity: float = defaults.GRAVITY
    grain_modulus: float = defaults.GRAIN_YOUNG_MODULUS
    projectile_radius: float | None = None
    aim_x: float | None = None
    frames: tuple = ()
    energy_time: np.ndarray | None = None
    kinetic: np.ndarray | None = None
    fields: tuple = ()
    label: str | None = None
    bed_label: str | None = None
    rest_time: float = defaults.CLASS_REST_TIME
    left_bin: bool = False
    #: s, when the run decided the class, if it then went on until the bed was at rest
    #: (``run.bed_rest_speed``): the class is read from the track up to it
    decided_at: float | None = None
    projectile_mass: float | None = None
    projectile_inertia: float | None = None

    def __post_init__(self):
        v0, v1 = as_vertices(self.vertices_pre), as_vertices(self.vertices_post)
        if v0.shape != v1.shape:
            raise ValueError(f"vertices_pre {v0.shape} and vertices_post {v1.shape} differ")
        object.__setattr__(self, "vertices_pre", v0)
        object.__setattr__(self, "vertices_post", v1)
        if self.projectile_radius is None:
            object.__setattr__(self, "projectile_radius", self.track.radius)
        elif not math.isclose(self.projectile_radius, self.track.radius, rel_tol=1e-9):
            raise ValueError(f"projectile_radius {self.projectile_radius} != track.radius {self.track.radius}")
        object.__setattr__(self, "bin_bounds", tuple(float(b) for b in self.bin_bounds))
        object.__setattr__(self, "frames", tuple(self.frames))
        object.__setattr__(self, "fields", tuple(self.fields))


def _f(x):
    """JSON float: None for NaN/inf/None."""
    if x is None:
        return None
    x = float(x)
    return x if math.isfinite(x) else None


def _stats(result):
    s = packing_statistics(result)
    return {"mean": _f(s.mean), "std": _f(s.std), "n_grains": s.n,
            "n_flagged": int((result.at_surface | result.excluded).sum())}


def _disk_outline(centre, radius, spacing):
    n = max(16, int(np.ceil(2 * np.pi * radius / spacing)))
    t = np.linspace(0.0, 2 * np.pi, n, endpoint=False)
    return np.column_stack([centre[0] + radius * np.cos(t), centre[1] + radius * np.sin(t)])


def _projectile_obstacle(record, surface_post, spacing):
    """Outline of the projectile at the final frame if it rests on or in the bed, else nothing."""
    c = record.track.position[-1]
    r = record.projectile_radius
    if c[1] - r <= float(surface_post(c[0])) + grain_size(record.vertices_post):
        return [_disk_outline(c, r, spacing)]
    return []


def _impact_x(record):
    if record.aim_x is not None:
        return float(record.aim_x)
    contact = np.nonzero(record.track.in_contact)[0]
    return float(record.track.position[contact[0], 0]) if contact.size else float("nan")


PAPER_THRESHOLD_SOURCE = "paper (3e-4, calibrated on the paper's own model, not on dfem's)"


def _compute(record, only, threshold=None, threshold_source=None):
    """Every requested metric and the intermediate results the figures need."""
    if threshold is None:
        threshold, threshold_source = defaults.SKIN_STRAIN_THRESHOLD, PAPER_THRESHOLD_SOURCE
    elif not (isinstance(threshold, (int, float)) and math.isfinite(threshold) and threshold > 0):
        raise ValueError(f"threshold = {threshold!r}: must be a finite von Mises distortion > 0")
    sections = set(SECTIONS if only is None else only)
    unknown = sections - set(SECTIONS)
    if unknown:
        raise ValueError(f"unknown sections {sorted(unknown)}; choose from {SECTIONS}")
    r = record.projectile_radius
    x_min, x_max, _ = record.bin_bounds
    surface_pre = free_surface_profile(record.vertices_pre, x_min, x_max)
    impact_x = _impact_x(record)
    m = {
        "schema": SCHEMA,
        "label": record.label,
        "bed_label": record.bed_label,
        "impact": {
            "angle_deg": _f(record.angle_deg),
            "speed_m_s": _f(record.speed),
            "gravity_m_s2": _f(record.gravity),
            "projectile_radius_m": _f(r),
            "grain_modulus_pa": _f(record.grain_modulus),
            "froude": _f(froude_number(record.speed, r, record.gravity)),
            "froude_diameter": _f(froude_number(record.speed, 2 * r, record.gravity)),
            "impact_x_m": _f(impact_x),
            "aim_x_m": _f(record.aim_x),
        },
        "class": None, "crater": None, "packing": None, "skin": None, "stress": None, "energy": None,
        "figures": [],
    }
    out = {"surface_pre": surface_pre}

    if "class" in sections:
        cls = classify_impact(record.track.until(record.decided_at), surface_pre, gravity=record.gravity,
                              rest_time=record.rest_time, left_bin=record.left_bin, bed_x=record.bin_bounds[:2])
        out["class"] = cls
        m["class"] = {
            "label": cls.label, "escaped_crater": cls.escaped, "at_rest": cls.at_rest, "n_hops": cls.n_hops,
            "longest_flight_m": _f(cls.longest_flight), "final_offset_m": _f(cls.final_offset),
            "first_contact_time_s": _f(record.track.time[cls.first_contact]) if cls.first_contact >= 0 else None,
            "reason": cls.reason, "provisional": cls.provisional,
        }

    if "crater" in sections:
        tcd = transient_crater_depth(record.track.until(record.decided_at), surface_pre, record.bin_bounds[:2])
        frames = list(record.frames) + [(float(record.track.time[-1]), record.vertices_post)]
        window = (impact_x - 4 * r, impact_x + 8 * r) if math.isfinite(impact_x) else None
        scd = surface_crater_depth(record.vertices_pre, frames, record.bin_bounds, window)
        m["crater"] = {"transient_depth_m": _f(tcd.depth), "time_s": _f(tcd.time), "x_m": _f(tcd.x),
                       "surface_depth_m": _f(scd.depth)}

    if "packing" in sections:
        pre = set_voronoi(record.vertices_pre, record.bin_bounds)
        surface_post = free_surface_profile(record.vertices_post, x_min, x_max)
        post = set_voronoi(record.vertices_post, record.bin_bounds,
                           obstacles=_projectile_obstacle(record, surface_post, pre.spacing))
        change = packing_change(pre, post)
        site = (impact_site_packing(record.vertices_pre, pre, impact_x, r, bin_bounds=record.bin_bounds)
                if math.isfinite(impact_x) else None)
        out.update(voronoi_pre=pre, voronoi_post=post, change=change, site=site)
        site_m = ({"mean_phi": _f(site.mean_phi), "n_grains": site.n, "x_m": _f(site.x), "y_m": _f(site.y),
                   "radius_m": _f(site.radius)} if site is not None else
                  {"mean_phi": None, "n_grains": None, "x_m": None, "y_m": None, "radius_m": None})
        m["packing"] = {
            "pre": _stats(pre), "post": _stats(post),
            "change": {"mean": _f(change.mean), "std": _f(change.std), "n_grains": int(change.valid.sum())},
            "impact_site": site_m,
            "shrink": _f(pre.shrink), "spacing_m": _f(pre.spacing),
        }

    if "strain" in sections:
        strain = grain_strain(record.vertices_pre, record.vertices_post)
        skin = skin_zone(record.vertices_post, strain.distortion, record.bin_bounds, threshold=threshold)
        settled = (bed_settlement(record.vertices_pre, record.vertices_post, strain.distortion, record.bin_bounds,
                                  impact_x, defaults.SKIN_SETTLEMENT_CLEARANCE * r)
                   if math.isfinite(impact_x) else None)
        if skin.saturated and settled is not None and settled.median_distortion >= defaults.SKIN_SETTLEMENT_NOTE * skin.threshold:
            skin = skin._replace(reason=(
                f"{skin.reason}; the bed beyond {settled.clearance * 1e3:.0f} mm of the impact reads a median "
                f"distortion of {settled.median_distortion:.2g} ({settled.median_distortion / skin.threshold:.2g} x "
                f"the threshold): it compacted vertically by {settled.strain:.2g} (its surface "
                f"{settled.surface_drop * 1e6:.0f} um down; {settled.distortion:.2g} of distortion from that alone), "
                "the rest is non-affine grain motion"))
        out.update(strain=strain, skin=skin)
        ok = skin.valid
        m["skin"] = {
            "threshold": _f(skin.threshold), "threshold_source": str(threshold_source or "given"),
            "valid": bool(skin.valid), "saturated": bool(skin.saturated), "reason": skin.reason,
            "strained_fraction": _f(skin.strained_fraction), "n_grains": int(skin.n_grains),
            "touches_floor": bool(skin.touches_floor), "raw_mean_depth_m": _f(skin.mean_depth),
            "mean_depth_m": _f(skin.mean_depth) if ok else None,
            "mean_depth_all_m": _f(skin.mean_depth_all) if ok else None,
            "max_depth_m": _f(skin.max_depth) if ok else None,
            "width_m": _f(skin.width) if ok else None, "area_m2": _f(skin.area) if ok else None,
            "n_ill_conditioned": int(strain.gradient.ill_conditioned.sum()), "cutoff_m": _f(strain.cutoff),
            "x_m": [float(v) for v in skin.x], "depth_m": [float(v) for v in skin.depth],
            "depth_smoothed_m": [float(v) for v in skin.depth_smoothed],
            "bed_settlement": None if settled is None else {
                "strain": _f(settled.strain), "surface_drop_m": _f(settled.surface_drop),
                "distortion": _f(settled.distortion), "median_distortion": _f(settled.median_distortion),
                "n_grains": settled.n_grains, "clearance_m": _f(settled.clearance)},
        }

    if "stress" in sections and record.fields:
        frames = []
        for fr in record.fields:
            entry = {"time_s": _f(fr.time), "max_von_mises_over_e": None, "mean_von_mises_over_e": None,
                     "n_contacts": None}
            if fr.stress is not None:
                s = normalised_von_mises(np.asarray(fr.stress)[: as_vertices(fr.vertices).shape[0]],
                                         record.grain_modulus)
                entry.update(max_von_mises_over_e=_f(s.max()), mean_von_mises_over_e=_f(s.mean()))
            if fr.contacts is not None:
                entry["n_contacts"] = int(np.asarray(fr.contacts["normal_force"]).size)
            frames.append(entry)
        m["stress"] = {"frames": frames}

    if "energy" in sections and record.kinetic is not None and record.energy_time is not None:
        ke = np.asarray(record.kinetic, dtype=float)
        m["energy"] = {"kinetic_initial_j": _f(ke[0]), "kinetic_max_j": _f(ke.max()), "kinetic_final_j": _f(ke[-1]),
                       "projectile_mass_kg": _f(record.projectile_mass),
                       "projectile_inertia_kg_m2": _f(record.projectile_inertia)}
    return m, out


def measure(record, only=None, threshold=None, threshold_source=None):
    """Metrics of one impact without drawing anything (dict, schema in the module doc);
    `threshold` (von Mises distortion; default the paper's, 3e-4) and its source text as in :func:`analyze`."""
    return _compute(record, only, threshold, threshold_source)[0]


def analyze(record, out_dir, only=None, dpi=150, threshold=None, threshold_source=None):
    """Write every figure that applies (PNG) and metrics.json into ``out_dir``; return the metrics.

    record : ImpactRecord. out_dir : directory (created if missing).
    only : iterable of section names (SECTIONS), default all.
    threshold : skin-zone distortion threshold (default the paper's 3e-4; dfem's own from
    ``dfem yield``, :func:`dfem.plate.read_threshold`); threshold_source : where it came from
    (written to metrics.json).
    Figures (``<name>.png``): packing_map_pre, packing_map_post,
    packing_histogram, packing_change_map (packing); strain_contour,
    skin_depth (strain); stress_map_NN, force_network_NN for each FieldFrame
    with stress / contacts (stress); kinetic_energy (energy).
    Returns dict (schema in the module doc).
    """
    os.makedirs(out_dir, exist_ok=True)
    m, out = _compute(record, only, threshold, threshold_source)
    figs = {}
    if "voronoi_pre" in out:
        pre, post, change = out["voronoi_pre"], out["voronoi_post"], out["change"]
        figs["packing_map_pre"] = figures.packing_map(record.vertices_pre, pre.phi, pre.valid,
                                                      title="pre-impact local packing fraction",
                                                      bounds=record.bin_bounds)
        figs["packing_map_post"] = figures.packing_map(record.vertices_post, post.phi, post.valid,
                                                       title="post-impact local packing fraction",
                                                       bounds=record.bin_bounds)
        figs["packing_histogram"] = figures.packing_histogram(pre.phi, post.phi, pre.valid, post.valid)
        figs["packing_change_map"] = figures.packing_change_map(record.vertices_post, change.delta, change.valid,
                                                                bounds=record.bin_bounds)
    if "skin" in out:
        skin = out["skin"]
        figs["strain_contour"] = figures.strain_contour(skin)
        title = (f"skin depth, mean {skin.mean_depth * 1e3:.1f} mm" if skin.valid else
                 f"no skin depth: {'zone fills the bed' if skin.saturated else 'no zone'} "
                 f"(threshold {skin.threshold:.2g})")
        figs["skin_depth"] = figures.skin_depth_curves([("smoothed", skin.x, skin.depth_smoothed),
                                                        ("raw", skin.x, skin.depth)], align_left=False,
                                                       title=title, invalid=None if skin.valid else skin.reason)
    for k, fr in enumerate(record.fields if m["stress"] is not None else ()):
        if fr.stress is not None:
            figs[f"stress_map_{k:02d}"] = figures.stress_map(fr.vertices, fr.stress, record.grain_modulus,
                                                             title=f"normalised von Mises stress, t = {fr.time:.4f} s")
        if fr.contacts is not None:
            figs[f"force_network_{k:02d}"] = figures.force_network_map(fr.vertices, fr.contacts,
                                                                       title=f"contact forces, t = {fr.time:.4f} s")
    if m["energy"] is not None:
        figs["kinetic_energy"] = figures.kinetic_energy_plot(record.energy_time, record.kinetic)
    for name, fig in figs.items():
        fig.savefig(os.path.join(out_dir, f"{name}.png"), dpi=dpi)
        m["figures"].append(f"{name}.png")
    write_metrics(m, os.path.join(out_dir, "metrics.json"))
    return m


def write_metrics(metrics, path):
    """Write a metrics dict as JSON, atomically (temporary file then rename)."""
    tmp = f"{path}.tmp"
    with open(tmp, "w") as fh:
        json.dump(metrics, fh, indent=2, allow_nan=False)
    os.replace(tmp, path)


def check_metrics(metrics, schema=None, where="metrics"):
    """Raise ValueError if ``metrics`` does not follow METRICS_SCHEMA (types, every key present, no extra key)."""
    schema = METRICS_SCHEMA if schema is None else schema
    if set(metrics) != set(schema):
        raise ValueError(f"{where}: keys {sorted(metrics)} != schema {sorted(schema)}")
    for key, kind in schema.items():
        value = metrics[key]
        here = f"{where}.{key}"
        if value is None:
            continue
        if isinstance(kind, dict):
            if not isinstance(value, dict):
                raise ValueError(f"{here}: expected an object, got {type(value).__name__}")
            check_metrics(value, kind, here)
        elif kind == "float":
            if isinstance(value, bool) or not isinstance(value, (int, float)):
                raise ValueError(f"{here}: expected a number, got {value!r}")
        elif kind == "int":
            if isinstance(value, bool) or not isinstance(value, int):
                raise ValueError(f"{here}: expected an integer, got {value!r}")
        elif kind == "bool":
            if not isinstance(value, bool):
                raise ValueError(f"{here}: expected a boolean, got {value!r}")
        elif kind == "str":
            if not isinstance(value, str):
                raise ValueError(f"{here}: expected a string, got {value!r}")
        elif kind == "list[float]":
            if not isinstance(value, list) or not all(isinstance(v, (int, float)) for v in value):
                raise ValueError(f"{here}: expected a list of numbers")
        elif kind == "list[str]":
            if not isinstance(value, list) or not all(isinstance(v, str) for v in value):
                raise ValueError(f"{here}: expected a list of strings")
        elif kind == "list[frame]":
            if not isinstance(value, list):
                raise ValueError(f"{here}: expected a list")
            for i, fr in enumerate(value):
                check_metrics(fr, STRESS_FRAME_SCHEMA, f"{here}[{i}]")
        else:  # pragma: no cover - schema typo
            raise AssertionError(f"unknown schema type {kind!r}")


def _file_safe(name):
    """`name` usable in a file name: characters other than letters, digits, '.', '-' and '_' become '_'."""
    return re.sub(r"[^\w.-]", "_", str(name))


def _group(metrics, key):
    groups = {}
    for m in metrics:
        groups.setdefault(key(m), []).append(m)
    return dict(sorted(groups.items(), key=lambda kv: (kv[0] is None, str(kv[0]))))


def _threshold_note(metrics) -> str:
    """The skin threshold the runs' depths were read at, for a figure's title ("threshold
    0.0992"); "MIXED thresholds ..." when they differ (such depths do not compare); ""
    without skin zones."""
    thr = sorted({float(m["skin"]["threshold"]) for m in metrics if m.get("skin") and m["skin"].get("threshold")})
    if not thr:
        return ""
    if len(thr) == 1:
        return f"threshold {thr[0]:.3g}"
    return "MIXED thresholds " + ", ".join(f"{t:.3g}" for t in thr) + ": depths not comparable"


def _unresolved(m) -> bool:
    """Whether a run's class was not decided by its end (its skin zone was read while the
    disk still moved)."""
    return (m.get("class") or {}).get("label") == "unresolved"


def _run_label(m) -> str:
    """A run's legend entry: its speed, and a warning when it is :func:`_unresolved`."""
    label = f"{m['impact']['speed_m_s']:g} m/s"
    return label + " (unresolved: disk still moving)" if _unresolved(m) else label


def analyze_many(items, out_dir=None, dpi=150):
    """Cross-run figures from a set of impacts.

    items : sequence of ImpactRecord (measured here) or metrics dicts (e.g.
        read back from metrics.json files).
    out_dir : if given, each figure is also written there as ``<name>.png``.
    Returns dict name -> Figure:
      ``skin_depth_curves_<angle>deg`` (one per angle, a curve per speed),
      ``depth_versus_speed`` (MSD and TCD, a series per angle),
      ``behaviour_map`` or ``behaviour_map_<bed>`` (one per bed label),
      ``behaviour_map_uncertain`` (all beds pooled, when a cell holds several runs),
      ``site_packing_versus_angle`` (a line per bed label).
    A figure whose data are absent from every run is left out.
    """
    metrics = [measure(it, only=("packing", "strain", "crater", "class")) if isinstance(it, ImpactRecord) else it
               for it in items]
    figs = {}
    by_angle = _group(metrics, lambda m: m["impact"]["angle_deg"])
    skin_note = _threshold_note(metrics)
    series = []
    for angle, runs in by_angle.items():
        runs = sorted(runs, key=lambda m: m["impact"]["speed_m_s"])
        curves = [(_run_label(m), m["skin"]["x_m"], m["skin"]["depth_smoothed_m"])
                  for m in runs if m.get("skin") and m["skin"].get("valid", True)]
        n_bad = sum(1 for m in runs if m.get("skin") and not m["skin"].get("valid", True))
        title = f"skin depth, {angle:g} deg impacts" + (f", {skin_note}" if skin_note else "")
        if n_bad and not curves:
            figs[f"skin_depth_curves_{angle:g}deg"] = figures.skin_depth_curves(
                [], title=title, invalid=f"{n_bad} run(s): the skin zone fills the bed, no depth")
            curves = None
        if curves:
            figs[f"skin_depth_curves_{angle:g}deg"] = figures.skin_depth_curves(
                curves, title=title + (f" ({n_bad} saturated run(s) left out)" if n_bad else ""))
        pts = [(m["impact"]["speed_m_s"], _nan(m["skin"]["mean_depth_m"]) if m.get("skin") else np.nan,
                _nan(m["crater"]["transient_depth_m"]) if m.get("crater") else np.nan) for m in runs]
        if any(np.isfinite(p[1]) or np.isfinite(p[2]) for p in pts):
            s, msd, tcd = (np.array(c, dtype=float) for c in zip(*pts))
            series.append((f"{angle:g} deg", s, msd, tcd, np.array([_unresolved(m) for m in runs])))
    if series:
        figs["depth_versus_speed"] = figures.depth_versus_speed(series, title=f"MSD at {skin_note}" if skin_note else None)

    by_bed = _group(metrics, lambda m: m.get("bed_label"))
    site_series = []
    for bed, runs in by_bed.items():
        classified = [m for m in runs if m.get("class")]
        if classified:
            name = "behaviour_map" if len(by_bed) == 1 else "behaviour_map_" + _file_safe(bed)
            i0 = classified[0]["impact"]
            figs[name] = figures.behaviour_map(
                [m["impact"]["angle_deg"] for m in classified], [m["impact"]["speed_m_s"] for m in classified],
                [m["class"]["label"] for m in classified], radius=i0["projectile_radius_m"],
                gravity=i0["gravity_m_s2"], title=None if bed is None else f"bed {bed}")
        sites = {}
        for m in runs:
            if m.get("packing") and m["packing"]["impact_site"]["mean_phi"] is not None:
                sites.setdefault(m["impact"]["angle_deg"], []).append(m["packing"]["impact_site"]["mean_phi"])
        if sites:
            angles = np.array(sorted(sites))
            site_series.append((bed if bed is not None else "bed", angles,
                                np.array([np.mean(sites[a]) for a in angles])))
    if site_series:
        figs["site_packing_versus_angle"] = figures.site_packing_versus_angle(site_series)
    # Replicates (several runs in a cell, over beds or aim offsets): the map with its uncertainty.
    classified = [m for m in metrics if m.get("class")]
    cells = {(m["impact"]["angle_deg"], m["impact"]["speed_m_s"]) for m in classified}
    if classified and len(cells) < len(classified):
        i0 = classified[0]["impact"]
        rows = [{"angle_deg": m["impact"]["angle_deg"], "speed_m_s": m["impact"]["speed_m_s"], "status": "ok",
                 "class": m["class"]["label"], "bed": m.get("bed_label"),
                 "crater_depth_m": (m.get("crater") or {}).get("transient_depth_m")} for m in classified]
        figs["behaviour_map_uncertain"] = figures.behaviour_map_uncertain(
            rows, radius=i0["projectile_radius_m"], gravity=i0["gravity_m_s2"])
    if out_dir is not None:
        os.makedirs(out_dir, exist_ok=True)
        for name, fig in figs.items():
            fig.savefig(os.path.join(out_dir, f"{name}.png"), dpi=dpi)
    return figs


def _nan(x):
    return float("nan") if x is None else float(x)


__all__ = ["ImpactRecord", "FieldFrame", "analyze", "analyze_many", "measure", "check_metrics", "write_metrics",
           "METRICS_SCHEMA", "SECTIONS", "SCHEMA"]
