"""Pictures of odometry, as ``duckiebot report`` draws them, with matplotlib
(optional: ``pip install matplotlib``).

- :func:`trajectory`: estimates over the truth, start and end marked;
- :func:`heading`: θ over time, each estimate's and the truth's;
- :func:`errors`: the position error against the truth over time.

Each takes an ``ax`` to draw into (a new figure's otherwise) and returns it.
Estimates are what :func:`duckiebot.odometry` returns (``t`` or ``t_ns``,
``x, y, theta``); the truth a dict ``t, x, y[, theta]`` (a Log's
``truth``). Estimates start at the origin; the truth is drawn in their
frame from its pose at their first time, as the report draws it.
"""
from typing import Dict, Optional, Sequence

import numpy as np

__all__ = ["trajectory", "heading", "errors"]


def _axes(ax):
    if ax is not None:
        return ax
    try:
        import matplotlib.pyplot as plt
    except ImportError:  # pragma: no cover - depends on the environment
        raise ImportError("duckiebot.plot needs matplotlib: pip install matplotlib") from None
    return plt.subplots(figsize=(6, 5))[1]


def _seconds(e: Dict) -> np.ndarray:
    # (Epoch seconds in a float: coarse by a quarter microsecond, fine for
    # a picture.)
    if "t_ns" in e:
        return np.asarray(e["t_ns"], dtype=np.int64).astype(np.float64) * 1e-9
    return np.asarray(e["t"], dtype=np.float64)


def _labels(n: int, labels: Optional[Sequence[str]]):
    if labels is None:
        return ["odometry"] if n == 1 else [f"odometry {k + 1}" for k in range(n)]
    if len(labels) != n:
        raise ValueError(f"{len(labels)} labels for {n} estimates")
    return list(labels)


def truth_in_frame(truth: Dict, t0: float, time_offset: float = 0.0) -> Dict[str, np.ndarray]:
    """The truth in the frame of estimates that start at the origin at
    ``t0`` (s, their clock): its pose at ``t0`` taken as the origin, its
    clock moved by ``time_offset`` (the truth's less the estimates')."""
    tt = np.asarray(truth["t"], dtype=np.float64) - time_offset
    x, y = np.asarray(truth["x"], dtype=np.float64), np.asarray(truth["y"], dtype=np.float64)
    th = np.asarray(truth["theta"], dtype=np.float64) if "theta" in truth and truth["theta"] is not None else None
    if not len(tt):
        return {"t": tt, "x": x, "y": y, "theta": th}
    x0, y0 = np.interp(t0, tt, x), np.interp(t0, tt, y)
    th0 = np.interp(t0, tt, np.unwrap(th)) if th is not None else 0.0
    c, s = np.cos(th0), np.sin(th0)
    dx, dy = x - x0, y - y0
    out = {"t": tt, "x": c * dx + s * dy, "y": -s * dx + c * dy}
    out["theta"] = np.unwrap(th) - th0 if th is not None else None
    return out


def trajectory(*estimates: Dict, truth: Optional[Dict] = None, labels=None, time_offset: float = 0.0, ax=None):
    """The estimates' paths (m) over the truth's, start and end marked."""
    ax = _axes(ax)
    if estimates and truth is not None:
        tr = truth_in_frame(truth, _seconds(estimates[0])[0], time_offset)
        ax.plot(tr["x"], tr["y"], color="#AAAAAA", linewidth=4, label="truth")
    for e, label in zip(estimates, _labels(len(estimates), labels)):
        x, y = np.asarray(e["x"]), np.asarray(e["y"])
        (line,) = ax.plot(x, y, label=label)
        ax.plot(x[:1], y[:1], "o", color=line.get_color())
        ax.plot(x[-1:], y[-1:], "s", color=line.get_color())
    ax.set_aspect("equal", adjustable="datalim")
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    ax.set_title("trajectory (o start, ■ end)")
    ax.legend()
    return ax


def heading(*estimates: Dict, truth: Optional[Dict] = None, labels=None, time_offset: float = 0.0, ax=None):
    """θ (rad) over time: each estimate's, and the truth's where it has one."""
    ax = _axes(ax)
    t0 = _seconds(estimates[0])[0] if estimates else 0.0
    if estimates and truth is not None:
        tr = truth_in_frame(truth, t0, time_offset)
        if tr["theta"] is not None:
            ax.plot(tr["t"] - t0, tr["theta"], color="#AAAAAA", linewidth=4, label="truth")
    for e, label in zip(estimates, _labels(len(estimates), labels)):
        ax.plot(_seconds(e) - t0, e["theta"], label=label)
    ax.set_xlabel("t (s)")
    ax.set_ylabel("θ (rad)")
    ax.set_title("heading")
    ax.legend()
    return ax


def errors(*estimates: Dict, truth: Dict, labels=None, time_offset: float = 0.0, ax=None):
    """Each estimate's position error against the truth (mm) over time,
    where the truth spans it."""
    ax = _axes(ax)
    t0 = _seconds(estimates[0])[0] if estimates else 0.0
    tr = truth_in_frame(truth, t0, time_offset)
    for e, label in zip(estimates, _labels(len(estimates), labels)):
        t = _seconds(e)
        inside = (t >= tr["t"][0]) & (t <= tr["t"][-1])
        dx = np.asarray(e["x"])[inside] - np.interp(t[inside], tr["t"], tr["x"])
        dy = np.asarray(e["y"])[inside] - np.interp(t[inside], tr["t"], tr["y"])
        ax.plot(t[inside] - t0, 1e3 * np.hypot(dx, dy), label=label)
    ax.set_xlabel("t (s)")
    ax.set_ylabel("error (mm)")
    ax.set_title("position error against the truth")
    ax.legend()
    return ax
