"""Impact classes on synthetic tracks, on both sides of every threshold; the Froude number."""

import numpy as np
import pytest

from dfem.analysis import classify_impact, froude_number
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
    assert c.label == FULL_STOP
    assert c.at_rest and not c.escaped
    assert c.max_depth == pytest.approx(0.5 * r)
    assert c.impact_x == pytest.approx(0.0)
    assert c.final_offset == pytest.approx(0.3 * r)


@pytest.mark.parametrize("offset, label", [(0.99, FULL_STOP), (1.01, FULL_STOP_ROLL_OUT)])
def test_basin_edge(dive, synth, r, offset, label):
    # Comes to rest CLASS_BASIN_DISTANCE (1 r) from the deepest point: either side of it.
    assert D.CLASS_BASIN_DISTANCE == 1.0
    t = dive().to((X_D + offset) * r, centre_y(r, 0.3 * r), 0.02, True).stay(0.05).build()
    assert classify(t, synth).label == label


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


def rolling(b, r, hop_travel=None, hop_at=3.0, contact_in_hop=False):
    """Climb out of the crater and roll along the surface to x_d + 8 r, optionally with a hop."""
    b.to((X_D + 1.5) * r, centre_y(r, 0.0), 0.02, True)
    if hop_travel is None:
        b.to((X_D + 8.0) * r, centre_y(r, 0.0), 0.05, True)
    else:
        b.to((X_D + hop_at) * r, centre_y(r, 0.0), 0.01, True)
        b.to((X_D + hop_at + hop_travel) * r, centre_y(r, -0.05 * r), 0.01, contact_in_hop)
        b.to((X_D + 8.0) * r, centre_y(r, 0.0), 0.05, True)
    return b


def test_roll_out_still_rolling_at_the_end(dive, synth, r):
    t = rolling(dive(), r).build(final_velocity=(0.3, 0.0))
    c = classify(t, synth)
    assert c.label == ROLL_OUT and not c.at_rest and c.n_hops == 0


@pytest.mark.parametrize("travel, label", [(0.49, ROLL_OUT), (0.51, ROLL_OUT_RICOCHET)])
def test_hop_length(dive, synth, r, travel, label):
    # A contact-free stretch of CLASS_HOP_TRAVEL (0.5 r) or more is a hop.
    t = rolling(dive(), r, hop_travel=travel).build()
    c = classify(t, synth)
    assert c.label == label
    assert c.n_hops == (label == ROLL_OUT_RICOCHET)
    assert c.longest_flight == pytest.approx(travel * r, rel=1e-9)


@pytest.mark.parametrize("travel, label", [(1.99, ROLL_OUT_RICOCHET), (2.01, RICOCHET)])
def test_ricochet_flight_length(dive, synth, r, travel, label):
    # A flight of CLASS_RICOCHET_TRAVEL (2 r) or more is a ricochet even if it lands again.
    t = rolling(dive(), r, hop_travel=travel, hop_at=2.0).build()
    assert classify(t, synth).label == label


@pytest.mark.parametrize("clearance, label", [(0.99, ROLL_OUT_RICOCHET), (1.01, RICOCHET)])
def test_open_flight_clearance(dive, synth, r, clearance, label):
    # Airborne at the end of the record, 1.5 r downrange of take-off: a ricochet if the
    # bottom is CLASS_RICOCHET_CLEARANCE (1 r) or more above the surface.
    b = dive().to((X_D + 1.0) * r, centre_y(r, 0.0), 0.02, True)
    b.to((X_D + 2.5) * r, centre_y(r, -clearance * r), 0.01, False)
    t = b.build()
    c = classify(t, synth)
    assert c.label == label
    assert c.flights[-1].open
    assert c.flights[-1].clearance_end == pytest.approx(clearance * r)


@pytest.mark.parametrize("factor, label", [(0.99, FULL_STOP), (1.01, UNRESOLVED)])
def test_rest_speed(dive, synth, r, factor, label):
    # At rest: |v| <= CLASS_REST_FROUDE sqrt(g r) at the last sample.
    v_rest = D.CLASS_REST_FROUDE * np.sqrt(synth.G * r)
    t = dive().stay(0.05).build(final_velocity=(factor * v_rest, 0.0))
    assert classify(t, synth).label == label


@pytest.mark.parametrize("factor, label", [(0.99, FULL_STOP), (1.01, UNRESOLVED)])
def test_rest_spin(dive, synth, r, factor, label):
    # ... and |omega| r below the same speed (still rocking otherwise).
    v_rest = D.CLASS_REST_FROUDE * np.sqrt(synth.G * r)
    t = dive().stay(0.05).build(final_spin=factor * v_rest / r)
    assert classify(t, synth).label == label


def test_no_contact(synth, r):
    b = synth.TrackBuilder(radius=r).start(-5 * r, 4 * r).to(5 * r, 4 * r, 0.02, False)
    c = classify(b.build(), synth)
    assert c.label == NO_CONTACT and c.first_contact == -1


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
