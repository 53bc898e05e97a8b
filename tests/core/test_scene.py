import re

import numpy as np
import pytest

from pedsimkit.core.scene import PedestrianSpec, RobotSpec, Scene
from pedsimkit.errors import ScenarioError


def square(x0=1.0, y0=1.0, side=1.0):
    return np.array([[x0, y0], [x0 + side, y0], [x0 + side, y0 + side], [x0, y0 + side]])


def test_clockwise_polygon_is_stored_counter_clockwise():
    scene = Scene(polygons=[square()[::-1].copy()], pedestrians=[PedestrianSpec((5, 5), (6, 6), "static")])
    scene.validate("s.yaml")
    poly = scene.polygons[0]
    area = 0.5 * np.sum(poly[:, 0] * np.roll(poly[:, 1], -1) - np.roll(poly[:, 0], -1) * poly[:, 1])
    assert area > 0


@pytest.mark.parametrize(
    ("poly", "message"),
    [
        ([[0, 0], [1, 0]], "at least 3 vertices"),
        ([[0, 0], [1, 0], [2, 0]], "zero area"),
        ([[0, 0], [2, 0], [1, 0.5], [2, 2], [0, 2]], "not convex"),
        ([[0, 0], [1, 0], [1, 0], [0, 1]], "coincide"),
    ],
)
def test_bad_polygons_name_the_obstacle(poly, message):
    scene = Scene(polygons=[np.array(poly, float)])
    with pytest.raises(ScenarioError, match=re.escape("s.yaml: obstacles[0]: ") + ".*" + message):
        scene.validate("s.yaml")


def test_start_inside_obstacle_is_rejected():
    scene = Scene(polygons=[square()], pedestrians=[PedestrianSpec((1.5, 1.5), (5, 5), "static")])
    with pytest.raises(
        ScenarioError, match=re.escape("s.yaml: pedestrians[0].position: the start (1.5, 1.5) overlaps obstacles[0]")
    ):
        scene.validate("s.yaml")


def test_overlapping_starts_are_rejected():
    scene = Scene(
        pedestrians=[PedestrianSpec((0, 0), (5, 5), "static")],
        robots=[RobotSpec((0.2, 0.0), (4, 4))],
    )
    with pytest.raises(ScenarioError, match=re.escape("s.yaml: robots[0].position: the start overlaps pedestrians[0]")):
        scene.validate("s.yaml")


def test_start_outside_bounds_is_rejected():
    scene = Scene(bounds=(0, 0, 5, 5), robots=[RobotSpec((0.1, 2.0), (4, 4))])
    with pytest.raises(ScenarioError, match="overlaps the bounds"):
        scene.validate("s.yaml")
