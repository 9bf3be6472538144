"""Physics constants and analysis defaults, in one place, with their source.

"paper" is the reference study, Miklavčič, Sánchez, Wright, Quillen & Askari,
*Sub-surface granular dynamics in the context of oblique, low-velocity impacts
into angular granular media* (``shared/paper/000_3743a84830ca5f75.txt``).
Values marked "dfem" are choices of this package, justified next to them.
All values are SI.
"""

# --- the paper's system: one place for the whole package (dfem.paper) ---------
from ..paper import (  # noqa: E402
    BED_DEPTH,
    BED_WIDTH as BED_LENGTH,
    DISK_YOUNGS_MODULUS as PROJECTILE_YOUNG_MODULUS,
    GRAIN_LEG,
    GRAIN_YOUNGS_MODULUS as GRAIN_YOUNG_MODULUS,
    GRAVITY,
    PROJECTILE_DIAMETER,
    YIELD_STRAIN,
)

PROJECTILE_RADIUS = PROJECTILE_DIAMETER / 2  # m

# --- packing (paper sec. 3.2.1) ----------------------------------------------
# Colour limit of the relative packing change maps: the standard deviation of
# the pre-impact local packing fraction, "approximately 8.7 %" (paper Figs. 7, 8).
PACKING_CHANGE_LIMIT = 0.087
# Set Voronoi shrink factor (dfem). The paper shrinks "by a certain factor"
# and does not give it. Shrinking opens a thin gap at every contact, which keeps
# the point Voronoi of touching (or, by << 1 um, overlapping) grains
# well-conditioned; it also biases the cells, because each edge moves inward by
# (1 - s) x its distance to the centroid, which differs from edge to edge.
# Measured against the exact Set Voronoi (rasterised at 20 um, 49 grains,
# benchmarks/bench_packing.py), rms cell-area error at spacing 1/8 grain:
#   shrink       1.0     0.995   0.99    0.98    0.95
#   touching     0.89 %  0.46 %  0.35 %  0.36 %  0.68 %
#   with gaps    0.09 %  0.10 %  0.12 %  0.19 %  0.42 %
# 0.99 is the best compromise for a settled bed, where most grains touch.
SET_VORONOI_SHRINK = 0.99
# Edge discretisation spacing as a fraction of the grain size (dfem). The
# error falls steeply with the spacing (touching grains, shrink 0.99: 4.8 %
# rms at 1/2, 1.3 % at 1/4, 0.35 % at 1/8, 0.20 % at 1/16) while the cost is
# linear in the number of points: about 30 points per grain and 3.4 s for the
# paper's 8,500-grain bed at 1/8 (7.2 s at 1/16) on one core.
SET_VORONOI_SPACING_FRACTION = 1.0 / 8.0
# Height of the bounding points above the free-surface envelope, as a fraction
# of the grain size (dfem). Surface cells end half-way to this line, i.e. an
# eighth of a grain above the highest vertex nearby; they are flagged anyway.
SET_VORONOI_TOP_OFFSET_FRACTION = 0.25
# Impact site: "the area of grains within one projectile radius" of the point
# of impact (paper sec. 3.2.1, Fig. 6), as a multiple of the projectile radius.
IMPACT_SITE_RADIUS_FACTOR = 1.0

# --- strain and the skin zone (paper sec. 3.2.2) -----------------------------
# Quasi-static flow strain of the bed, the threshold of the skin zone: the
# paper's value, measured on the paper's model. dfem measures its own with a
# plate push (dfem yield, dfem.plate); the analysis uses that when given one
# (--threshold-from yield.json) and says which it used.
SKIN_STRAIN_THRESHOLD = YIELD_STRAIN
# A skin zone is saturated (no depth is a result) when more than this fraction
# of the analysed grains is above the threshold (dfem): the measure then sees
# the whole bed, not a zone under the crater.
SKIN_SATURATED_FRACTION = 0.9
# ... or when its lower line comes within this many grain sizes of the floor
# in some column (dfem): the zone is then bounded by the bin, not by the bed.
SKIN_FLOOR_MARGIN = 1.0
# The bed's settlement as a whole (dfem.analysis.skin.bed_settlement) is read
# from the grains farther than this many projectile radii, horizontally, from
# the impact point (dfem): beyond the crater's rim (about 3.5 r in the paper bed).
SKIN_SETTLEMENT_CLEARANCE = 5.0
# A saturated zone's reason (and the printed summary) names the settlement when
# the far grains read at least this fraction of the threshold (dfem).
SKIN_SETTLEMENT_NOTE = 0.5

# Neighbourhood of the least-squares displacement-gradient fit, in grain sizes
# (dfem; issue 4 asks for about 1.5-2): at phi ~ 0.8 a radius of 1.75 grain
# sizes holds about 14 neighbouring centroids.
STRAIN_CUTOFF_FACTOR = 1.75
# A fit is ill-conditioned if it has fewer than this many neighbours or if the
# condition number of its second-moment matrix exceeds the bound (dfem).
STRAIN_MIN_NEIGHBOURS = 3
STRAIN_MAX_CONDITION = 1.0e3
# Raster pitch for the skin-zone map, in grain sizes (dfem).
SKIN_GRID_FACTOR = 0.5
# Moving-average window for skin-depth curves (dfem; the paper smooths with "a
# moving average" without a width): five grain sizes, 15 mm in the paper bed.
SKIN_SMOOTHING_FACTOR = 5.0
# Bin width of the free-surface profile, in grain sizes (dfem).
SURFACE_BIN_FACTOR = 0.5

# --- the yield point of a plate push (dfem.analysis.yielding; dfem choices) ---
# Moving average of the plate's force over this travel, m: 25 um, five force
# samples of the default push, half the width of the shortest elastic rises
# measured on the small bed (about 50 um from 20 % of the peak to the peak).
YIELD_SMOOTHING = 2.5e-5
# The first peak counts once it reaches this fraction of the curve's maximum.
YIELD_PEAK_FRACTION = 0.5
# The elastic tangent is fitted between these fractions of the peak force.
YIELD_RISE_LOW = 0.2
YIELD_RISE_HIGH = 0.8
# Yield: the force falls this fraction below the elastic tangent (a 10 % offset).
YIELD_DEPARTURE = 0.1

# --- impact classes (paper sec. 2 and 3.1; thresholds are dfem choices) ------
# All lengths are multiples of the projectile radius r; speeds are multiples of
# sqrt(g r). See dfem.analysis.classify for the rules that use them.
# Shortest contact-free run that is a flight, in track samples (dfem): shorter
# gaps are contact chatter. While ploughing, the contact flag drops for one or
# two samples at a time (it is true in only 24-59 % of the samples of a plough);
# a real hop of half a radius at 1 m/s is airborne for about 40 samples of 0.1 ms.
CLASS_FLIGHT_SAMPLES = 3
CLASS_HOP_TRAVEL = 0.5  # contact-free horizontal travel of a hop (> 1 grain)
# A hop rises: its centre goes at least this far above its take-off height (dfem;
# 0.02 r = 0.16 mm, a twentieth of a grain). A disk that loses contact by rolling
# over a grain's edge and dropping onto the next does not.
CLASS_HOP_RISE = 0.02
CLASS_RICOCHET_TRAVEL = 2.0  # contact-free travel of a ricochet flight (1 diameter)
CLASS_RICOCHET_CLEARANCE = 1.0  # bottom above surface at the end of an open flight
CLASS_ESCAPE_DISTANCE = 2.0  # |x - x_deepest so far| to have left the crater
CLASS_ESCAPE_DEPTH = 0.25  # bottom at most this far below the original surface
# Full stop: comes to rest within one diameter of where it first touched the bed,
# i.e. in the crater it dug on arrival (a disk that stops where it lands digs a
# crater about one diameter long). Further on, without having climbed out, it
# ploughed or rolled on inside its trough: full-stop/roll-out.
CLASS_STOP_DISTANCE = 2.0
CLASS_REST_FROUDE = 0.05  # at rest: |v| and |omega| r below this x sqrt(g r)
# At rest means held: over the last CLASS_REST_TIME seconds of the track (the
# impact run's default run.rest_time), so that a disk turning round while rocking
# back into its trough is not taken for one at rest.
CLASS_REST_TIME = 0.02  # s

# --- stress (paper Appendix II) ----------------------------------------------
# Colour range of the normalised von Mises stress maps (dfem; the paper's
# colour bar is not given numerically): logarithmic over four decades.
STRESS_MAP_RANGE = (1.0e-7, 1.0e-3)
