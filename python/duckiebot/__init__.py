"""duckiebot: a usable, fast and honest model of the Duckiebot.

The Rust library behind the ``duckiebot`` command, from Python: numpy
arrays in and out, the command's numbers and messages. Units are SI
(metres, radians, seconds) throughout; the equations are in the
repository's docs/MODEL.md.

    import duckiebot as db
    robot = db.Robot.preset("DB21M")              # or db.Robot.load("cal.toml")
    poses = db.odometry(t, left, right, robot=robot, method="exact")
    poses["t"], poses["x"], poses["y"], poses["theta"]
    log = db.read_log("run.bag")                  # .encoders, .commands, .truth, .imu

Bad input raises ``ValueError``, a file that cannot be read or written
``OSError``, with the command's message.
"""

from __future__ import annotations

import os
from dataclasses import dataclass, field
from typing import Any, Dict, List, Optional, Tuple, Union

import numpy as np

from . import _duckiebot as _db
from ._duckiebot import (
    INTEGRATORS,
    METHODS,
    MODELS,
    PAIRINGS,
    PRESETS,
    SCENARIOS,
    Robot,
    __version__,
)

__all__ = [
    "calibrate",
    "fleet",
    "Robot",
    "Log",
    "forward",
    "inverse",
    "duty_from_twist",
    "wheel_speeds_from_duty",
    "odometry",
    "compare",
    "plot",
    "read_log",
    "report",
    "simulate",
    "simulate_batch",
    "PRESETS",
    "METHODS",
    "PAIRINGS",
    "SCENARIOS",
    "MODELS",
    "INTEGRATORS",
    "MAX_WHEEL_SPEED",
    "__version__",
]



def __dir__():
    """The package's own names (not the modules it uses: np, os, typing)."""
    return sorted(__all__)


# The library's defaults, by keyword (one place for every front-end).
_D = _db.DEFAULTS

ArrayLike = Union[float, int, "np.ndarray", List[float], Tuple[float, ...]]

#: The largest wheel speed a change of count may need, rad/s (faster is a
#: counter reset or a corrupt message).
MAX_WHEEL_SPEED = _db.DEFAULTS["max_wheel_speed"]


def _robot(robot: Optional[Robot]) -> Robot:
    if robot is None:
        return Robot.preset("DB21M")
    if not isinstance(robot, Robot):
        raise TypeError(f"robot must be a duckiebot.Robot, got {type(robot).__name__}")
    return robot


def _plain(name: str, a: Any) -> np.ndarray:
    """`a` as a plain array, or ValueError: a masked array's hidden values and
    a complex array's imaginary parts would otherwise be taken or dropped
    without a word (numpy converts both). A masked array with nothing
    masked is its data. (The one rule of every array given, also for the
    columns of a dict, see calibrate.rs.)"""
    if isinstance(a, np.ma.MaskedArray):
        hidden = int(np.ma.count_masked(a))
        if hidden:
            first = int(np.flatnonzero(np.ma.getmaskarray(a))[0])
            raise ValueError(
                f"{name} has {hidden} masked value{'s' if hidden > 1 else ''} (the first at {first}): "
                "fill them (np.ma.filled) or leave them out (np.ma.compressed)"
            )
        a = np.ma.getdata(a)
    arr = np.asarray(a)
    if np.iscomplexobj(arr):
        raise ValueError(f"{name} is complex ({arr.dtype}): give real numbers")
    return arr


def _floats(name: str, a: Any) -> np.ndarray:
    """A one-dimensional contiguous float64 array, or ValueError."""
    if a is None:
        raise TypeError(f"{name} must be an array of numbers, got None")
    try:
        arr = np.asarray(_plain(name, a), dtype=np.float64)
    except (TypeError, ValueError) as e:
        raise ValueError(f"{name} must be numbers: {e}") from None
    if arr.ndim != 1:
        raise ValueError(f"{name} must be one-dimensional, got shape {arr.shape}")
    return np.ascontiguousarray(arr)


def _count(name: str, v: Any) -> int:
    """A whole number from 0 to 2^64 − 1, or ValueError naming the keyword."""
    if isinstance(v, bool) or not isinstance(v, (int, np.integer)) or not 0 <= v < 2**64:
        raise ValueError(f"{name}= takes a whole number from 0 to 2^64 - 1, got {v!r}")
    return int(v)


def _pair(name: str, v: Any) -> Optional[Tuple[float, float]]:
    """Two numbers (a tuple, a list or an array), None as None, or ValueError
    naming the keyword."""
    if v is None:
        return None
    try:
        if isinstance(v, (str, bytes)):
            raise TypeError
        a, b = v
        return (float(a), float(b))
    except (TypeError, ValueError):
        raise ValueError(f"{name}= takes two numbers, got {v!r}") from None


def _path(name: str, p: Any) -> str:
    """A file path as text, or TypeError."""
    try:
        p = os.fspath(p)
    except TypeError:
        raise TypeError(f"{name} must be a path (str or os.PathLike), got {type(p).__name__}") from None
    if isinstance(p, bytes):
        p = os.fsdecode(p)
    return p


def _ints(name: str, a: Any) -> np.ndarray:
    """A one-dimensional int64 array; floats only when they are whole."""
    arr = _plain(name, a)
    if arr.ndim != 1:
        raise ValueError(f"{name} must be one-dimensional, got shape {arr.shape}")
    if arr.dtype.kind in "iu":
        if arr.dtype.kind == "u" and arr.size and arr.max() > np.iinfo(np.int64).max:
            raise ValueError(f"{name}: a count beyond int64")
        return np.ascontiguousarray(arr, dtype=np.int64)
    if arr.dtype.kind == "f" or arr.dtype.kind == "b":
        f = arr.astype(np.float64)
        bad = ~np.isfinite(f) | (f != np.round(f)) | (f >= 2.0**63) | (f < -(2.0**63))
        if bad.any():
            i = int(np.argmax(bad))
            raise ValueError(f"arrays:{i}: field '{name}': {arr[i]} is not a whole count")
        return np.ascontiguousarray(f, dtype=np.int64)
    raise ValueError(f"{name} must be integer counts, got dtype {arr.dtype}")


def _wheels(a: Any) -> np.ndarray:
    """Wheels as 0 (left) and 1 (right), or by name, 'left' and 'right'
    (as a CSV log's `wheel` column has them)."""
    arr = np.asarray(a)
    if arr.dtype.kind in "USO":
        names = arr.astype(str)
        bad = (names != "left") & (names != "right")
        if bad.any():
            i = int(np.argmax(bad))
            raise ValueError(f"arrays:{i}: field 'wheel': expected 'left' or 'right', got {str(names[i])!r}")
        return (names == "right").astype(np.int64)
    return _ints("wheel", a)


def _pairwise(fn, robot: Optional[Robot], a: ArrayLike, b: ArrayLike, names: Tuple[str, str]):
    """fn over broadcast arrays; floats back for scalars."""
    x, y = np.broadcast_arrays(
        np.asarray(_plain(names[0], a), dtype=np.float64), np.asarray(_plain(names[1], b), dtype=np.float64)
    )
    shape = x.shape
    u, v = fn(_robot(robot), _floats(names[0], x.ravel()), _floats(names[1], y.ravel()))
    if shape == ():
        return float(u[0]), float(v[0])
    return u.reshape(shape), v.reshape(shape)


def forward(robot: Optional[Robot], wheel_speed_left: ArrayLike, wheel_speed_right: ArrayLike):
    """Wheel speeds (rad/s) to the body twist: ``(v, omega)`` in m/s and
    rad/s (MODEL.md §2). Arrays broadcast; scalars give floats."""
    return _pairwise(_db.forward, robot, wheel_speed_left, wheel_speed_right, ("wheel_speed_left", "wheel_speed_right"))


def inverse(robot: Optional[Robot], v: ArrayLike, omega: ArrayLike):
    """Body twist (m/s, rad/s) to wheel speeds ``(wheel_speed_left,
    wheel_speed_right)`` in rad/s (MODEL.md §2)."""
    return _pairwise(_db.inverse, robot, v, omega, ("v", "omega"))


def duty_from_twist(robot: Optional[Robot], v: ArrayLike, omega: ArrayLike):
    """Duckietown's kinematics node: body twist to the duty cycles sent
    ``(left, right)``, clamped to ±v_max, ±omega_max and ±limit as the node
    does (MODEL.md §8)."""
    return _pairwise(_db.duty_from_twist, robot, v, omega, ("v", "omega"))


def wheel_speeds_from_duty(robot: Optional[Robot], duty_left: ArrayLike, duty_right: ArrayLike):
    """Duty cycles to the wheel speeds (rad/s) Duckietown's mapping assumes
    they give (MODEL.md §8)."""
    return _pairwise(_db.wheel_speeds_from_duty, robot, duty_left, duty_right, ("duty_left", "duty_right"))


def odometry(
    t: Optional[ArrayLike] = None,
    left: Optional[ArrayLike] = None,
    right: Optional[ArrayLike] = None,
    *,
    robot: Optional[Robot] = None,
    method: str = _D["method"],
    covariance: Optional[Tuple[float, float]] = None,
    wheel: Optional[ArrayLike] = None,
    ticks: Optional[ArrayLike] = None,
    pairing: str = _D["pairing"],
    max_gap: float = _D["max_gap"],
    max_wheel_speed: float = _D["max_wheel_speed"],
    imu: Optional[Any] = None,
    fusion: str = _D["fusion"],
    as_frame: bool = False,
    t_ns: Optional[ArrayLike] = None,
):
    """Dead reckoning from encoder ticks (MODEL.md §3–§5), as ``duckiebot
    odometry`` computes it.

    Times are ``t`` (seconds, float) or ``t_ns`` (int64 nanoseconds, as a
    ROS header or ``Log``'s ``t_ns`` gives them): exact stamps, counted from
    the first by integers as the command counts them (epoch seconds in a
    float carry only about 0.24 µs); the result's ``t_ns`` is then given
    back beside ``t``.

    Either paired cumulative counts, both wheels read at each time:
    ``odometry(t, left, right, robot=...)``; or one row per encoder message:
    ``odometry(t, wheel=w, ticks=k, robot=...)`` with ``w`` 0 (left) or 1
    (right), or "left" and "right", paired by ``pairing`` ("interpolate" or "hold") across silences
    up to ``max_gap`` s. ``t`` in seconds, non-decreasing; counts wrap at the
    robot's ``counter_bits``.

    ``method`` is the pose step (one of ``METHODS``): "exact" (the arc),
    "euler", "euler-new-heading" or "midpoint". ``covariance=(k_r, k_l)`` (m) propagates
    the pose covariance (MODEL.md §5).

    Returns a dict of arrays ``t, x, y, theta`` (m, rad; θ unwrapped), one
    estimate per input row, plus ``var_x, var_y, var_theta, cov_xy,
    cov_xtheta, cov_ytheta`` with ``covariance``, and the run's document
    (docs/RESULTS.md, as ``duckiebot odometry --json``: ``rows``,
    ``t_first``, ``t_last``, ``duration``, ``distance``, ``final_pose``);
    a pandas DataFrame of the arrays with ``as_frame=True``.

    ``imu=(t, gyro_z)`` (or a dict with those keys; seconds on the encoders'
    clock, rad/s) makes it gyro-aided (MODEL.md §12, ``fusion`` "ekf" or
    "gyrodometry"): the covariance columns, ``gyro_bias`` (rad/s) and
    ``slip`` (bool) per estimate, and ``gyro`` {``fusion``, ``imu_samples``,
    ``bias``, ``bias_stderr``, ``slips`` [{t0, t1, turn}], ``more_slips``,
    ``warnings``}.
    """
    r = _robot(robot)
    stamps = None
    if t_ns is not None:
        if t is not None:
            raise ValueError("give t (seconds) or t_ns (nanoseconds), not both")
        stamps = np.asarray(t_ns)
        if stamps.dtype.kind not in "iu" or stamps.ndim != 1:
            raise TypeError(f"t_ns must be a 1-D array of integers (nanoseconds), got {stamps.dtype} of shape {stamps.shape}")
        stamps = stamps.astype(np.int64)
        # Seconds from the first stamp: the integer difference, then one rounding.
        tt = (stamps - stamps[:1]).astype(np.float64) * 1e-9 if len(stamps) else np.zeros(0)
    elif t is None:
        raise TypeError("t must be an array of numbers, got None (or give t_ns, int64 nanoseconds)")
    else:
        tt = _floats("t", t)
    gyro = None
    if imu is not None:
        if isinstance(imu, dict):
            if "t" not in imu or "gyro_z" not in imu:
                raise ValueError(f"imu needs the keys 't' and 'gyro_z', got {sorted(imu)}")
            imu = (imu["t"], imu["gyro_z"])
        it, ig = imu
        gyro = (_floats("imu t", it), _floats("gyro_z", ig))
    if wheel is not None or ticks is not None:
        if left is not None or right is not None:
            raise ValueError("give left and right (paired counts) or wheel and ticks (one row per message), not both")
        if wheel is None or ticks is None:
            raise ValueError("one row per message needs both wheel and ticks")
        out = _db.odometry_events(
            tt, _wheels(wheel), _ints("ticks", ticks), r,
            method=method, pairing=pairing, max_gap=float(max_gap),
            covariance=_pair("covariance", covariance), max_wheel_speed=float(max_wheel_speed), imu=gyro,
            fusion=fusion,
        )
    else:
        if left is None or right is None:
            raise ValueError("give left and right (paired counts), or wheel and ticks")
        out = _db.odometry_paired(
            tt, _ints("left", left), _ints("right", right), r,
            method=method, pairing=pairing, max_gap=float(max_gap), covariance=_pair("covariance", covariance),
            max_wheel_speed=float(max_wheel_speed), imu=gyro, fusion=fusion,
        )
    if stamps is not None:
        out["t_ns"] = stamps.copy()
        out["t"] = stamps.astype(np.float64) * 1e-9
    if as_frame:
        return _frame({k: v for k, v in out.items() if isinstance(v, np.ndarray)})
    return out


def compare(
    estimate,
    truth,
    *,
    log=None,
    time_offset: Optional[float] = None,
    max_offset: float = _D["max_offset"],
    robot: Optional[Robot] = None,
    truth_topic: Optional[str] = None,
    time_unit: str = "auto",
):
    """The errors of ``estimate`` against ``truth``, as ``duckiebot odometry
    --truth`` prints them (the same numbers for the same inputs).

    ``estimate`` is what :func:`odometry` returns (a dict with ``t_ns``, or
    ``t`` in seconds, and ``x, y, theta``); ``truth`` a path (CSV, bag or
    MCAP with a pose topic) or a dict ``t, x, y[, theta]`` (a Log's
    ``truth``). The truth is moved onto the estimate's clock first by the
    command's rule: by ``time_offset`` (s, the truth's clock less the
    encoders'), or by the offset found from the encoder ``log`` (a path)
    within ±``max_offset``; with neither it is compared as stamped (said in
    ``clock_offset``). Returns the document (docs/RESULTS.md): ``rows,
    t_first, t_last, duration, distance, final_pose, error`` {``compared,
    final, rms, max``, ``heading``}, and ``clock_offset``.
    """
    if "t_ns" in estimate:
        t_ns = np.asarray(estimate["t_ns"], dtype=np.int64)
    elif "t" in estimate:
        t_ns = np.round(np.asarray(estimate["t"], dtype=np.float64) * 1e9).astype(np.int64)
    else:
        raise ValueError(f"the estimate needs t_ns or t, and x, y, theta; got {sorted(estimate)}")
    cols = [np.ascontiguousarray(estimate[k], dtype=np.float64) for k in ("x", "y", "theta")]
    if isinstance(truth, Log):
        truth = truth.truth
    if isinstance(truth, dict):
        truth = {k: np.ascontiguousarray(v) for k, v in truth.items() if k in ("t", "x", "y", "theta")}
    else:
        truth = _path("truth", truth)
    return _db.compare(
        np.ascontiguousarray(t_ns), *cols, truth, _robot(robot),
        log=None if log is None else _path("log", log), time_offset=time_offset,
        max_offset=float(max_offset), truth_topic=truth_topic, time_unit=time_unit,
    )


def _frame(columns: Dict[str, np.ndarray]):
    try:
        import pandas as pd
    except ImportError:  # pragma: no cover - depends on the environment
        raise ImportError("as_frame=True needs pandas: pip install pandas") from None
    return pd.DataFrame(columns)


@dataclass(repr=False)
class Log:
    """What a log holds for duckiebot, as dicts of arrays (``t`` in seconds,
    float64; ``t_ns`` exact int64 nanoseconds).

    - ``encoders``: ``t, t_ns, wheel, ticks`` (one row per message; wheel 0
      left, 1 right), or ``t, t_ns, left, right`` for a paired CSV
      (``format`` says which);
    - ``commands``: ``t, t_ns, left, right`` duty cycles;
    - ``truth``: ``t, t_ns, x, y, theta``;
    - ``imu``: ``t, t_ns, gyro_z`` (rad/s);
    - ``topics``: the topic each role was read from; ``warnings``.
    """

    encoders: Optional[Dict[str, np.ndarray]]
    format: str
    commands: Optional[Dict[str, np.ndarray]] = None
    truth: Optional[Dict[str, np.ndarray]] = None
    imu: Optional[Dict[str, np.ndarray]] = None
    topics: Dict[str, Optional[str]] = field(default_factory=dict)
    warnings: List[str] = field(default_factory=list)

    def __repr__(self) -> str:
        """A short summary (topics, counts, span), not the arrays."""

        def table(name, t):
            if t is None:
                return f"{name}=None"
            ns = t["t_ns"]
            if not len(ns):
                return f"{name}=0 rows"
            return f"{name}={len(ns)} rows {ns[0] / 1e9:.3f}…{ns[-1] / 1e9:.3f} s"

        parts = [f"format={self.format!r}"]
        parts += [table(n, getattr(self, n)) for n in ("encoders", "commands", "truth", "imu")]
        topics = {k: v for k, v in self.topics.items() if v}
        parts.append(f"topics={topics!r}")
        parts.append(f"warnings={len(self.warnings)}")
        return f"Log({', '.join(parts)})"

    def odometry(self, robot: Optional[Robot] = None, gyro: bool = False, **kwargs):
        """:func:`odometry` of this log's encoders (gyro-aided by its IMU
        with ``gyro=True``)."""
        e = self.encoders
        if gyro:
            if self.imu is None or not len(self.imu["t_ns"]):
                raise ValueError("the log has no IMU samples: give imu= to odometry")
            kwargs["imu"] = ((self.imu["t_ns"] - e["t_ns"][:1]).astype(np.float64) * 1e-9, self.imu["gyro_z"])
        as_frame = kwargs.pop("as_frame", False)
        # The exact stamps, counted as the command counts them.
        if self.format == "paired":
            out = odometry(t_ns=e["t_ns"], left=e["left"], right=e["right"], robot=robot, **kwargs)
        else:
            out = odometry(t_ns=e["t_ns"], wheel=e["wheel"], ticks=e["ticks"], robot=robot, **kwargs)
        out["t"] = e["t"].copy()
        if as_frame:
            return _frame({k: v for k, v in out.items() if isinstance(v, np.ndarray)})
        return out

    def frames(self):
        """Each table as a pandas DataFrame (None where the log has none)."""
        return {k: (None if v is None else _frame(v)) for k, v in (("encoders", self.encoders), ("commands", self.commands), ("truth", self.truth), ("imu", self.imu))}


def read_log(
    path,
    *,
    left_topic: Optional[str] = None,
    right_topic: Optional[str] = None,
    cmd_topic: Optional[str] = None,
    truth_topic: Optional[str] = None,
    imu_topic: Optional[str] = None,
    use_receive_time: bool = False,
    time_unit: str = "auto",
    kind: str = "auto",
) -> Log:
    """Reads a ROS 1 bag, an MCAP file (ROS 1, CDR or JSON) or a CSV file,
    as ``duckiebot logs export`` would: topics found by type and name unless
    given (``left_topic``, ``right_topic``, ``cmd_topic``, ``truth_topic``,
    ``imu_topic``); stamps from the headers, or the recorder's with
    ``use_receive_time``. A CSV file is one stream, found by its header
    (``kind`` "auto") or named by ``kind``: "encoders" (``t,left,right`` or
    ``t,wheel,ticks``; the Log's ``format`` says "paired" or "events"),
    "truth" (``t,x,y[,theta]``) or "imu" (``t,gyro_z``), its times in
    ``time_unit`` ("auto", "s", "ms", "us", "ns"); the other roles are
    None."""
    d = _db.read_log(
        _path("path", path), left_topic=left_topic, right_topic=right_topic, cmd_topic=cmd_topic,
        truth_topic=truth_topic, imu_topic=imu_topic, use_receive_time=use_receive_time,
        time_unit=time_unit, kind=kind,
    )
    return Log(**d)


def report(
    log,
    *,
    truth=None,
    imu=None,
    gyro: bool = False,
    calibrate: bool = False,
    time_offset: Optional[float] = None,
    max_offset: float = _D["max_offset"],
    method: str = _D["method"],
    covariance: Optional[Tuple[float, float]] = None,
    out=None,
    robot: Optional[Robot] = None,
    left_topic: Optional[str] = None,
    right_topic: Optional[str] = None,
    cmd_topic: Optional[str] = None,
    truth_topic: Optional[str] = None,
    imu_topic: Optional[str] = None,
    use_receive_time: bool = False,
    time_unit: str = "auto",
) -> Dict[str, Any]:
    """A report on a log, as ``duckiebot report`` makes it: the streams'
    timing, wheel odometry, against a ``truth`` (a file, or the log itself
    for its pose topic) the clock offset found (or ``time_offset`` given)
    and the errors, with ``calibrate`` a least-squares calibration and the
    calibrated robot's odometry, with an ``imu`` file (or ``gyro`` for the
    log's own IMU topic) gyro-aided odometry. ``log`` is one file, or a
    left and a right one-wheel CSV file. With no ``truth``, a bag's or MCAP
    file's own motion capture is the truth. ``method`` is the wheel
    odometry's pose step; ``covariance=(k_r, k_l)`` its noise, drawn as 2σ
    ellipses.

    Returns the analysis's document (docs/RESULTS.md: ``log``, ``origin``,
    ``streams``, ``methods``, ``clock_offset``, ``calibration``, ``gyro``,
    ``warnings``), the same as ``duckiebot report --json``; with ``out``, a
    folder, ``report.html`` and its pictures are written there (together,
    or none) and ``report`` is the page's path."""
    logs = [log] if isinstance(log, (str, bytes, os.PathLike)) else list(log)
    logs = [_path("log", p) for p in logs]
    if gyro and imu is not None:
        raise ValueError("give imu= or gyro=True, not both")
    imu_path = logs[0] if gyro else (None if imu is None else _path("imu", imu))
    return _db.report(
        logs, _robot(robot),
        truth=None if truth is None else _path("truth", truth), imu=imu_path,
        calibrate=calibrate, time_offset=time_offset, max_offset=max_offset,
        method=method, covariance=_pair("covariance", covariance),
        out=None if out is None else _path("out", out),
        left_topic=left_topic, right_topic=right_topic, cmd_topic=cmd_topic,
        truth_topic=truth_topic, imu_topic=imu_topic, use_receive_time=use_receive_time,
        time_unit=time_unit,
    )


def simulate(
    robot: Optional[Robot] = None,
    scenario: Optional[str] = None,
    *,
    commands: Optional[Any] = None,
    model: str = _D["model"],
    integrator: str = _D["integrator"],
    tolerance: float = _D["tolerance"],
    dt: float = _D["dt"],
    duration: Optional[float] = None,
    truth_rate: float = _D["truth_rate"],
    seed: int = _D["seed"],
    encoder_rate: float = _D["encoder_rate"],
    quadrature: bool = False,
    slip: Tuple[float, float] = (0.0, 0.0),
    slip_noise: float = 0.0,
    missed_pulse: float = 0.0,
    torque_disturbance: float = 0.0,
    open_loop: bool = False,
    max_steps: int = _D["max_steps"],
    max_memory: int = _D["max_memory"],
):
    """Simulates ``robot`` (the true one: give an imperfect robot by changing
    a copy's radii or baseline) driven by a ``scenario`` (one of
    ``SCENARIOS``) or by ``commands`` (``(t, duty_left, duty_right)``
    arrays, or a dict with those keys), as ``duckiebot simulate`` does
    (MODEL.md §6, §10).

    Returns a dict: ``truth`` (``t, x, y, theta, v, omega, wheel_speed_left,
    wheel_speed_right`` at ``truth_rate``), ``encoders`` (``t, t_ns, wheel,
    ticks``, what the two encoders publish), ``imu`` (``t, gyro_z``), and
    the run's document (docs/RESULTS.md, as ``duckiebot simulate --json``:
    ``model``, ``integrator``, ``steps``, ``dt``, ``duration``,
    ``final_pose``, ``distance``) with ``origin`` (the first command's
    stamp, s). A run whose arrays would hold
    more than ``max_memory`` bytes, or take more than ``max_steps`` steps, is
    refused before it starts.
    """
    cmd = None
    if commands is not None:
        if isinstance(commands, dict):
            commands = (commands["t"], commands["left"], commands["right"])
        t, left, right = commands
        cmd = (_floats("t", t), _floats("left", left), _floats("right", right))
    return _db.simulate(
        _robot(robot), scenario, cmd, model=model, integrator=integrator,
        tolerance=float(tolerance), dt=float(dt), duration=None if duration is None else float(duration),
        truth_rate=float(truth_rate), seed=_count("seed", seed), encoder_rate=float(encoder_rate),
        quadrature=bool(quadrature), slip=_pair("slip", slip), slip_noise=float(slip_noise),
        missed_pulse=float(missed_pulse), torque_disturbance=float(torque_disturbance),
        open_loop=bool(open_loop), max_steps=_count("max_steps", max_steps),
        max_memory=_count("max_memory", max_memory),
    )




def simulate_batch(
    robots,
    commands: Any,
    *,
    steps: Optional[int] = None,
    duration: Optional[float] = None,
    model: str = _D["batch_model"],
    integrator: str = _D["batch_integrator"],
    tolerance: float = _D["tolerance"],
    dt: float = _D["batch_dt"],
    seed: int = _D["seed"],
    slip: Tuple[float, float] = (0.0, 0.0),
    slip_noise: float = 0.0,
) -> Dict[str, np.ndarray]:
    """Many robots (a list of :class:`Robot`, each the true one) under one
    schedule of duty-cycle ``commands`` (``(t, left, right)`` arrays or a
    dict; each held until the next, at rest before the first), for
    ``steps`` steps of ``dt`` s (or ``duration`` s), on all cores without
    the GIL (MODEL.md §10). Robot i's random parts are seeded from
    ``(seed, i)``: the results do not depend on the threads.

    Returns arrays over the robots: the final ``x, y, theta, v, omega``.
    """
    if isinstance(commands, dict):
        commands = (commands["t"], commands["left"], commands["right"])
    t, left, right = commands
    if (steps is None) == (duration is None):
        raise ValueError("give steps or duration")
    if steps is not None:
        steps = _count("steps", steps)
    if duration is not None:
        duration = float(duration)
    robots = list(robots)
    for r in robots:
        if not isinstance(r, Robot):
            raise TypeError(f"robots must be duckiebot.Robot objects, got {type(r).__name__}")
    return _db.simulate_batch(
        robots, (_floats("t", t), _floats("left", left), _floats("right", right)), steps=steps,
        duration=duration, model=model, integrator=integrator, tolerance=float(tolerance), dt=float(dt),
        seed=_count("seed", seed),
        slip=_pair("slip", slip), slip_noise=float(slip_noise),
    )


from . import calibrate, fleet, plot  # noqa: E402,F811  (they import this module's names)
