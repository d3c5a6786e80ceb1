"""Calibrations (MODEL.md §9, §9.7), as ``duckiebot calibrate`` runs them.

Each returns a :class:`Calibration`: the estimates with their standard
errors, the calibrated :class:`~duckiebot.Robot`, the residual before and
after, and notes. Logs are file paths (CSV, bag, MCAP) or arrays: a dict
(or :class:`~duckiebot.Log`) with ``t`` in seconds and ``left, right``
(paired counts) or ``wheel, ticks`` (one row per message); a truth ``t, x,
y[, theta]``; an IMU ``t, gyro_z``. What reading a file warns about (a
bag's damaged index read around, stamps left out, an encoder's resolution)
is issued as :class:`UserWarning`, as the command prints it; a long
reading stops at Ctrl-C.
"""

from __future__ import annotations

import os
from dataclasses import dataclass, field
from typing import Any, Dict, List, Optional, Tuple

from . import _duckiebot as _db
from . import _pair
from ._duckiebot import Robot

__all__ = ["Calibration", "Estimate", "least_squares", "gyro", "umbmark", "motor", "two_step", "gain_trim"]


@dataclass(frozen=True)
class Estimate:
    """One estimated quantity: its value, standard error (None where the
    method gives none) and unit (SI)."""

    value: float
    stderr: Optional[float]
    unit: str


@dataclass
class Calibration:
    """What a calibration found."""

    method: str
    estimates: Dict[str, Estimate]
    robot: Robot
    residual: Optional[Tuple[float, float]] = None
    residual_unit: str = ""
    notes: List[str] = field(default_factory=list)
    set_aside: List[Dict[str, Any]] = field(default_factory=list)
    #: The result's document, as ``duckiebot calibrate --json`` prints it
    #: (docs/RESULTS.md; ``robot`` here a :class:`~duckiebot.Robot`).
    document: Dict[str, Any] = field(default_factory=dict, repr=False, compare=False)

    def __getitem__(self, key: str) -> Estimate:
        return self.estimates[key]

    @staticmethod
    def _of(d: Dict[str, Any]) -> "Calibration":
        r = d["residual"]
        return Calibration(
            method=d["method"],
            estimates={k: Estimate(**v) for k, v in d["estimates"].items()},
            robot=d["robot"],
            residual=None if r is None else (r["before"], r["after"]),
            residual_unit="" if r is None else r["unit"],
            notes=d["notes"],
            set_aside=d["set_aside"],
            document=d,
        )


def _log(x: Any, what: str):
    """A path as text, or a dict of columns."""
    from . import Log

    if isinstance(x, (str, bytes, os.PathLike)):
        return os.fsdecode(os.fspath(x))
    if isinstance(x, Log):
        return dict(x.encoders) if what == "encoders" else getattr(x, what)
    if isinstance(x, dict):
        return x
    raise TypeError(f"{what} must be a path, a dict of arrays or a duckiebot.Log, got {type(x).__name__}")


def _robot(robot: Optional[Robot]) -> Robot:
    from . import _robot as r

    return r(robot)


def least_squares(
    encoders: Any,
    truth: Any,
    *,
    robot: Optional[Robot] = None,
    time_offset: Optional[float] = None,
    max_offset: float = _db.DEFAULTS["max_offset"],
    marker: Optional[Tuple[float, float]] = None,
    travel: float = _db.DEFAULTS["travel"],
    turn: float = _db.DEFAULTS["turn"],
    max_window: float = _db.DEFAULTS["max_window"],
    time_unit: str = "auto",
) -> Calibration:
    """R_l, R_r and 2L (and the tracked point's offset and the clock offset,
    unless given) by weighted least squares against a ground truth over
    windows of ``travel`` m or ``turn`` rad (at most ``max_window`` s),
    slip set aside (MODEL.md §9.2). ``time_offset`` is truth time − encoder
    time, s."""
    t = truth.truth if hasattr(truth, "truth") and not isinstance(truth, dict) else truth
    return Calibration._of(
        _db.least_squares_calibration(
            _log(encoders, "encoders"), _log(t, "truth"), _robot(robot),
            time_offset=None if time_offset is None else float(time_offset), max_offset=float(max_offset),
            marker=_pair("marker", marker), travel=float(travel), turn=float(turn), max_window=float(max_window),
            time_unit=time_unit,
        )
    )


def gyro(encoders: Any, imu: Any, *, robot: Optional[Robot] = None, baseline: bool = False, time_unit: str = "auto") -> Calibration:
    """The gyro's bias, scale error and mounting sign, from windows at rest
    and turning (MODEL.md §9.7); with ``baseline=True``, the baseline from
    the gyro's turn instead."""
    i = imu.imu if hasattr(imu, "imu") and not isinstance(imu, dict) else imu
    return Calibration._of(_db.gyro_calibration(_log(encoders, "encoders"), _log(i, "imu"), _robot(robot), baseline=baseline, time_unit=time_unit))


def umbmark(directions, x, y, side: float, *, robot: Optional[Robot] = None) -> Calibration:
    """UMBmark (Borenstein & Feng; MODEL.md §9.1): the return errors ``x,
    y`` (m) of runs around a square of ``side`` m, each "cw" or "ccw"."""
    directions, x, y = list(directions), list(x), list(y)
    if not directions:
        raise ValueError("umbmark needs the return errors of at least one run each way")
    if len(x) != len(directions) or len(y) != len(directions):
        raise ValueError(f"directions, x and y differ in length ({len(directions)}, {len(x)}, {len(y)})")
    for i, d in enumerate(directions):
        if d not in ("cw", "ccw"):
            raise ValueError(f"runs:{i}: direction {d!r} is neither 'cw' nor 'ccw'")
    from . import _floats

    xs, ys = _floats("x", x), _floats("y", y)
    return Calibration._of(_db.umbmark_calibration(directions, [float(v) for v in xs], [float(v) for v in ys], float(side), _robot(robot)))


def motor(path, *, robot: Optional[Robot] = None, voltage: bool = False, time_unit: str = "auto") -> Calibration:
    """The motor's steady slope and offset, time constant and dead band from
    a step-response log ``t,command,speed`` or ``t,command,ticks``
    (MODEL.md §9.4)."""
    return Calibration._of(_db.motor_calibration(os.fspath(path), _robot(robot), voltage=voltage, time_unit=time_unit))


def two_step(straight: Any, spin: Any, distance: float, angle: float, *, drift: Optional[float] = None, robot: Optional[Robot] = None, time_unit: str = "auto") -> Calibration:
    """The two experiments (MODEL.md §9): the encoder log of a straight run
    of a measured ``distance`` m (ending ``drift`` m to the left, when
    measured), and of a spin in place of a measured ``angle`` rad."""
    return Calibration._of(_db.two_step_calibration(_log(straight, "encoders"), _log(spin, "encoders"), float(distance), float(angle), _robot(robot), drift=None if drift is None else float(drift), time_unit=time_unit))


def gain_trim(speed: float, duration: float, x: float, y: float, *, robot: Optional[Robot] = None) -> Calibration:
    """Duckietown's gain and trim from one straight run commanded at
    ``speed`` m/s for ``duration`` s that ended ``x`` m ahead and ``y`` m to
    the left (MODEL.md §9)."""
    return Calibration._of(_db.gain_trim_calibration(float(speed), float(duration), float(x), float(y), _robot(robot)))
