"""Impact classes on synthetic tracks, on both sides of every threshold; the Froude number."""

import dataclasses

import numpy as np
import pytest

from dfem.analysis import Track, classify_impact, froude_number
from dfem.analysis import defaults as D
from dfem.analysis.classify import (
    FULL_STOP,
    FULL_STOP_ROLL_OUT,
    NO_CONTACT,
    RICOCHET,
    ROLL_OUT,
    ROLL_OUT_RICOCHET,
    UNRESOLVED,
)


@pytest.fixture
def r(synth):
    return synth.RADIUS


@pytest.fixture
def dive(synth, r):
    """A builder at the deepest point: first contact at x = 0 with the bottom on the
    surface y = 0, then down to the bottom 0.5 r deep at x_d = 0.5 r (centre y = 0.5 r)."""

    def make():
        b = synth.TrackBuilder(radius=r)
        b.start(-5 * r, 4 * r).to(0.0, r, 0.01, contact=False).to(0.5 * r, 0.5 * r, 0.01, contact=True)
        return b

    return make


X_D = 0.5  # deepest centre x, in radii


def centre_y(r, depth):
    """Centre height for the disk bottom ``depth`` below the flat surface y = 0."""
    return r - depth


def classify(track, synth):
    return classify_impact(track, synth.flat_surface, gravity=synth.G)


def test_full_stop(dive, synth, r):
    t = dive().to((X_D + 0.3) * r, centre_y(r, 0.4 * r), 0.02, True).stay(0.05).build()
    c = classify(t, synth)
    assert c.label == FULL_STOP and c.provisional == FULL_STOP
    assert c.at_rest and not c.escaped
    assert c.max_depth == pytest.approx(0.5 * r)
    assert c.impact_x == pytest.approx(0.0)
    assert c.final_offset == pytest.approx(0.3 * r)
    assert c.travel == pytest.approx((X_D + 0.3) * r)
    assert "at rest in its crater" in c.reason


@pytest.mark.parametrize("travel, label", [(1.99, FULL_STOP), (2.01, FULL_STOP_ROLL_OUT)])
def test_where_it_rests_relative_to_its_first_contact(dive, synth, r, travel, label):
    # At rest, never out of the crater, CLASS_STOP_DISTANCE (2 r, a diameter) from the
    # first-contact centre x0 = 0: in the crater it dug on arrival, or beyond it.
    assert D.CLASS_STOP_DISTANCE == 2.0
    t = dive().to(travel * r, centre_y(r, 0.3 * r), 0.02, True).stay(0.05).build()
    assert classify(t, synth).label == label


def test_a_plough_deepest_at_its_end_is_not_a_full_stop(synth, r):
    # The 31 mm plough at 20 deg / 1 m/s: the bottom sinks steadily while the
    # disk travels 3.8 r, deepest where it stops. Where it rests (3.8 r > 2 r from where it
    # touched, never out of its trough) makes it full-stop/roll-out, not when its deepest came.
    b = synth.TrackBuilder(radius=r).start(-5 * r, 2 * r).to(0.0, r, 0.01, False)
    b.to(3.8 * r, centre_y(r, 0.6 * r), 0.04, True).stay(0.05)
    t = b.build()
    c = classify(t, synth)
    assert t.time[c.deepest] == pytest.approx(0.05)  # the end of the plough
    assert c.label == FULL_STOP_ROLL_OUT and not c.escaped and c.travel == pytest.approx(3.8 * r)


@pytest.mark.parametrize("offset, label", [(1.99, FULL_STOP_ROLL_OUT), (2.01, ROLL_OUT)])
def test_crater_exit_distance(dive, synth, r, offset, label):
    # Bottom back at the surface level, CLASS_ESCAPE_DISTANCE (2 r) from the deepest point.
    t = dive().to((X_D + offset) * r, centre_y(r, 0.0), 0.03, True).stay(0.05).build()
    c = classify(t, synth)
    assert c.label == label
    assert c.escaped == (label == ROLL_OUT)


@pytest.mark.parametrize("depth, label", [(0.24, ROLL_OUT), (0.26, FULL_STOP_ROLL_OUT)])
def test_crater_exit_depth(dive, synth, r, depth, label):
    # Far enough (3 r) but the bottom still CLASS_ESCAPE_DEPTH (0.25 r) below the surface, or not.
    t = dive().to((X_D + 3.0) * r, centre_y(r, depth * r), 0.03, True).stay(0.05).build()
    assert classify(t, synth).label == label


def test_out_of_the_crater_then_into_a_deeper_hole_is_still_a_roll_out(dive, synth, r):
    # Climbs out 3 r downrange, then sinks 0.8 r deep (deeper than the crater) and stops:
    # the crater exit is judged against the deepest point reached up to then.
    t = dive().to((X_D + 3.0) * r, centre_y(r, 0.0), 0.02, True).to((X_D + 3.5) * r, centre_y(r, 0.8 * r), 0.02, True)
    c = classify(t.stay(0.05).build(), synth)
    assert c.label == ROLL_OUT and c.escaped and c.max_depth == pytest.approx(0.8 * r)


def rolling(b, r, hop_travel=None, hop_at=3.0, contact_in_hop=False, hop_rise=0.05):
    """Climb out of the crater and roll along the surface to x_d + 8 r, optionally with a hop
    that rises ``hop_rise`` r at its middle and lands on the surface again."""
    b.to((X_D + 1.5) * r, centre_y(r, 0.0), 0.02, True)
    if hop_travel is None:
        b.to((X_D + 8.0) * r, centre_y(r, 0.0), 0.05, True)
    else:
        b.to((X_D + hop_at) * r, centre_y(r, 0.0), 0.01, True)
        b.to((X_D + hop_at + 0.5 * hop_travel) * r, centre_y(r, -hop_rise * r), 0.005, contact_in_hop)
        b.to((X_D + hop_at + hop_travel) * r, centre_y(r, 0.0), 0.005, contact_in_hop)
        b.to((X_D + 8.0) * r, centre_y(r, 0.0), 0.05, True)
    return b.stay(0.03)


def test_roll_out_at_rest(dive, synth, r):
    c = classify(rolling(dive(), r).build(), synth)
    assert c.label == ROLL_OUT and c.at_rest and c.n_hops == 0


def test_roll_out_still_rolling_at_the_end_is_unresolved(dive, synth, r):
    # Out of the crater but still rolling: it may still hop or take off; not a class yet.
    b = dive()
    b.to((X_D + 1.5) * r, centre_y(r, 0.0), 0.02, True).to((X_D + 8.0) * r, centre_y(r, 0.0), 0.05, True)
    c = classify(b.build(final_velocity=(0.3, 0.0)), synth)
    assert c.label == UNRESOLVED and c.provisional == ROLL_OUT and c.escaped and "still moving" in c.reason


def test_a_record_that_ends_when_the_disk_leaves_the_bin_is_final(dive, synth, r):
    b = dive()
    b.to((X_D + 1.5) * r, centre_y(r, 0.0), 0.02, True).to((X_D + 8.0) * r, centre_y(r, 0.0), 0.05, True)
    c = classify_impact(b.build(final_velocity=(0.3, 0.0)), synth.flat_surface, gravity=synth.G, left_bin=True)
    assert c.label == ROLL_OUT and "left the bin" in c.reason


@pytest.mark.parametrize("travel, label", [(0.49, ROLL_OUT), (0.51, ROLL_OUT_RICOCHET)])
def test_hop_length(dive, synth, r, travel, label):
    # A contact-free stretch of CLASS_HOP_TRAVEL (0.5 r) or more is a hop.
    t = rolling(dive(), r, hop_travel=travel).build()
    c = classify(t, synth)
    assert c.label == label
    assert c.n_hops == (label == ROLL_OUT_RICOCHET)
    assert c.longest_flight == pytest.approx(travel * r, rel=1e-9)


@pytest.mark.parametrize("rise, hops", [(0.019, 0), (0.021, 1)])
def test_a_hop_rises(dive, synth, r, rise, hops):
    # A flight of 1 r counts as a hop only if the centre rises CLASS_HOP_RISE (0.02 r) above take-off.
    assert D.CLASS_HOP_RISE == 0.02
    c = classify(rolling(dive(), r, hop_travel=1.0, hop_rise=rise).build(), synth)
    assert c.n_hops == hops and len(c.flights) == 1
    assert c.flights[0].rise == pytest.approx(rise * r, rel=1e-6)


def test_dropping_off_an_edge_is_not_a_hop(dive, synth, r):
    # Contact lost over 1 r while the disk only goes down (off a grain's edge): a flight, no hop.
    b = dive().to((X_D + 1.5) * r, centre_y(r, 0.0), 0.02, True).to((X_D + 3.0) * r, centre_y(r, 0.0), 0.01, True)
    b.to((X_D + 4.0) * r, centre_y(r, 0.1 * r), 0.01, False).to((X_D + 8.0) * r, centre_y(r, 0.1 * r), 0.05, True)
    c = classify(b.stay(0.03).build(), synth)
    assert c.label == ROLL_OUT and c.n_hops == 0 and len(c.flights) == 1 and c.flights[0].rise <= 0


def _with_gaps(track, gaps):
    """The track with ``in_contact`` false on each [start, start + length) of ``gaps``."""
    contact = track.in_contact.copy()
    for s, n in gaps:
        contact[s:s + n] = False
    return dataclasses.replace(track, in_contact=contact)


def _fast_roll(r, dt, n=400, speed=None):
    """Rolling along the flat surface y = 0 at `speed` (default: 0.6 r per sample), all in contact,
    one small bump of 0.1 r (a possible hop) between samples 200 and 210; then at rest."""
    v = 0.6 * r / dt if speed is None else speed
    t = np.arange(n) * dt
    x = v * np.minimum(t, t[n // 2 + 50])
    y = np.full(n, r)
    y[200:210] += 0.1 * r * np.sin(np.pi * (np.arange(10) + 1) / 11)
    vel = np.column_stack([np.gradient(x, t), np.zeros(n)])
    vel[n // 2 + 50:] = 0.0
    return Track(t, np.column_stack([x, y]), vel, np.zeros(n), np.ones(n, bool), np.zeros((n, 2)), r)


@pytest.mark.parametrize("length, hops", [(1, 0), (2, 0), (3, 1)])
def test_gaps_shorter_than_the_flight_samples_are_chatter(synth, r, length, hops):
    # A gap over the bump, travelling >= 0.5 r and rising: a hop only if it lasts
    # CLASS_FLIGHT_SAMPLES (3) samples or more; single-sample gaps are never hops.
    assert D.CLASS_FLIGHT_SAMPLES == 3
    dt = 1.0e-3
    t = _with_gaps(_fast_roll(r, dt), [(202, length)])
    c = classify_impact(t, synth.flat_surface, gravity=synth.G, rest_time=0.05)
    assert c.n_separations == 1 and len(c.flights) == hops and c.n_hops == hops


def test_the_flight_sample_count_is_a_parameter(synth, r):
    t = _with_gaps(_fast_roll(r, 1.0e-3), [(202, 2)])
    assert classify_impact(t, synth.flat_surface, gravity=synth.G, flight_samples=2, rest_time=0.05).n_hops == 1
    with pytest.raises(ValueError, match="flight_samples"):
        classify_impact(t, synth.flat_surface, gravity=synth.G, flight_samples=0)


def test_contact_chatter_while_ploughing_makes_no_flights(synth, r):
    # A plough whose contact flag is true in only a third of its samples (1- and 2-sample gaps).
    b = synth.TrackBuilder(radius=r).start(-5 * r, 2 * r).to(0.0, r, 0.01, False)
    t = b.to(1.5 * r, centre_y(r, 0.5 * r), 0.04, True).stay(0.05).build()
    i0 = int(np.argmax(t.in_contact))
    gaps = [(k, 1 if k % 4 == 0 else 2) for k in range(i0 + 1, i0 + 200, 3)]
    t = _with_gaps(t, gaps)
    c = classify(t, synth)
    assert 0.24 < t.in_contact[i0:i0 + 200].mean() < 0.45
    assert c.n_separations == len(gaps) and c.flights == () and c.n_hops == 0 and c.label == FULL_STOP


@pytest.mark.parametrize("travel, label", [(1.99, ROLL_OUT_RICOCHET), (2.01, RICOCHET)])
def test_ricochet_flight_length(dive, synth, r, travel, label):
    # A flight of CLASS_RICOCHET_TRAVEL (2 r) or more is a ricochet even if it lands again.
    t = rolling(dive(), r, hop_travel=travel, hop_at=2.0).build()
    assert classify(t, synth).label == label


@pytest.mark.parametrize("clearance, label", [(0.99, UNRESOLVED), (1.01, RICOCHET)])
def test_open_flight_clearance(dive, synth, r, clearance, label):
    # Airborne at the end of the record, 1.5 r downrange of take-off: a ricochet if the
    # bottom is CLASS_RICOCHET_CLEARANCE (1 r) or more above the surface; below that it may
    # still land: unresolved.
    b = dive().to((X_D + 1.0) * r, centre_y(r, 0.0), 0.02, True)
    b.to((X_D + 2.5) * r, centre_y(r, -clearance * r), 0.01, False)
    t = b.build()
    c = classify(t, synth)
    assert c.label == label
    assert c.flights[-1].open
    assert c.flights[-1].clearance_end == pytest.approx(clearance * r)
    if label == UNRESOLVED:
        assert "airborne" in c.reason and c.provisional == ROLL_OUT_RICOCHET  # out of its crater, a hop so far


@pytest.mark.parametrize("factor, label", [(0.99, FULL_STOP), (1.01, UNRESOLVED)])
def test_rest_speed(dive, synth, r, factor, label):
    # At rest: |v| <= CLASS_REST_FROUDE sqrt(g r) at the last sample.
    v_rest = D.CLASS_REST_FROUDE * np.sqrt(synth.G * r)
    t = dive().stay(0.05).build(final_velocity=(factor * v_rest, 0.0))
    c = classify(t, synth)
    assert c.label == label and c.provisional == FULL_STOP


@pytest.mark.parametrize("factor, label", [(0.99, FULL_STOP), (1.01, UNRESOLVED)])
def test_rest_spin(dive, synth, r, factor, label):
    # ... and |omega| r below the same speed (still rocking otherwise).
    v_rest = D.CLASS_REST_FROUDE * np.sqrt(synth.G * r)
    t = dive().stay(0.05).build(final_spin=factor * v_rest / r)
    assert classify(t, synth).label == label


@pytest.mark.parametrize("held, label", [(0.019, UNRESOLVED), (0.021, FULL_STOP)])
def test_rest_must_hold_for_the_rest_time(dive, synth, r, held, label):
    # Still for `held` s after moving 0.3 r at the end: at rest needs CLASS_REST_TIME (0.02 s)
    # (a disk turning round while rocking back into its trough is momentarily still).
    assert D.CLASS_REST_TIME == 0.02
    t = dive().to((X_D + 0.3) * r, centre_y(r, 0.4 * r), 0.02, True).stay(held).build()
    c = classify(t, synth)
    assert c.label == label
    if label == UNRESOLVED:
        assert "still moving in its crater" in c.reason


def test_no_contact(synth, r):
    b = synth.TrackBuilder(radius=r).start(-5 * r, 4 * r).to(5 * r, 4 * r, 0.02, False)
    c = classify(b.build(), synth)
    assert c.label == UNRESOLVED and c.provisional == NO_CONTACT and c.first_contact == -1 and "no contact" in c.reason
    c = classify_impact(b.build(), synth.flat_surface, gravity=synth.G, left_bin=True)
    assert c.label == NO_CONTACT


def test_short_bounces_inside_the_crater_are_not_hops(dive, synth, r):
    # Contact lost twice over 0.3 r inside the crater, then at rest in the basin.
    b = dive().to((X_D + 0.3) * r, centre_y(r, 0.45 * r), 0.01, False).to((X_D + 0.5) * r, centre_y(r, 0.4 * r),
                                                                            0.01, True)
    t = b.to((X_D + 0.2) * r, centre_y(r, 0.45 * r), 0.01, False).stay(0.05, True).build()
    c = classify(t, synth)
    assert c.label == FULL_STOP and len(c.flights) == 2 and c.n_hops == 0


def test_froude_number(synth):
    # v = sqrt(g r) is Froude 1; Fr scales as v and as 1 / sqrt(g r).
    r, g = synth.RADIUS, synth.G
    assert froude_number(np.sqrt(g * r), r, g) == pytest.approx(1.0)
    np.testing.assert_allclose(froude_number(np.array([1.0, 2.0]), r, g), np.array([1.0, 2.0]) / np.sqrt(g * r))
    assert froude_number(1.0, r, g / 4) == pytest.approx(2 * froude_number(1.0, r, g))


def test_the_papers_printed_froude_numbers_use_the_diameter(synth):
    # Paper Figs. 7-10: v = 2..10 m/s printed as Fr = 5.0 ... 24.9. These are
    # v / sqrt(g d) with d = 16.15 mm and g = 10 m/s^2 (to 0.6 %), not v / sqrt(g r)
    # (which would give 7.1 ... 35.5).
    speeds = np.arange(2.0, 11.0)
    printed = np.array([5.0, 7.5, 9.9, 12.4, 14.9, 17.4, 19.9, 22.4, 24.9])
    np.testing.assert_allclose(froude_number(speeds, 2 * synth.RADIUS, 10.0), printed, rtol=6e-3)
    assert froude_number(2.0, synth.RADIUS, 9.81) == pytest.approx(7.1, abs=0.05)
