"""Type stubs of the compiled half of duckiebot (see duckiebot/__init__.py)."""

from os import PathLike
from typing import Any, Dict, List, Optional, Tuple, Union

import numpy as np
import numpy.typing as npt

_F64 = npt.NDArray[np.float64]
_I64 = npt.NDArray[np.int64]
_Path = Union[str, PathLike[str]]

__version__: str
PRESETS: List[str]
METHODS: List[str]
PAIRINGS: List[str]
SCENARIOS: List[str]
MODELS: List[str]
INTEGRATORS: List[str]
DEFAULTS: Dict[str, Any]

class Robot:
    """A Duckiebot's parameters (SI units): wheel radii, baseline,
    encoders, Duckietown's duty mapping, motors, chassis, IMU."""

    def __init__(self, preset: str = "DB21M") -> None: ...
    @staticmethod
    def preset(name: str) -> Robot:
        """DB21M, DB21J, DB19 or DB18 (case-insensitive); ValueError otherwise."""
    @staticmethod
    def load(path: _Path) -> Robot:
        """A robot TOML file (or a preset's name); OSError if unreadable, ValueError if invalid."""
    @staticmethod
    def from_toml(text: str) -> Robot: ...
    @staticmethod
    def from_duckietown_yaml(path: _Path, base: Optional[Union[str, Robot]] = None) -> Robot:
        """``base`` with Duckietown's kinematics calibration YAML applied."""
    @staticmethod
    def from_calibration_dir(dir: _Path, veh: Optional[str] = None, robot: str = "DB21M") -> Robot:
        """``robot`` with a Duckiebot's calibration folder applied (kinematics, encoders)."""
    def to_toml(self) -> str: ...
    def save(self, path: _Path) -> None:
        """Writes the TOML whole or not at all; never over an input, a folder or a device."""
    def to_dict(self) -> Dict[str, Any]: ...
    def copy(self) -> Robot: ...
    name: str
    wheel_radius_left: float
    """R_l, m."""
    wheel_radius_right: float
    """R_r, m."""
    half_axle: float
    """L, m (wheel to centre)."""
    baseline: float
    """2L, m (wheel to wheel)."""
    ticks_per_revolution: int
    counter_bits: int
    gain: float
    trim: float
    k: float
    limit: float
    @property
    def metres_per_tick(self) -> Tuple[float, float]: ...
    def __eq__(self, other: object) -> bool: ...

def forward(robot: Robot, wheel_speed_left: _F64, wheel_speed_right: _F64) -> Tuple[_F64, _F64]: ...
def inverse(robot: Robot, v: _F64, omega: _F64) -> Tuple[_F64, _F64]: ...
def duty_from_twist(robot: Robot, v: _F64, omega: _F64) -> Tuple[_F64, _F64]: ...
def wheel_speeds_from_duty(robot: Robot, duty_left: _F64, duty_right: _F64) -> Tuple[_F64, _F64]: ...
def odometry_paired(
    t: _F64, left: _I64, right: _I64, robot: Robot, method: str = ...,
    pairing: str = ..., max_gap: float = ..., covariance: Optional[Tuple[float, float]] = None, max_wheel_speed: float = ...,
    imu: Optional[Tuple[_F64, _F64]] = None, fusion: str = ...,
) -> Dict[str, Any]: ...
def odometry_events(
    t: _F64, wheel: _I64, ticks: _I64, robot: Robot, method: str = ...,
    pairing: str = ..., max_gap: float = ...,
    covariance: Optional[Tuple[float, float]] = None, max_wheel_speed: float = ...,
    imu: Optional[Tuple[_F64, _F64]] = None, fusion: str = ...,
) -> Dict[str, Any]: ...
def read_log(
    path: _Path, left_topic: Optional[str] = None, right_topic: Optional[str] = None,
    cmd_topic: Optional[str] = None, truth_topic: Optional[str] = None,
    imu_topic: Optional[str] = None, use_receive_time: bool = False, time_unit: str = ..., kind: str = ...,
) -> Dict[str, Any]: ...
def report(log: List[str], robot: Robot, truth: Optional[str] = None, imu: Optional[str] = None, calibrate: bool = False, time_offset: Optional[float] = None, max_offset: Optional[float] = None, out: Optional[str] = None, left_topic: Optional[str] = None, right_topic: Optional[str] = None, cmd_topic: Optional[str] = None, truth_topic: Optional[str] = None, imu_topic: Optional[str] = None, use_receive_time: bool = False, time_unit: str = ...) -> Dict[str, Any]: ...
def simulate(
    robot: Robot, scenario: Optional[str] = None,
    commands: Optional[Tuple[_F64, _F64, _F64]] = None, model: str = ...,
    integrator: str = ..., tolerance: float = ..., dt: float = ...,
    duration: Optional[float] = None, truth_rate: float = ..., seed: int = ...,
    encoder_rate: float = ..., quadrature: bool = False, slip: Tuple[float, float] = (0.0, 0.0),
    slip_noise: float = ..., missed_pulse: float = ..., torque_disturbance: float = ...,
    open_loop: bool = False, max_steps: int = ...,
) -> Dict[str, Any]: ...

class DB18Dynamics:
    """duckietown-world's ``get_DB18_nominal(delay)`` (see duckiebot.gym)."""

    def __init__(self, delay: float = 0.15) -> None: ...
    @property
    def delay(self) -> float: ...
    def initialize(self, c0: Tuple[npt.NDArray[np.float64], npt.NDArray[np.float64]], t0: float = 0.0, seed: Any = None) -> DB18State: ...

class DB18State:
    """One state of the DB18 dynamics; ``integrate`` gives the next."""

    def integrate(self, dt: float, commands: Any) -> DB18State: ...
    def TSE2_from_state(self) -> Tuple[npt.NDArray[np.float64], npt.NDArray[np.float64]]: ...
    @property
    def t(self) -> float: ...
    @property
    def pose(self) -> Tuple[float, float, float]: ...
    @property
    def velocity(self) -> Tuple[float, float]: ...

def simulate_batch(
    robots: List[Robot], commands: Tuple[_F64, _F64, _F64], steps: Optional[int] = None,
    duration: Optional[float] = None, model: str = ...,
    integrator: str = ..., tolerance: float = ..., dt: float = ..., seed: int = ...,
    slip: Tuple[float, float] = (0.0, 0.0), slip_noise: float = ...,
) -> Dict[str, _F64]: ...
def least_squares_calibration(encoders: Any, truth_log: Any, robot: Robot, time_offset: Optional[float] = None, max_offset: float = ..., marker: Optional[Tuple[float, float]] = None, travel: float = ..., turn: float = ..., max_window: float = ..., time_unit: str = ...) -> Dict[str, Any]: ...
def gyro_calibration(encoders: Any, imu: Any, robot: Robot, baseline: bool = False, time_unit: str = ...) -> Dict[str, Any]: ...
def umbmark_calibration(directions: List[str], x: List[float], y: List[float], side: float, robot: Robot) -> Dict[str, Any]: ...
def motor_calibration(path: _Path, robot: Robot, voltage: bool = False, time_unit: str = ...) -> Dict[str, Any]: ...
