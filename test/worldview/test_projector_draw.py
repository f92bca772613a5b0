"""Projector frames: each thing is drawn where the homography puts its floor position; robots are
masked; the full-screen window shows the frame it is given (pygame on SDL's dummy video driver)."""

from __future__ import annotations

import numpy as np
import pytest

from floor_projector.draw import FloorStyle, render_floor
from floor_projector.exceptions import DisplayError
from floor_projector.homography import FloorHomography
from formation_msgs_py.markers import robot_colour
from formation_planner.scene import MarkerAction, WorldModel

from .projector_testlib import make_projector

ARENA = ((-3.5, -1.5), (3.5, -1.5), (3.5, 1.5), (-3.5, 1.5), (-3.5, -1.5))
BOX = ((-0.5, -0.5), (0.5, -0.5), (0.5, 0.3), (-0.5, 0.3), (-0.5, -0.5))


def world(robot_at=(-2.0, 0.0)):
    w = WorldModel(["jetbot1", "jetbot2"])
    w.add_marker_topic("/formation/markers")
    w.add_marker_topic("/formation/obstacles", obstacles_only=True)
    w.on_markers(
        "/formation/markers",
        [
            MarkerAction("add", "arena", 0, "line_strip", ARENA),
            MarkerAction("add", "obstacles", 0, "line_strip", BOX),
            MarkerAction("add", "goals", 1, "cylinder", position=(2.0, 0.5, 0.0), scale=(0.2, 0.2, 0.01)),
            MarkerAction("add", "labels", 1, "text", position=(2.0, 0.5, 0.0), text="jetbot2"),
        ],
        0.0,
    )
    w.on_markers(
        "/formation/obstacles",
        [MarkerAction("add", "person", 1, "cylinder", position=(1.5, -1.0, 0.0), scale=(0.5, 0.5, 1.7))],
        0.0,
    )
    w.on_pose("jetbot1", *robot_at, 0.0, 0.0)
    w.on_plan("jetbot1", [robot_at, (-1.0, 0.8), (1.0, 0.8), (2.0, 0.5)], 0.0)
    return w.snapshot(0.1)


@pytest.fixture(scope="module")
def hom():
    p = make_projector()
    return FloorHomography(p.floor_to_projector(), 1920, 1080)


def px(img, hom, xy):
    uv, ok = hom.to_projector([xy])
    assert ok.all()
    u, v = np.round(uv[0]).astype(int)
    return tuple(int(c) for c in img[v, u])


def test_things_are_drawn_where_the_homography_puts_them(hom):
    s = FloorStyle()
    f = render_floor(world(), hom, s)
    img = f.image
    assert f.skipped == 0
    assert px(img, hom, (0.0, -0.1)) == s.obstacle_fill  # inside the box
    assert px(img, hom, (1.5, -1.0)) == s.obstacle_fill  # inside the person's disc (obstacle topic)
    assert px(img, hom, (0.0, 0.8)) == tuple(round(255 * c) for c in robot_colour(0)[2::-1])  # jetbot1's plan
    assert px(img, hom, (0.0, 1.2)) == (0, 0, 0)  # nothing there: no light
    assert px(img, hom, (2.0 + 0.1, 0.5)) == tuple(
        round(255 * c) for c in robot_colour(1)[2::-1]
    )  # goal circle
    assert px(img, hom, (2.0, 0.43)) == (0, 0, 0)  # the slot is a circle, not a disc
    # the robot is masked although its plan starts under it
    assert px(img, hom, (-2.0, 0.0)) == (0, 0, 0)
    assert px(img, hom, (-1.5, 0.4)) != (0, 0, 0)  # its plan, outside the mask
    unmasked = render_floor(world(), hom, FloorStyle(mask_robots=False)).image
    assert px(unmasked, hom, (-2.0, 0.0)) != (0, 0, 0)
    # the label is written beside the goal, on the floor
    uv, _ = hom.to_projector([[2.13, 0.46], [2.6, 0.54]])
    (u0, v0), (u1, v1) = np.round(uv).astype(int)
    label = img[min(v0, v1) : max(v0, v1), min(u0, u1) : max(u0, u1)]
    assert (label.max(axis=2) > 100).mean() > 0.05


def test_moving_the_obstacle_moves_it_in_the_frame(hom):
    s = FloorStyle()
    a = render_floor(world(), hom, s).image
    w = world()
    from dataclasses import replace

    moved = replace(
        w, obstacles=tuple(replace(o, centre=(-1.5, -1.0)) if o.is_disc else o for o in w.obstacles)
    )
    b = render_floor(moved, hom, s).image
    assert px(a, hom, (1.5, -1.0)) == s.obstacle_fill and px(b, hom, (1.5, -1.0)) == (0, 0, 0)
    assert px(b, hom, (-1.5, -1.0)) == s.obstacle_fill


def test_a_mirrored_projector_draws_the_same_floor(hom):
    flip = np.array([[-1.0, 0, 1919], [0, 1, 0], [0, 0, 1]])  # u -> 1919 - u
    mirrored = FloorHomography(flip @ hom.matrix, 1920, 1080)
    a = render_floor(world(), hom).image
    b = render_floor(world(), mirrored).image
    diff = np.abs(a.astype(int) - b[:, ::-1].astype(int)).max(axis=2)
    assert (diff > 60).mean() < 0.002  # the same picture, mirrored (anti-aliasing aside)


def test_a_shape_beyond_the_horizon_is_counted_not_drawn(hom):
    # a homography whose horizon (w = 0) is the line x = 4 m
    h = FloorHomography([[100, 0, 960], [0, -100, 540], [-0.25, 0, 1.0]], 1920, 1080)
    w = world()
    from dataclasses import replace

    far = replace(w, arena=((3.0, 0.0), (5.0, 0.0), (5.0, 1.0)))
    f = render_floor(far, h)
    assert f.skipped == 1


def test_full_screen_window_shows_the_frame(monkeypatch):
    pytest.importorskip("pygame")
    monkeypatch.setenv("SDL_VIDEODRIVER", "dummy")
    from floor_projector.display import FullScreen, check_display

    with pytest.raises(DisplayError, match="display 0 is 1024x768 px but the homography is for a 1920x1080"):
        check_display(1920, 1080, 0)
    with pytest.raises(DisplayError, match="display 3 does not exist"):
        check_display(1024, 768, 3)
    check_display(1024, 768, 0)
    win = FullScreen(1024, 768, 0)
    try:
        p = make_projector(1024, 768)
        frame = render_floor(world(), FloorHomography(p.floor_to_projector(), 1024, 768)).image
        assert frame.shape == (768, 1024, 3)
        win.show(frame)
        assert np.array_equal(win.pixels(), frame)
        assert not win.closed
    finally:
        win.close()
