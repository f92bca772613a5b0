"""The run figures (formation_planner.plotting): legends, labels that fit, and the GIF's stated speed."""

from __future__ import annotations

import math

import matplotlib.pyplot as plt
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from PIL import Image

from formation_planner.plotting import (
    RunView,
    animate,
    animation_figure,
    animation_frames,
    place_labels,
    speed_label,
    trajectory_figure,
)
from formation_planner.ros.settings import REPO_ROOT
from formation_planner.scenario import Arena, load_scenario

SCEN = load_scenario(REPO_ROOT / "config" / "scenarios" / "seed_4.yaml")


def seed_view(duration: float = 3.0, dt: float = 0.05) -> RunView:
    """The seed's robots driving straight from their starts towards their goals."""
    t = np.arange(0.0, duration + 1e-9, dt)
    f = (t / duration)[None, :, None]
    starts = SCEN.starts[:, None, :]
    goals = np.concatenate([SCEN.goals, SCEN.starts[:, 2:]], axis=1)[:, None, :]
    states = starts + f * (goals - starts)
    return RunView(
        title="seed_4 - test",
        ids=SCEN.ids,
        radii=SCEN.radii,
        goals=SCEN.goals,
        arena=SCEN.arena,
        obstacles=SCEN.obstacles,
        times=t,
        states=states,
        leader=SCEN.formation.leader,
    )


def test_a_short_run_plays_in_real_time_and_a_long_one_at_a_stated_whole_speed_up():
    times, speed = animation_frames(0.0, 20.9, fps=10, max_frames=300)
    assert speed == 1 and len(times) == 210 and times[-1] == 20.9
    assert np.allclose(np.diff(times[:-1]), 0.1)
    times, speed = animation_frames(5.0, 65.0, fps=10, max_frames=300)
    assert speed == 3 and len(times) <= 300 and np.allclose(np.diff(times), 0.3) and times[0] == 5.0
    assert speed_label(1) == "real time" and speed_label(3) == "3x real time"


@settings(max_examples=300, deadline=None)
@given(
    st.floats(0.0, 1e4, allow_nan=False),
    st.floats(0.0, 500.0, allow_nan=False),
    st.integers(1, 30),
    st.integers(3, 400),
)
def test_frames_fit_and_their_spacing_is_the_stated_speed(t0, span, fps, max_frames):
    times, speed = animation_frames(t0, t0 + span, fps, max_frames)
    assert len(times) <= max_frames and times[0] == t0 and times[-1] == pytest.approx(t0 + span, abs=1e-6)
    assert np.all(np.diff(times) > 0)
    if len(times) > 2:
        assert np.allclose(np.diff(times[:-1]), speed / fps)
    if speed > 1:  # one step slower would not fit: count its frames here
        step = (speed - 1) / fps
        n = math.floor(span / step + 1e-9) + 1
        n += 1 if span - (n - 1) * step > 1e-6 * max(1.0, step) else 0
        assert n > max_frames


def test_the_gif_has_the_frames_and_frame_time_of_real_time(tmp_path):
    v = seed_view(duration=3.0)
    path = animate(v, tmp_path / "a.gif", fps=10)
    with Image.open(path) as im:
        assert im.n_frames == 31
        durations = []
        for k in range(im.n_frames):
            im.seek(k)
            durations.append(im.info["duration"])
        first = np.asarray(im.convert("RGB")).copy()
    assert set(durations) == {100}  # 10 frames per second of the run: real time
    assert first.std() > 10  # something was drawn


def _texts(fig) -> list:
    """The figure's texts with content, tick labels left out (matplotlib places those itself)."""
    ticks = {id(t) for ax in fig.axes for t in [*ax.get_xticklabels(), *ax.get_yticklabels()]}
    found = fig.findobj(match=lambda a: hasattr(a, "get_text") and hasattr(a, "get_window_extent"))
    return [t for t in found if t.get_text().strip() and t.get_visible() and id(t) not in ticks]


def test_the_trajectory_figure_names_every_robot_and_no_label_is_cut_or_covered():
    v = seed_view()
    fig = trajectory_figure(v)
    try:
        fig.canvas.draw()
        renderer = fig.canvas.get_renderer()
        legend_labels = [t.get_text() for t in fig.legends[0].get_texts()]
        assert {"jetbot1 (leader)", "jetbot2", "jetbot3"} <= set(legend_labels)
        fig_box = fig.bbox
        main_ax, colorbar_ax = fig.axes[0], fig.axes[1]
        robot_labels = []
        for t in _texts(fig):
            b = t.get_window_extent(renderer)
            assert b.x0 >= fig_box.x0 - 1 and b.x1 <= fig_box.x1 + 1, t.get_text()
            assert b.y0 >= fig_box.y0 - 1 and b.y1 <= fig_box.y1 + 1, t.get_text()
            if t.axes is main_ax and t.get_text().startswith("jetbot"):
                robot_labels.append((t.get_text(), b))
                cb = colorbar_ax.get_window_extent(renderer)
                assert b.x1 <= cb.x0 or b.x0 >= cb.x1 or b.y1 <= cb.y0 or b.y0 >= cb.y1, t.get_text()
                ax_box = main_ax.get_window_extent(renderer)
                assert ax_box.x0 <= b.x0 and b.x1 <= ax_box.x1, f"{t.get_text()} sticks out of the plot"
        assert sorted(n for n, _ in robot_labels) == ["jetbot1 (leader)", "jetbot2", "jetbot3"]
        for i in range(len(robot_labels)):
            for j in range(i + 1, len(robot_labels)):
                assert not robot_labels[i][1].overlaps(robot_labels[j][1]), (
                    robot_labels[i][0],
                    robot_labels[j][0],
                )
    finally:
        plt.close(fig)


def test_the_animation_states_its_speed_and_names_the_robots():
    v = seed_view(duration=40.0, dt=0.1)
    times, speed = animation_frames(0.0, 40.0, fps=10, max_frames=150)
    fig, draw = animation_figure(v, times, speed)
    try:
        drawn = {t.get_text() for t in draw(len(times) // 2) if hasattr(t, "get_text")}
        assert {"jetbot1", "jetbot2", "jetbot3"} <= drawn
        texts = {t.get_text() for t in _texts(fig)}
        assert "3x real time" in texts
        assert {"jetbot1 (leader)", "jetbot2", "jetbot3", "current plan"} <= {
            t.get_text() for t in fig.legends[0].get_texts()
        }
    finally:
        plt.close(fig)


@settings(max_examples=200, deadline=None)
@given(st.lists(st.tuples(st.floats(-3.0, 3.0), st.floats(-1.2, 1.2)), min_size=1, max_size=6))
def test_labels_of_robots_apart_never_overlap_and_stay_in_the_arena(points):
    arena = Arena(-3.5, 3.5, -1.5, 1.5)
    w, h = 0.5, 0.12
    pts = np.array(points)
    apart = all(
        abs(pts[i, 0] - pts[j, 0]) > 2 * w + 0.5 or abs(pts[i, 1] - pts[j, 1]) > 2 * h + 0.5
        for i in range(len(pts))
        for j in range(i + 1, len(pts))
    )
    if not apart:
        return
    centres = place_labels(pts, np.full(len(pts), 0.08), [(w, h)] * len(pts), arena)
    boxes = [(x - w / 2, y - h / 2, x + w / 2, y + h / 2) for x, y in centres]
    for i, b in enumerate(boxes):
        assert arena.x_min - 1e-9 <= b[0] and b[2] <= arena.x_max + 1e-9
        assert arena.y_min - 1e-9 <= b[1] and b[3] <= arena.y_max + 1e-9
        for c in boxes[i + 1 :]:
            assert min(b[2], c[2]) <= max(b[0], c[0]) or min(b[3], c[3]) <= max(b[1], c[1])
