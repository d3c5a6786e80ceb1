"""The drop-in for duckietown-world's DB18 dynamics against duckietown-world
itself (duckietown-world-daffy 6.4.3, in its own venv with numpy 1.23:
scripts/pyenv.sh makes it), step for step to 1e-9, and at least 80 times
faster per integrate call."""

import logging
import time

import numpy as np
import pytest

dtw = pytest.importorskip("duckietown_world")  # (before geometry: it turns contracts off)
logging.disable(logging.CRITICAL)
# (geometry 2.1.5 warns about numpy 1.23's ragged arrays on every call.)
pytestmark = pytest.mark.filterwarnings("ignore::DeprecationWarning")
import geometry as geo  # noqa: E402
from duckietown_world.world_duckietown.pwm_dynamics import PWMCommands, get_DB18_nominal  # noqa: E402

import duckiebot.gym as dbgym  # noqa: E402


def commands(kind, k):
    if kind == "vary":
        return 0.5 + 0.6 * np.sin(0.1 * k), 0.5 + 0.6 * np.cos(0.13 * k)
    if kind == "steps":
        return (0.8, 1.4) if k < 100 else ((-0.3, 0.6) if k < 200 else (0.2, 0.2))
    return -0.9 + 0.003 * k, 0.4 - 0.0017 * k


@pytest.mark.parametrize("kind", ["vary", "steps", "ramp"])
@pytest.mark.parametrize("dt,delay", [(1 / 30, 0.15), (0.01, 0.15), (1 / 30, 0.0), (0.05, 0.1)])
def test_db18_dynamics_equal_duckietown_worlds_step_for_step(kind, dt, delay):
    q0 = geo.SE2_from_translation_angle(np.array([0.3, -1.2]), 2.5)
    v0 = geo.se2_from_linear_angular(np.array([0.2, 0.0]), -0.4)
    theirs = get_DB18_nominal(delay=delay).initialize(c0=(q0, v0), t0=1.0)
    ours = dbgym.get_DB18_nominal(delay=delay).initialize(c0=(q0, v0), t0=1.0)
    worst, travelled, last = 0.0, 0.0, (0.3, -1.2)
    for k in range(600):
        left, right = commands(kind, k)
        theirs = theirs.integrate(dt, PWMCommands(motor_left=left, motor_right=right))
        ours = ours.integrate(dt, dbgym.PWMCommands(motor_left=left, motor_right=right))
        (qa, va), (qb, vb) = theirs.TSE2_from_state(), ours.TSE2_from_state()
        worst = max(worst, np.max(np.abs(qa - qb)), np.max(np.abs(va - vb)))
        assert worst < 1e-9, (k, qa, qb, va, vb)
        travelled += np.hypot(qa[0, 2] - last[0], qa[1, 2] - last[1])
        last = (qa[0, 2], qa[1, 2])
    # The run went somewhere, turning: a real comparison.
    assert travelled > 0.3 and abs(va[1, 0]) + abs(va[0, 2]) > 0


def test_db18_dynamics_are_at_least_80_times_faster_than_duckietown_worlds():
    q0, v0 = np.eye(3), np.zeros((3, 3))

    def per_call(factory, make_cmd, n):
        s = factory.initialize(c0=(q0, v0), t0=0)
        cmd = make_cmd(0.5, 0.6)
        t = time.perf_counter()
        for _ in range(n):
            s = s.integrate(1 / 30, cmd)
            s.TSE2_from_state()
        return (time.perf_counter() - t) / n

    theirs = min(per_call(get_DB18_nominal(0.15), lambda l, r: PWMCommands(motor_left=l, motor_right=r), 300) for _ in range(3))
    ours = min(per_call(dbgym.get_DB18_nominal(0.15), lambda l, r: dbgym.PWMCommands(motor_left=l, motor_right=r), 3000) for _ in range(3))
    print(f"duckietown-world {theirs * 1e6:.1f} µs, duckiebot {ours * 1e6:.2f} µs per integrate + TSE2_from_state: {theirs / ours:.0f}x")
    assert ours < 10e-6 and theirs / ours > 80, (theirs, ours)

