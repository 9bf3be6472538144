"""Impact classes from the projectile track (paper sec. 2 and 3.1), and the Froude number.

The paper names three behaviours (after Wright et al. 2020) and two hybrids,
judged by eye. dfem turns them into rules on the track. Notation: r is the
projectile radius, g gravity, d(t) = h_pre(x_c) - (y_c - r) the depth of the
disk's bottom below the pre-impact surface under its centre (negative above),
t0 the first sample in contact, t_d the deepest sample (max d, t >= t0), x_d
its centre x. All thresholds live in :mod:`dfem.analysis.defaults`
(``CLASS_*``), as multiples of r (lengths) or of sqrt(g r) (speeds).

Flights. A flight is a maximal run of samples after t0 with ``in_contact``
false. Its travel is |x_landing - x_takeoff|, from its first contact-free
sample to the first sample in contact again (both ends are "first sample in
the new state", so the sampling lag cancels), or to the last sample if it
never lands: an *open* flight.

- ricochet flight: travel >= ``CLASS_RICOCHET_TRAVEL`` r (2 r, one diameter),
  or an open flight whose bottom ends >= ``CLASS_RICOCHET_CLEARANCE`` r (1 r)
  above the pre-impact surface. This is "loses contact with the bed".
- hop: a flight after t_d with travel >= ``CLASS_HOP_TRAVEL`` r (0.5 r, more
  than a grain) that is not a ricochet flight ("partially airborne").

Crater. "Leaves the crater": at some t >= t_d the centre is at least
``CLASS_ESCAPE_DISTANCE`` r (2 r) from x_d horizontally while the bottom is no
deeper than ``CLASS_ESCAPE_DEPTH`` r (0.25 r) below the pre-impact surface.
"In the basin": the final centre is within ``CLASS_BASIN_DISTANCE`` r (1 r) of x_d.

Rest. "At rest": at the last sample |v| <= ``CLASS_REST_FROUDE`` sqrt(g r)
and |omega| r <= the same (0.05 sqrt(g r), 14 mm/s for the paper's disk).

Classes, first match wins:

1. ``ricochet``            - a ricochet flight;
2. ``roll-out/ricochet``   - leaves the crater, with at least one hop;
3. ``roll-out``            - leaves the crater, no hop;
4. ``unresolved``          - has not left the crater and is not at rest at the
                             end of the track (record too short);
5. ``full-stop``           - at rest in the basin;
6. ``full-stop/roll-out``  - at rest, out of the basin but not out of the crater;

and ``no-contact`` if the projectile never touches the bed.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from . import defaults
from .track import Track, penetration

__all__ = [
    "Track",
    "Flight",
    "ImpactClass",
    "classify_impact",
    "froude_number",
    "CLASSES",
    "RICOCHET",
    "ROLL_OUT",
    "FULL_STOP",
    "ROLL_OUT_RICOCHET",
    "FULL_STOP_ROLL_OUT",
    "UNRESOLVED",
    "NO_CONTACT",
]

RICOCHET = "ricochet"
ROLL_OUT = "roll-out"
FULL_STOP = "full-stop"
ROLL_OUT_RICOCHET = "roll-out/ricochet"
FULL_STOP_ROLL_OUT = "full-stop/roll-out"
UNRESOLVED = "unresolved"
NO_CONTACT = "no-contact"
#: Every label :func:`classify_impact` can return.
CLASSES = (RICOCHET, ROLL_OUT, FULL_STOP, ROLL_OUT_RICOCHET, FULL_STOP_ROLL_OUT, UNRESOLVED, NO_CONTACT)


def froude_number(speed, radius, gravity=defaults.GRAVITY):
    """Froude number v / sqrt(g r) (paper sec. 2), dimensionless.

    speed : m/s; radius : m (the length scale); gravity : m/s^2. Arrays broadcast.
    Note: the Froude numbers printed in the paper's figures (2 m/s -> 5.0, 10 m/s
    -> 24.9) are v / sqrt(g L) with L the *diameter*, 16.15 mm, and g = 10 m/s^2;
    pass ``radius=2 * r`` to reproduce that convention.
    """
    return np.asarray(speed, dtype=float) / np.sqrt(np.asarray(gravity, dtype=float) * np.asarray(radius, dtype=float))


class Flight(NamedTuple):
    """One contact-free run of the track.

    start, stop : sample indices, [start, stop) contact-free; travel : m;
    open : bool, still airborne at the last sample; clearance_end : m, bottom
    above the pre-impact surface at the last sample (open flights, else NaN).
    """

    start: int
    stop: int
    travel: float
    open: bool
    clearance_end: float


class ImpactClass(NamedTuple):
    """Result of :func:`classify_impact`.

    label : one of CLASSES. first_contact, deepest : int sample indices (-1 if
    no contact). escaped : bool, left the crater. at_rest : bool. flights :
    tuple of Flight. n_hops : int. longest_flight : float, m. final_offset :
    float, m, |x_end - x_d|. max_depth : float, m, max d (the transient crater
    depth). impact_x : float, m, centre x at first contact.
    """

    label: str
    first_contact: int
    deepest: int
    escaped: bool
    at_rest: bool
    flights: tuple
    n_hops: int
    longest_flight: float
    final_offset: float
    max_depth: float
    impact_x: float


def _flights(track, d, i0):
    """Contact-free runs after sample i0."""
    free = ~track.in_contact
    free[: i0 + 1] = False
    x = track.position[:, 0]
    n = free.size
    out = []
    edges = np.diff(np.concatenate([[0], free.astype(np.int8), [0]]))
    for s, e in zip(np.nonzero(edges == 1)[0], np.nonzero(edges == -1)[0]):
        is_open = e == n
        land = n - 1 if is_open else e
        travel = abs(float(x[land] - x[s]))
        out.append(Flight(int(s), int(e), travel, bool(is_open), float(-d[n - 1]) if is_open else float("nan")))
    return out


def classify_impact(track, surface, gravity=defaults.GRAVITY,
                    hop_travel=defaults.CLASS_HOP_TRAVEL,
                    ricochet_travel=defaults.CLASS_RICOCHET_TRAVEL,
                    ricochet_clearance=defaults.CLASS_RICOCHET_CLEARANCE,
                    escape_distance=defaults.CLASS_ESCAPE_DISTANCE,
                    escape_depth=defaults.CLASS_ESCAPE_DEPTH,
                    basin_distance=defaults.CLASS_BASIN_DISTANCE,
                    rest_froude=defaults.CLASS_REST_FROUDE):
    """Classify one impact from its track (rules and thresholds in the module doc).

    track : Track. surface : pre-impact surface height, SurfaceProfile,
        callable h(x) or (x, y) arrays, metres. gravity : m/s^2.
    Threshold arguments are multiples of the radius (lengths) or of sqrt(g r).
    Returns ImpactClass.
    """
    r = track.radius
    d = penetration(track, surface)
    x = track.position[:, 0]
    contact = np.nonzero(track.in_contact)[0]
    if contact.size == 0:
        return ImpactClass(NO_CONTACT, -1, -1, False, False, (), 0, 0.0, float("nan"), 0.0, float("nan"))
    i0 = int(contact[0])
    i_d = i0 + int(np.argmax(d[i0:]))
    flights = _flights(track, d, i0)

    def is_ricochet(f):
        return f.travel >= ricochet_travel * r or (f.open and f.clearance_end >= ricochet_clearance * r)

    ricochet = any(is_ricochet(f) for f in flights)
    n_hops = sum(1 for f in flights if f.start > i_d and not is_ricochet(f) and f.travel >= hop_travel * r)
    after = slice(i_d, None)
    escaped = bool(np.any((np.abs(x[after] - x[i_d]) >= escape_distance * r) & (d[after] <= escape_depth * r)))
    v_rest = rest_froude * np.sqrt(gravity * r)
    at_rest = bool(track.speed[-1] <= v_rest and abs(track.spin[-1]) * r <= v_rest)
    final_offset = abs(float(x[-1] - x[i_d]))

    if ricochet:
        label = RICOCHET
    elif escaped:
        label = ROLL_OUT_RICOCHET if n_hops else ROLL_OUT
    elif not at_rest:
        label = UNRESOLVED
    elif final_offset <= basin_distance * r:
        label = FULL_STOP
    else:
        label = FULL_STOP_ROLL_OUT
    return ImpactClass(
        label=label,
        first_contact=i0,
        deepest=i_d,
        escaped=escaped,
        at_rest=at_rest,
        flights=tuple(flights),
        n_hops=int(n_hops),
        longest_flight=max((f.travel for f in flights), default=0.0),
        final_offset=final_offset,
        max_depth=max(0.0, float(d[i0:].max())),
        impact_x=float(x[i0]),
    )
