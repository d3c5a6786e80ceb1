"""A fleet's worth of work on a cluster: the same calls as one robot's,
mapped over many on ``dask.distributed`` workers (or here, in order, without
a client). Results come back in the order given and equal the serial run's:
every random draw is seeded from its item, never from the worker.

    from dask.distributed import Client, LocalCluster
    import duckiebot as db
    from duckiebot import fleet

    with Client(LocalCluster(n_workers=4)) as client:
        # A course's robots: one calibration per pair of logs.
        cals = fleet.calibrate_logs([("a/encoders.csv", "a/truth.csv"), ...], client=client)
        # How well least squares recovers 1000 imperfect robots.
        study = fleet.monte_carlo_calibration(db.Robot(), 1000, client=client)

Robots, calibrations and logs pickle (a Robot as its parameters, every
digit kept), so they travel to the workers and back.
"""

from __future__ import annotations

import functools
from typing import Any, Callable, Dict, Iterable, List, Sequence, Tuple

import numpy as np

from . import Robot, calibrate, simulate

__all__ = ["map_runs", "calibrate_logs", "imperfect_robot", "monte_carlo_calibration"]


def map_runs(fn: Callable[..., Any], items: Iterable[Any], *, client=None, **kwargs) -> List[Any]:
    """``[fn(item, **kwargs) for item in items]``, on ``client``'s workers
    when given (a ``dask.distributed.Client``), in order. ``fn`` travels by
    pickle (dask uses cloudpickle, so a notebook's function works too); the
    workers need duckiebot installed."""
    items = list(items)
    if client is None:
        return [fn(item, **kwargs) for item in items]
    # (The arguments travel bound to fn: Client.map keeps keywords such as
    # `key`, `retries` or `pure` for itself.)
    futures = client.map(functools.partial(fn, **kwargs), items, pure=False)
    return client.gather(futures)


def _calibrate_pair(pair: Tuple[Any, Any], **kwargs) -> calibrate.Calibration:
    encoders, truth = pair
    return calibrate.least_squares(encoders, truth, **kwargs)


def calibrate_logs(pairs: Sequence[Tuple[Any, Any]], *, client=None, **kwargs) -> List[calibrate.Calibration]:
    """Least squares (:func:`duckiebot.calibrate.least_squares`, its keyword
    arguments) for each ``(encoders, truth)`` pair of paths or arrays."""
    return map_runs(_calibrate_pair, pairs, client=client, **kwargs)


def imperfect_robot(nominal: Robot, seed: int, radius_spread: float = 0.01, baseline_spread: float = 0.02) -> Robot:
    """``nominal`` with each wheel radius and the baseline drawn around
    their values (relative standard deviations), from ``seed``."""
    rng = np.random.default_rng(seed)
    r = nominal.copy()
    r.wheel_radius_left = nominal.wheel_radius_left * (1.0 + radius_spread * rng.standard_normal())
    r.wheel_radius_right = nominal.wheel_radius_right * (1.0 + radius_spread * rng.standard_normal())
    r.baseline = nominal.baseline * (1.0 + baseline_spread * rng.standard_normal())
    return r


def _one_trial(seed: int, nominal: Robot, scenario: str, radius_spread: float, baseline_spread: float) -> Dict[str, Any]:
    truth_robot = imperfect_robot(nominal, seed, radius_spread, baseline_spread)
    run = simulate(truth_robot, scenario, seed=seed, quadrature=True)
    enc, tr = run["encoders"], run["truth"]
    cal = calibrate.least_squares(
        {"t": enc["t"], "wheel": enc["wheel"], "ticks": enc["ticks"]},
        {"t": tr["t"], "x": tr["x"], "y": tr["y"], "theta": tr["theta"]},
        robot=nominal,
        time_offset=0.0,
    )
    out = {"seed": seed}
    for key, true in (
        ("wheel_radius_left", truth_robot.wheel_radius_left),
        ("wheel_radius_right", truth_robot.wheel_radius_right),
        ("baseline", truth_robot.baseline),
    ):
        e = cal[key]
        out[key] = {"true": true, "value": e.value, "stderr": e.stderr}
    return out


def monte_carlo_calibration(
    nominal: Robot,
    trials: int,
    *,
    scenario: str = "square-ccw",
    radius_spread: float = 0.01,
    baseline_spread: float = 0.02,
    first_seed: int = 0,
    client=None,
) -> List[Dict[str, Any]]:
    """How well least squares recovers imperfect robots: for each seed,
    draws a robot around ``nominal`` (:func:`imperfect_robot`), simulates
    ``scenario`` with it (quadrature encoders), calibrates the nominal robot
    against the run's truth, and gives each estimate beside the true value
    with its standard error."""
    seeds = range(first_seed, first_seed + trials)
    return map_runs(
        _one_trial, seeds, client=client, nominal=nominal, scenario=scenario,
        radius_spread=radius_spread, baseline_spread=baseline_spread,
    )
