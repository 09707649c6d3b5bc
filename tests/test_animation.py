"""`quadcosim animate` and the run figures of rotors and sensors: files that exist, frames that show the pose
at their time (checked on the pixels), and the body's geometry from the plant's own rotation."""

from __future__ import annotations

import math

import numpy as np
import pytest
from PIL import Image

from fmus.core.parameters import QuadrotorParameters
from fmus.core.plant import Forcing, body_to_earth, derivatives, initial_state, plant_model
from orchestrator import simulate
from orchestrator.outputs.animation import BODY_COLOUR, Flight, Renderer, body_points, frame_times

from .conftest import REPO
from .helpers import Sandbox

RED = np.array([int(BODY_COLOUR[i:i + 2], 16) for i in (1, 3, 5)])


def test_the_rotation_is_the_plants_thrust_direction_and_the_rotors_sit_on_the_arms():
    c = plant_model(QuadrotorParameters())
    rng = np.random.default_rng(3)
    for phi, theta, psi in rng.uniform(-1.2, 1.2, size=(20, 3)):
        x = initial_state()[:6] + (phi, theta, psi) + (0.0, 0.0, 0.0)
        d = derivatives(x, Forcing(u1=c.m, u2=0.0, u3=0.0, u4=0.0, Omega_d=0.0), c)
        thrust = np.array(d[3:6]) + [0.0, 0.0, c.g]  # acceleration per unit thrust/mass: R e3
        R = np.array(body_to_earth(phi, theta, psi))
        assert np.allclose(R[:, 2], thrust, atol=1e-12) and np.allclose(R @ R.T, np.eye(3), atol=1e-12)
    rotors = body_points(np.zeros(3), np.zeros(3), 0.23)
    assert np.allclose(rotors, [[0.23, 0, 0], [0, -0.23, 0], [-0.23, 0, 0], [0, 0.23, 0]])
    rolled = body_points(np.zeros(3), np.array([math.radians(30), 0.0, 0.0]), 1.0)
    assert rolled[3][2] == pytest.approx(0.5) and rolled[1][2] == pytest.approx(-0.5)  # the left rotor rises


def _red_near(image: np.ndarray, col: int, row: int, radius: int = 4) -> bool:
    window = image[max(row - radius, 0):row + radius + 1, max(col - radius, 0):col + radius + 1].astype(int)
    return bool((np.abs(window - RED).sum(axis=-1) < 90).any())


def test_an_animation_has_its_frames_and_its_first_frame_shows_the_start_pose(built, tmp_path):
    box = Sandbox(tmp_path)
    assert box.run("run", "--stop-time", "4", "--out", "out", "--quiet", "--no-plots").code == 0
    done = box.run("animate", "out", "--seconds", "2", "--fps", "10", "--no-mp4")
    assert done.code == 0 and "out/flight.gif" in done.out, done.text[-2000:]
    assert done.leftovers == []
    gif = Image.open(box.out / "flight.gif")
    r = simulate(stop_time=4.0)
    flight = Flight.of(r.data)
    shown = frame_times(flight.t, 10.0, 4.0 / 2)
    assert gif.n_frames == len(shown) == 21 and shown[0] == 0 and shown[-1] == len(flight.t) - 1
    renderer = Renderer(flight)
    first = renderer.draw(0)
    start = renderer.pixel(flight.position[0])
    end = renderer.pixel(flight.position[-1])
    assert math.dist(start, end) > 40  # far apart on the image
    gif.seek(0)
    frame0 = np.asarray(gif.convert("RGB"))
    assert frame0.shape == first.shape
    assert _red_near(frame0, *start) and not _red_near(frame0, *end)  # the body is at the start, nowhere else
    gif.seek(gif.n_frames - 1)
    last = np.asarray(gif.convert("RGB"))
    assert _red_near(last, *end) and not _red_near(last, *start)
    assert np.mean(np.abs(frame0.astype(int) - first.astype(int))) < 6  # the GIF holds what was drawn


def test_animate_refuses_what_it_cannot_draw(built, tmp_path, reference_fmus):
    box = Sandbox(tmp_path)
    box.run("animate", "out").refused(2, "no results.csv or results.parquet here")
    from .helpers import system_of

    ssd = system_of(tmp_path / "ball.ssd", {"Ball": reference_fmus["BouncingBall"]}, stop_time=0.5)
    assert box.run("run", str(ssd), "--out", "out", "--quiet", "--no-plots").code == 0
    box.run("animate", "out").refused(2, "nothing to animate")


def test_the_realistic_run_draws_rotor_speeds_and_measured_against_true(built, tmp_path):
    box = Sandbox(tmp_path)
    done = box.run("run", str(REPO / "ssp" / "Realistic.ssd"), "--stop-time", "1", "--out", "out", "--quiet")
    assert done.code == 0, done.text[-2000:]
    for name in ("rotors.png", "measurements.png"):
        pixels = np.asarray(Image.open(box.out / name).convert("RGB"))
        assert pixels.shape[1] > 800 and (pixels < 128).any(axis=-1).mean() > 0.01, name  # drawn, not blank
    plain = box.run("run", "--stop-time", "1", "--out", "out/plain", "--quiet")
    assert (box.out / "plain" / "rotors.png").exists() and not (box.out / "plain" / "measurements.png").exists()
    assert plain.code == 0
