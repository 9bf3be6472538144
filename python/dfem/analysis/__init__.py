"""dfem.analysis: what happens under the surface, from plain numpy arrays.

Pure Python on numpy/scipy/shapely/scikit-image/matplotlib; never calls the
engine. SI units, y up, the projectile travels toward +x. Grains are
triangles, ``vertices : (n_grains, 3, 2) float64, metres``.

Modules, one idea each:

- :mod:`.defaults`  physics constants and analysis defaults, with their source
- :mod:`.geometry`  grain areas, centroids, sizes, edge sampling, free surface
- :mod:`.voronoi`   Set Voronoi tessellation, local packing fraction, neighbours
- :mod:`.packing`   packing statistics, change between frames, impact-site packing
- :mod:`.strain`    displacement gradient, Almansi strain, von Mises distortion
- :mod:`.skin`      skin zone, skin depth, mean skin depth
- :mod:`.track`     the projectile Track and surface helpers
- :mod:`.crater`    transient crater depth
- :mod:`.classify`  impact classes and the Froude number
- :mod:`.behaviour` class probabilities per cell and the full-stop / ricochet boundary
- :mod:`.stress`    von Mises stress, contact force network, disk kinetic energy
- :mod:`.figures`   one function per figure, each returning a Figure
- :mod:`.report`    ImpactRecord, analyze (figures + metrics.json), analyze_many
"""

from .behaviour import BehaviourMap, Boundary, Cell, behaviour_statistics, cell_statistics
from .classify import CLASSES, ImpactClass, classify_impact, froude_number
from .crater import CraterDepth, surface_crater_depth, transient_crater_depth
from .geometry import (
    SurfaceProfile,
    free_surface_profile,
    grain_areas,
    grain_centroids,
    grain_size,
    grain_vertices,
)
from .packing import ImpactSite, PackingChange, PackingStatistics, impact_site_packing, packing_change, packing_statistics
from .report import FieldFrame, ImpactRecord, analyze, analyze_many, check_metrics, measure
from .skin import BedSettlement, SkinZone, bed_settlement, moving_average, skin_zone
from .strain import (
    DisplacementGradient,
    StrainField,
    almansi_strain,
    displacement_gradient,
    grain_displacements,
    grain_strain,
    von_mises_distortion,
)
from .stress import ForceNetwork, disk_kinetic_energy, force_network, normalised_von_mises, von_mises_stress
from .track import Track
from .voronoi import SetVoronoiResult, cell_outlines, set_voronoi

__all__ = [
    "BehaviourMap", "Boundary", "Cell", "behaviour_statistics", "cell_statistics",
    "CLASSES", "ImpactClass", "classify_impact", "froude_number",
    "CraterDepth", "surface_crater_depth", "transient_crater_depth",
    "SurfaceProfile", "free_surface_profile", "grain_areas", "grain_centroids", "grain_size", "grain_vertices",
    "ImpactSite", "PackingChange", "PackingStatistics", "impact_site_packing", "packing_change", "packing_statistics",
    "FieldFrame", "ImpactRecord", "analyze", "analyze_many", "check_metrics", "measure",
    "BedSettlement", "SkinZone", "bed_settlement", "moving_average", "skin_zone",
    "DisplacementGradient", "StrainField", "almansi_strain", "displacement_gradient", "grain_displacements",
    "grain_strain", "von_mises_distortion",
    "ForceNetwork", "disk_kinetic_energy", "force_network", "normalised_von_mises", "von_mises_stress",
    "Track",
    "SetVoronoiResult", "cell_outlines", "set_voronoi",
]
