"""Impact classes from the projectile track (paper sec. 2 and 3.1), and the Froude number.

The paper names three behaviours (after Wright et al. 2020) and two hybrids,
judged by eye. dfem turns them into rules on the track. Notation: r is the
projectile radius, g gravity, d(t) = h_pre(x_c) - (y_c - r) the depth of the
disk's bottom below the pre-impact surface under its centre (negative above),
i0 the first sample in contact and x0 the centre x there. All thresholds live
in :mod:`dfem.analysis.defaults` (``CLASS_*``), as multiples of r (lengths),
of sqrt(g r) (speeds) or in samples and seconds.

Separations and flights. A separation is a maximal run of samples after i0
with ``in_contact`` false. Only a separation of at least ``flight_samples``
samples (``CLASS_FLIGHT_SAMPLES``, 3) is a *flight*: one- and two-sample gaps
are contact chatter (a ploughing disk's contact flag flickers), never hops. A
flight's travel is |x_landing - x_takeoff|, from its first contact-free sample
to the first sample in contact again (both "first sample in the new state", so
the sampling lag cancels), or to the last sample if it never lands: an *open*
flight. Its rise is the highest centre height over the flight (landing sample
included) minus the centre height at the last contact sample before it.

- ricochet flight: travel >= ``CLASS_RICOCHET_TRAVEL`` r (2 r, one diameter),
  or an open flight whose bottom ends >= ``CLASS_RICOCHET_CLEARANCE`` r (1 r)
  above the pre-impact surface: "loses contact with the bed".
- hop: a flight that is not a ricochet flight, has landed, travelled
  >= ``CLASS_HOP_TRAVEL`` r (0.5 r, more than a grain) and risen
  >= ``CLASS_HOP_RISE`` r (0.02 r): "partially airborne". A disk that drops
  off a grain's edge onto the next does not rise, and does not hop.

Crater. "Left the crater" (escaped): at some sample the centre is at least
``CLASS_ESCAPE_DISTANCE`` r (2 r) horizontally from the deepest point reached
*up to then* while its bottom is no deeper than ``CLASS_ESCAPE_DEPTH`` r
(0.25 r) below the pre-impact surface: it climbed out of the hole it made, and
moved on. (Up to then, so a disk that later falls into a deeper hole has still
left its crater; and one that ploughs, deepest at the end, never has.)

Rest. "At rest": over the last ``rest_time`` s of the track (``CLASS_REST_TIME``,
0.02 s, the impact run's default ``run.rest_time``) every sample has |v| and
|omega| r <= ``CLASS_REST_FROUDE`` sqrt(g r) (0.05 sqrt(g r), 14 mm/s for the
paper's disk), and the track holds that long after the first contact.

Where it rests. Full stop versus roll-out is decided by where the disk rests
relative to where it dug its crater, not by when its deepest point came: it
stopped in the crater it dug on arrival if its final centre is within
``CLASS_STOP_DISTANCE`` r (2 r, one diameter) of x0.

Classes, first match wins:

1. ``ricochet``            - a ricochet flight;
2. ``roll-out/ricochet``   - left the crater, with at least one hop, and at rest
                             or out of the bin at the end;
3. ``roll-out``            - left the crater, no hop, at rest or out of the bin;
4. ``full-stop``           - at rest, not out of the crater, within 2 r of x0;
5. ``full-stop/roll-out``  - at rest, never out of the crater, but more than
                             2 r from x0 (ploughed or rolled on in its trough);
6. ``no-contact``          - never touched the bed, and left the bin.

Anything else is ``unresolved``: the record ended before the class was decided
(still moving, or airborne in a flight that is not yet a ricochet, or not yet
at the bed). :attr:`ImpactClass.reason` says why, and
:attr:`ImpactClass.provisional` the class the motion so far points to; an
unresolved run is never counted as a class. Pass ``left_bin=True`` when the
record ended because the disk left the bin: its motion then is final (and it
has left its crater).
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
    "flights",
    "froude_number",
    "CLASSES",
    "RESOLVED_CLASSES",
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
#: The labels that are a class (all but ``unresolved``).
RESOLVED_CLASSES = tuple(c for c in CLASSES if c != UNRESOLVED)


def froude_number(speed, radius, gravity=defaults.GRAVITY):
    """Froude number v / sqrt(g r) (paper sec. 2), dimensionless.

    speed : m/s; radius : m (the length scale); gravity : m/s^2. Arrays broadcast.
    Note: the Froude numbers printed in the paper's figures (2 m/s -> 5.0, 10 m/s
    -> 24.9) are v / sqrt(g L) with L the *diameter*, 16.15 mm, and g = 10 m/s^2;
    pass ``radius=2 * r`` to reproduce that convention.
    """
    return np.asarray(speed, dtype=float) / np.sqrt(np.asarray(gravity, dtype=float) * np.asarray(radius, dtype=float))


class Flight(NamedTuple):
    """One contact-free run of the track of at least ``flight_samples`` samples.

    start, stop : sample indices, [start, stop) contact-free; travel : m;
    open : bool, still airborne at the last sample; clearance_end : m, bottom
    above the pre-impact surface at the last sample (open flights, else NaN);
    rise : m, highest centre height over the flight minus that at take-off.
    """

    start: int
    stop: int
    travel: float
    open: bool
    clearance_end: float
    rise: float = float("nan")


class ImpactClass(NamedTuple):
    """Result of :func:`classify_impact`.

    label : one of CLASSES. first_contact, deepest : int sample indices (-1 if
    no contact). escaped : bool, left the crater. at_rest : bool. flights :
    tuple of Flight. n_hops : int. longest_flight : float, m. final_offset :
    float, m, |x_end - x_d|, x_d the centre x at the deepest sample. max_depth :
    float, m, max d after the first contact with the centre over the bed (the
    transient crater depth). impact_x : float, m, centre x at first contact (x0).
    reason : str, why the label (for ``unresolved``: what is missing).
    provisional : str, the class the motion so far points to (the label itself
    when resolved). travel : float, m, x_end - x0. n_separations : int,
    contact-free runs after first contact, chatter included.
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
    reason: str = ""
    provisional: str = ""
    travel: float = float("nan")
    n_separations: int = 0


def _separations(in_contact, i0):
    """[start, stop) of every contact-free run after sample i0."""
    free = ~np.asarray(in_contact, dtype=bool)
    free[: i0 + 1] = False
    edges = np.diff(np.concatenate([[0], free.astype(np.int8), [0]]))
    return list(zip(np.nonzero(edges == 1)[0].tolist(), np.nonzero(edges == -1)[0].tolist()))


def flights(track, surface, flight_samples=defaults.CLASS_FLIGHT_SAMPLES):
    """The flights of `track` after its first contact (rules in the module doc).

    track : Track. surface : pre-impact surface (as for :func:`classify_impact`).
    flight_samples : int >= 1, shortest contact-free run that is a flight.
    Returns a list of Flight (empty without contact).
    """
    contact = np.nonzero(track.in_contact)[0]
    if contact.size == 0:
        return []
    return _flights(track, penetration(track, surface), int(contact[0]), flight_samples)[0]


def _flights(track, d, i0, flight_samples):
    if not (isinstance(flight_samples, (int, np.integer)) and flight_samples >= 1):
        raise ValueError(f"flight_samples = {flight_samples!r}: must be an integer >= 1 (samples)")
    x, y = track.position[:, 0], track.position[:, 1]
    n = x.size
    seps = _separations(track.in_contact, i0)
    out = []
    for s, e in seps:
        if e - s < flight_samples:
            continue  # chatter
        is_open = e == n
        land = n - 1 if is_open else e
        travel = abs(float(x[land] - x[s]))
        rise = float(y[s:land + 1].max() - y[s - 1])
        out.append(Flight(int(s), int(e), travel, bool(is_open), float(-d[n - 1]) if is_open else float("nan"), rise))
    return out, len(seps)


def _escaped(x, d, i0, r, escape_distance, escape_depth):
    """Whether, at some sample, the centre is escape_distance r from the deepest point so far with
    the bottom at most escape_depth r deep."""
    dd = d[i0:]
    deepest_so_far = np.maximum.accumulate(dd)
    # index of the running maximum: where dd reaches its running max, carried forward
    at_max = np.where(dd >= deepest_so_far, np.arange(dd.size), 0)
    idx = np.maximum.accumulate(at_max)
    x_deep = x[i0:][idx]
    return bool(np.any((np.abs(x[i0:] - x_deep) >= escape_distance * r) & (dd <= escape_depth * r)))


def classify_impact(track, surface, gravity=defaults.GRAVITY,
                    hop_travel=defaults.CLASS_HOP_TRAVEL,
                    ricochet_travel=defaults.CLASS_RICOCHET_TRAVEL,
                    ricochet_clearance=defaults.CLASS_RICOCHET_CLEARANCE,
                    escape_distance=defaults.CLASS_ESCAPE_DISTANCE,
                    escape_depth=defaults.CLASS_ESCAPE_DEPTH,
                    stop_distance=defaults.CLASS_STOP_DISTANCE,
                    rest_froude=defaults.CLASS_REST_FROUDE,
                    flight_samples=defaults.CLASS_FLIGHT_SAMPLES,
                    hop_rise=defaults.CLASS_HOP_RISE,
                    rest_time=defaults.CLASS_REST_TIME,
                    left_bin=False, bed_x=None):
    """Classify one impact from its track (rules and thresholds in the module doc).

    track : Track. surface : pre-impact surface height, SurfaceProfile,
        callable h(x) or (x, y) arrays, metres. gravity : m/s^2.
    Length thresholds are multiples of the radius, speeds of sqrt(g r);
    flight_samples : samples; rest_time : s, how long the rest must hold at the
    end of the track. left_bin : the record ended because the disk left the bin.
    bed_x : (x_lo, x_hi), metres, where the bed is (the bin's width): the crater depth
    (``max_depth``) counts only samples with the centre over it (default: every sample).
    Returns ImpactClass; ``label == "unresolved"`` (with ``reason``) when the
    record ended before the class was decided.
    """
    r = track.radius
    d = penetration(track, surface)
    x = track.position[:, 0]
    t = track.time
    contact = np.nonzero(track.in_contact)[0]
    if contact.size == 0:
        if left_bin:
            return ImpactClass(NO_CONTACT, -1, -1, False, False, (), 0, 0.0, float("nan"), 0.0, float("nan"),
                               "left the bin without touching the bed", NO_CONTACT)
        return ImpactClass(UNRESOLVED, -1, -1, False, False, (), 0, 0.0, float("nan"), 0.0, float("nan"),
                           f"no contact with the bed yet at the end of the track (t = {t[-1]:.4g} s, bottom "
                           f"{-d[-1] / r:.3g} r above the surface)", NO_CONTACT)
    i0 = int(contact[0])
    i_d = i0 + int(np.argmax(d[i0:]))
    fl, n_sep = _flights(track, d, i0, flight_samples)

    def is_ricochet(f):
        return f.travel >= ricochet_travel * r or (f.open and f.clearance_end >= ricochet_clearance * r)

    ricochets = [f for f in fl if is_ricochet(f)]
    hops = [f for f in fl if not f.open and not is_ricochet(f) and f.travel >= hop_travel * r and f.rise >= hop_rise * r]
    n_hops = len(hops)
    airborne = [f for f in fl if f.open and not is_ricochet(f)]
    escaped = left_bin or _escaped(x, d, i0, r, escape_distance, escape_depth)
    v_rest = rest_froude * np.sqrt(gravity * r)
    tail = t >= t[-1] - rest_time
    held = t[-1] - t[i0] >= rest_time
    at_rest = bool(held and np.all(track.speed[tail] <= v_rest) and np.all(np.abs(track.spin[tail]) * r <= v_rest))
    final_offset = abs(float(x[-1] - x[i_d]))
    travel = float(x[-1] - x[i0])
    resolved = at_rest or left_bin
    speed_end = float(track.speed[-1])

    if ricochets:
        f = ricochets[0]
        how = (f"travel {f.travel / r:.3g} r >= {ricochet_travel:g} r" if f.travel >= ricochet_travel * r
               else f"airborne at the end, bottom {f.clearance_end / r:.3g} r >= {ricochet_clearance:g} r above the surface")
        label, reason, provisional = RICOCHET, f"ricochet flight from t = {t[f.start]:.4g} s ({how})", RICOCHET
    elif airborne and not left_bin:
        f = airborne[0]
        provisional = ROLL_OUT_RICOCHET if escaped else RICOCHET
        label, reason = UNRESOLVED, (
            f"airborne at the end of the track since t = {t[f.start]:.4g} s (travel {f.travel / r:.3g} r < "
            f"{ricochet_travel:g} r, bottom {f.clearance_end / r:.3g} r < {ricochet_clearance:g} r above the surface): "
            "a ricochet, a hop or a landing")
    elif escaped:
        provisional = ROLL_OUT_RICOCHET if n_hops else ROLL_OUT
        if resolved:
            label = provisional
            reason = (f"left the crater with {n_hops} hop(s), " if n_hops else "left the crater without a hop, ") + \
                     ("then left the bin" if left_bin else f"at rest {travel / r:.3g} r from the first contact")
        else:
            label, reason = UNRESOLVED, (
                f"left the crater but still moving at the end of the track (|v| = {speed_end:.3g} m/s, rest below "
                f"{v_rest:.3g} m/s for {rest_time:g} s): {ROLL_OUT} or {ROLL_OUT_RICOCHET} or a late ricochet")
    else:
        provisional = FULL_STOP if abs(travel) <= stop_distance * r else FULL_STOP_ROLL_OUT
        if at_rest:
            label = provisional
            reason = (f"at rest in its crater, {abs(travel) / r:.3g} r <= {stop_distance:g} r from the first contact"
                      if label == FULL_STOP else
                      f"at rest {abs(travel) / r:.3g} r > {stop_distance:g} r from the first contact without leaving its "
                      "crater (ploughed or rolled on in its trough)")
        else:
            label, reason = UNRESOLVED, (
                f"still moving in its crater at the end of the track (|v| = {speed_end:.3g} m/s, "
                f"|omega| r = {abs(track.spin[-1]) * r:.3g} m/s; at rest needs both below {v_rest:.3g} m/s for "
                f"{rest_time:g} s)")
    return ImpactClass(
        label=label,
        first_contact=i0,
        deepest=i_d,
        escaped=bool(escaped),
        at_rest=at_rest,
        flights=tuple(fl),
        n_hops=int(n_hops),
        longest_flight=max((f.travel for f in fl), default=0.0),
        final_offset=final_offset,
        max_depth=max(0.0, float(penetration(track, surface, bed_x)[i0:].max())),
        impact_x=float(x[i0]),
        reason=reason,
        provisional=provisional,
        travel=travel,
        n_separations=int(n_sep),
    )
