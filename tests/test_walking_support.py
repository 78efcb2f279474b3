"""Support polygons (`walking.support`): convex hull, the polygon of each support state and the
signed distance of a ZMP outside it, on hand-made cases with known answers."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.spatial import ConvexHull

from mahru_gym.walking.footsteps import Footstep, sole_corners
from mahru_gym.walking.phase import Support
from mahru_gym.walking.support import convex_hull, signed_distance_outside, support_polygon

LENGTH, WIDTH = 0.22, 0.12
SQUARE = np.array([[0.0, 0.0], [1.0, 0.0], [1.0, 1.0], [0.0, 1.0]])  # CCW unit square


def area(poly):
    """Shoelace area: > 0 for a counter-clockwise polygon."""
    x, y = poly[:, 0], poly[:, 1]
    return 0.5 * float(np.dot(x, np.roll(y, -1)) - np.dot(y, np.roll(x, -1)))


def same_cycle(a, b, atol=1e-12):
    """Whether polygon `a` lists the vertices of `b` in the same cyclic order."""
    if a.shape != b.shape:
        return False
    return any(np.allclose(np.roll(a, k, axis=0), b, atol=atol) for k in range(len(a)))


def test_hull_drops_interior_duplicate_and_collinear_points_and_is_ccw():
    """Mutation caught (seen failing): `cross(...) <= 0` -> `< 0` (collinear edge points kept)."""
    rng = np.random.default_rng(0)
    inner = rng.uniform(0.05, 0.95, (30, 2))
    on_edges = np.array([[0.5, 0.0], [1.0, 0.25], [1.0, 0.75], [0.3, 1.0], [0.0, 0.5]])
    pts = np.vstack([inner, SQUARE, SQUARE[::-1], on_edges])[rng.permutation(43)]
    hull = convex_hull(pts)
    assert same_cycle(hull, SQUARE)
    assert area(hull) == pytest.approx(1.0, abs=1e-12)


def test_hull_of_random_points_matches_scipy():
    """Same vertex set and area as Qhull; counter-clockwise; every point inside or on it.

    Mutation caught (seen failing): the upper chain built in the same direction as the lower one
    (`for p in pts` instead of `pts[::-1]`)."""
    rng = np.random.default_rng(1)
    for _ in range(20):
        pts = rng.normal(size=(rng.integers(3, 40), 2))
        hull = convex_hull(pts)
        ref = ConvexHull(pts)
        assert same_cycle(hull, pts[ref.vertices])  # Qhull's 2-D vertices are CCW as well
        assert area(hull) == pytest.approx(ref.volume, rel=1e-12)
        assert max(signed_distance_outside(p, hull) for p in pts) <= 1e-12


def test_hull_of_fewer_than_three_distinct_points_is_the_points():
    np.testing.assert_array_equal(convex_hull(np.array([[1.0, 2.0], [1.0, 2.0]])), [[1.0, 2.0]])
    two = convex_hull(np.array([[1.0, 0.0], [0.0, 0.0], [1.0, 0.0]]))
    np.testing.assert_array_equal(two, [[0.0, 0.0], [1.0, 0.0]])


def test_single_support_polygon_is_the_stance_sole():
    """Mutation caught (seen failing): LEFT and RIGHT support swapped in `support_polygon`."""
    left = Footstep("left", 0.3, 0.09, 0.2)
    right = Footstep("right", 0.1, -0.09, -0.1)
    np.testing.assert_array_equal(
        support_polygon(left, right, Support.LEFT, LENGTH, WIDTH), sole_corners(left, LENGTH, WIDTH)
    )
    np.testing.assert_array_equal(
        support_polygon(left, right, Support.RIGHT, LENGTH, WIDTH),
        sole_corners(right, LENGTH, WIDTH),
    )
    poly = support_polygon(left, right, Support.LEFT, LENGTH, WIDTH)
    assert area(poly) == pytest.approx(LENGTH * WIDTH, rel=1e-12)  # CCW, the sole's area
    assert signed_distance_outside(left.xy, poly) == pytest.approx(-WIDTH / 2, abs=1e-12)
    assert signed_distance_outside(right.xy, poly) > 0.1


def test_double_support_polygon_is_the_hull_of_both_soles():
    # side by side: one rectangle from the outer edges, inner corners dropped (collinear)
    left, right = Footstep("left", 0.0, 0.09, 0.0), Footstep("right", 0.0, -0.09, 0.0)
    poly = support_polygon(left, right, Support.DOUBLE, LENGTH, WIDTH)
    hl, hy = LENGTH / 2, 0.09 + WIDTH / 2
    assert same_cycle(poly, np.array([[-hl, -hy], [hl, -hy], [hl, hy], [-hl, hy]]))
    assert signed_distance_outside(np.zeros(2), poly) == pytest.approx(-hl, abs=1e-12)
    # one foot ahead by (dx, dy): a hexagon, the sole swept along the offset between the feet,
    # of area L W + L |dy| + W |dx|
    dx, dy = 0.2, -0.18
    right = Footstep("right", dx, 0.09 + dy, 0.0)
    poly = support_polygon(left, right, Support.DOUBLE, LENGTH, WIDTH)
    assert len(poly) == 6
    assert area(poly) == pytest.approx(LENGTH * WIDTH + LENGTH * -dy + WIDTH * dx, rel=1e-12)
    corners = np.vstack([sole_corners(left, LENGTH, WIDTH), sole_corners(right, LENGTH, WIDTH)])
    assert max(signed_distance_outside(p, poly) for p in corners) <= 1e-12
    # the midpoint of the feet is inside; a point beyond the back of the rear sole is not
    assert signed_distance_outside(np.array([0.1, 0.0]), poly) < 0
    assert signed_distance_outside(np.array([-hl - 0.05, 0.09]), poly) == pytest.approx(0.05)


def test_signed_distance_inside_is_minus_the_depth_to_the_nearest_edge():
    """Mutations caught (seen failing): `side.max()` -> `side.min()` (deepest, not nearest);
    the edge normals pointing inwards (`[-e_y, e_x]`: inside points come out positive)."""
    assert signed_distance_outside(np.array([0.5, 0.5]), SQUARE) == pytest.approx(-0.5)
    assert signed_distance_outside(np.array([0.2, 0.6]), SQUARE) == pytest.approx(-0.2)
    assert signed_distance_outside(np.array([0.7, 0.9]), SQUARE) == pytest.approx(-0.1)
    # on an edge and at a corner: zero
    assert signed_distance_outside(np.array([1.0, 0.3]), SQUARE) == pytest.approx(0.0, abs=1e-15)
    assert signed_distance_outside(np.array([0.0, 0.0]), SQUARE) == pytest.approx(0.0, abs=1e-15)


def test_signed_distance_outside_is_the_euclidean_distance_to_the_polygon():
    """Beside an edge: the perpendicular distance; beyond a corner: the distance to the corner.

    Mutation caught (seen failing): the segment parameter not clipped to [0, 1] (the distance to
    the edge's line instead of the edge)."""
    assert signed_distance_outside(np.array([1.3, 0.5]), SQUARE) == pytest.approx(0.3)
    assert signed_distance_outside(np.array([0.5, -0.2]), SQUARE) == pytest.approx(0.2)
    assert signed_distance_outside(np.array([1.3, 1.4]), SQUARE) == pytest.approx(0.5)  # 3-4-5
    assert signed_distance_outside(np.array([-0.6, -0.8]), SQUARE) == pytest.approx(1.0)


@pytest.mark.parametrize("yaw", [0.0, 0.7, -2.4, math.pi])
def test_signed_distance_is_invariant_under_rotating_the_sole(yaw):
    """A sole turned by `yaw`: points given in the sole frame have the same signed distance.

    Mutations caught (seen failing): inward edge normals; `side.min()`; unclipped segment
    parameter."""
    fs = Footstep("left", 0.4, -0.2, yaw)
    poly = sole_corners(fs, LENGTH, WIDTH)
    c, s = math.cos(yaw), math.sin(yaw)
    hl, hw = LENGTH / 2, WIDTH / 2
    cases = [  # (point in the sole frame, signed distance)
        ((0.0, 0.0), -hw),
        ((hl - 0.01, 0.0), -0.01),
        ((0.0, hw + 0.03), 0.03),
        ((-hl - 0.04, 0.0), 0.04),
        ((hl + 0.03, -hw - 0.04), 0.05),
    ]
    for (u, w), dist in cases:
        p = fs.xy + np.array([c * u - s * w, s * u + c * w])
        assert signed_distance_outside(p, poly) == pytest.approx(dist, abs=1e-12)


@pytest.mark.parametrize("support", [Support.LEFT, Support.RIGHT, Support.DOUBLE])
def test_float_support_distance_equals_the_polygon_functions(support):
    """The env's per-step `support_distance` equals `signed_distance_outside` of
    `support_polygon`, inside and outside, for random feet (yaw up to a half turn).

    Mutations caught (seen failing): `max(du, dv)` -> `min(du, dv)` inside the rectangle; the
    outward normal's sign flipped in the double-support hull; the cached hull keyed by the sole
    size only (not the feet)."""
    from mahru_gym.walking.support import support_distance

    rng = np.random.default_rng(7)
    for _ in range(300):
        left = (*rng.uniform(-0.3, 0.3, 2), rng.uniform(-math.pi, math.pi))
        right = (
            left[0] + rng.uniform(-0.3, 0.3),
            left[1] - rng.uniform(0.1, 0.3),
            left[2] + rng.uniform(-0.5, 0.5),
        )
        point = rng.uniform(-0.5, 0.5, 2) * rng.choice([0.1, 1.0]) + np.array(left[:2])
        poly = support_polygon(
            Footstep("left", *left), Footstep("right", *right), support, LENGTH, WIDTH
        )
        ref = signed_distance_outside(point, poly)
        got = support_distance(tuple(point), left, right, support, LENGTH, WIDTH)
        assert got == pytest.approx(ref, abs=1e-12)
