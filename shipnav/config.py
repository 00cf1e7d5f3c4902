"""Scenario configuration: frozen, documented, range-checked records.

A scenario is a tree of frozen dataclasses (one per TOML table). Each field is declared
with :func:`param`, which carries its documentation and its allowed range; ranges are
checked when a section is constructed, so a config built in code is checked exactly as
one loaded from TOML (:mod:`shipnav.io.scenario`). Units are in the field names.

Defaults are the paper's numbers (docs/paper.md "Numbers from the paper") where the paper
gives one, and a Pelican-class vehicle otherwise.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field
from typing import Any

from shipnav.errors import ConfigError

__all__ = [
    "BaroConfig",
    "CameraConfig",
    "ControlConfig",
    "DatumConfig",
    "DeckMotionConfig",
    "EkfConfig",
    "EstimatorConfig",
    "FgoConfig",
    "GpsConfig",
    "ImuConfig",
    "InitialConfig",
    "InnerLoopConfig",
    "MissionConfig",
    "PadTagConfig",
    "QuadrotorConfig",
    "Scenario",
    "ScenarioInfo",
    "SensorBeliefsConfig",
    "ShipConfig",
    "SimConfig",
    "TagConfig",
    "TouchdownConfig",
    "VehicleConfig",
    "WindConfig",
    "WindEstimatorConfig",
    "param",
]


def param(
    default: Any,
    doc: str,
    *,
    ge: float | None = None,
    gt: float | None = None,
    le: float | None = None,
    lt: float | None = None,
    choices: tuple[str, ...] | None = None,
    length: int | None = None,
    limit_ge: float | None = None,
    limit_le: float | None = None,
) -> Any:
    """A config field: its default, its documentation and its allowed range.

    Ranges apply to numbers and element-wise to fixed-length vectors (``length``).
    ``limit_ge`` / ``limit_le`` are resource limits (what a run can afford on a 2-core,
    24 GiB machine), checked by :meth:`Scenario.check` unless ``scenario.beyond_limits``.
    Mutable defaults (lists, sections) are given as zero-argument callables.
    """
    meta = {"doc": doc, "ge": ge, "gt": gt, "le": le, "lt": lt, "choices": choices, "length": length}
    if limit_ge is not None or limit_le is not None:
        meta |= {"limit_ge": limit_ge, "limit_le": limit_le}
    if callable(default):
        return field(default_factory=default, metadata=meta)
    return field(default=default, metadata=meta)


def _range_text(meta: dict[str, Any]) -> str:
    parts = []
    if meta["gt"] is not None:
        parts.append(f"> {meta['gt']}")
    if meta["ge"] is not None:
        parts.append(f">= {meta['ge']}")
    if meta["lt"] is not None:
        parts.append(f"< {meta['lt']}")
    if meta["le"] is not None:
        parts.append(f"<= {meta['le']}")
    return " and ".join(parts)


def _in_range(x: float, meta: dict[str, Any]) -> bool:
    if not math.isfinite(x):
        return False
    return not (
        (meta["gt"] is not None and not x > meta["gt"])
        or (meta["ge"] is not None and not x >= meta["ge"])
        or (meta["lt"] is not None and not x < meta["lt"])
        or (meta["le"] is not None and not x <= meta["le"])
    )


class Section:
    """Base of every config table: checks each field against its :func:`param` range."""

    __slots__ = ()

    def __post_init__(self) -> None:
        for f in dataclasses.fields(self):  # type: ignore[arg-type]
            meta = f.metadata
            if not meta:
                continue
            value = getattr(self, f.name)
            if meta["choices"] is not None and value not in meta["choices"]:
                raise ConfigError(f"{f.name} must be one of {', '.join(meta['choices'])}; got {value!r}")
            if meta["length"] is not None and value is not None:
                if len(value) != meta["length"]:
                    raise ConfigError(f"{f.name} must have {meta['length']} elements; got {list(value)!r}")
                values = value
            elif isinstance(value, (int, float)) and not isinstance(value, bool):
                values = (value,)
            else:
                continue
            for x in values:
                if not _in_range(float(x), meta):
                    raise ConfigError(f"{f.name} must be {_range_text(meta) or 'finite'}; got {_show(value)}")
        self.check()

    def check(self) -> None:
        """Cross-field checks of a section (override)."""


def _show(value: Any) -> str:
    return repr(list(value)) if isinstance(value, tuple) else repr(value)


Vec2 = tuple[float, float]
Vec3 = tuple[float, float, float]


@dataclass(frozen=True, slots=True)
class ScenarioInfo(Section):
    """[scenario]: what the run is."""

    name: str = param("paper", "short name of the scenario")
    description: str = param("", "one line describing it")
    duration_s: float = param(240.0, "longest the mission may take before it is a timeout", gt=0.0, limit_le=3600.0)
    beyond_limits: bool = param(False, "accept rates, sizes and durations past their resource limits (docs/reliability.md)")


@dataclass(frozen=True, slots=True)
class DatumConfig(Section):
    """[datum]: origin of the local ENU frame E (WGS-84)."""

    lat_deg: float = param(44.6488, "latitude of the datum", ge=-90.0, le=90.0)
    lon_deg: float = param(-63.5752, "longitude of the datum", ge=-180.0, le=180.0)
    alt_m: float = param(0.0, "ellipsoidal height of the datum (sea level)", ge=-500.0, le=9000.0)


@dataclass(frozen=True, slots=True)
class QuadrotorConfig(Section):
    """[quadrotor]: truth vehicle (docs/paper.md "Quadrotor model"), a Pelican-class default."""

    mass_kg: float = param(1.5, "take-off mass with computer and camera", gt=0.0)
    inertia_kgm2: Vec3 = param((0.01, 0.01, 0.02), "principal moments of inertia (x, y, z)", gt=0.0, length=3)
    arm_m: float = param(0.21, "rotor arm d (CG to rotor axis)", gt=0.0)
    torque_per_thrust_m: float = param(0.016, "thrust-to-torque ratio tau = k_M / k_F", gt=0.0)
    max_rotor_thrust_N: float = param(7.0, "saturation of each rotor (4 x 7 N = 28 N)", gt=0.0)
    motor_time_constant_s: float = param(0.02, "first-order lag of rotor thrust", ge=0.0)
    drag_coeff_Q: Vec3 = param((0.04, 0.04, 0.08), "quadratic translational drag mu_t per body axis, N/(m/s)^2", ge=0.0, length=3)
    rot_drag_coeff: Vec3 = param((2e-4, 2e-4, 2e-4), "quadratic rotational drag mu_r per body axis, N m/(rad/s)^2", ge=0.0, length=3)
    disturbance_force_std_N: float = param(0.05, "white disturbance force D_E, per axis", ge=0.0)
    disturbance_moment_std_Nm: float = param(0.002, "white disturbance moment D_Q, per axis", ge=0.0)
    physics_dt_s: float = param(0.0025, "fixed physics step", gt=0.0, le=0.01, limit_ge=1e-4)
    foot_radius_m: float = param(0.15, "the feet sit on a circle of this radius about body z, leg_height_m below the CG", ge=0.0)


@dataclass(frozen=True, slots=True)
class VehicleConfig(Section):
    """[vehicle]: the nominal vehicle the controllers and estimators assume (the truth is [quadrotor])."""

    mass_kg: float = param(1.5, "take-off mass", gt=0.0)
    drag_coeff_Q: Vec3 = param((0.04, 0.04, 0.08), "quadratic translational drag mu_t per body axis, N/(m/s)^2", ge=0.0, length=3)


@dataclass(frozen=True, slots=True)
class InnerLoopConfig(Section):
    """[inner_loop]: attitude/thrust loop standing in for the autopilot (Hoffmann et al. 2007)."""

    rate_hz: float = param(400.0, "rate of the attitude loop", ge=200.0)
    attitude_kp: Vec3 = param((60.0, 60.0, 0.0), "attitude error -> angular acceleration gains (roll, pitch, yaw unused)", ge=0.0, length=3)
    rate_kd: Vec3 = param((12.0, 12.0, 6.0), "rate error -> angular acceleration gains (roll, pitch, yaw rate)", ge=0.0, length=3)
    max_tilt_deg: float = param(35.0, "commanded roll/pitch saturation", gt=0.0, lt=90.0)
    max_yaw_rate_dps: float = param(90.0, "commanded yaw-rate saturation", gt=0.0)


@dataclass(frozen=True, slots=True)
class DeckMotionConfig(Section):
    """[ship.deck]: heave/roll/pitch from a wave spectrum through second-order responses."""

    sea_state: int = param(3, "WMO sea state 0-6 (sets significant wave height and modal period)", ge=0, le=6)
    spectrum: str = param("bretschneider", "wave spectrum", choices=("bretschneider", "jonswap"))
    jonswap_gamma: float = param(3.3, "JONSWAP peak enhancement", ge=1.0, le=7.0)
    wave_heading_deg: float = param(30.0, "direction waves travel towards, rel. to ship forward (0 = following sea)", ge=-180.0, le=180.0)
    n_components: int = param(64, "sinusoids in the wave sum", ge=1, le=1024)
    heave_period_s: float = param(6.0, "natural period of heave", gt=0.0)
    roll_period_s: float = param(9.0, "natural period of roll", gt=0.0)
    pitch_period_s: float = param(5.0, "natural period of pitch", gt=0.0)
    damping_ratio: Vec3 = param((0.3, 0.1, 0.3), "damping ratio of heave, roll, pitch", gt=0.0, length=3)
    ship_length_m: float = param(60.0, "length, for the wave-slope to pitch reduction", gt=0.0)
    ship_beam_m: float = param(10.0, "beam, for the wave-slope to roll reduction", gt=0.0)
    pad_offset_M_m: Vec3 = param((0.0, -20.0, 5.0), "landing pad from the centre of motion (starboard, fwd, up)", length=3)


@dataclass(frozen=True, slots=True)
class ShipConfig(Section):
    """[ship]: horizontal track of the ship (the landing pad frame M moves with it)."""

    track: str = param("arc", "kind of track", choices=("constant", "arc", "waypoints", "random_walk"))
    speed_mps: float = param(2.0, "speed over ground", ge=0.0)
    start_E_m: Vec2 = param((0.0, 0.0), "position at t = 0 (east, north)", length=2)
    heading_deg: float = param(90.0, "course at t = 0, counter-clockwise from east (90 = north)")
    turn_rate_dps: float = param(0.3, "course rate on an arc (counter-clockwise positive)")
    waypoints_E_m: tuple[Vec2, ...] = param((), "waypoints (east, north) for track = 'waypoints'")
    deck_motion: bool = param(True, "heave, roll and pitch the deck")
    deck: DeckMotionConfig = param(DeckMotionConfig, "deck motion")
    walk_std_m: float = param(0.5, "random_walk: stationary std of each horizontal offset from start_E_m", ge=0.0)
    walk_period_s: float = param(3.0, "random_walk: natural period of the stochastic oscillator that moves the pad", gt=0.0)
    walk_damping: float = param(0.5, "random_walk: damping ratio of that oscillator", gt=0.0)

    def check(self) -> None:
        if self.track == "waypoints" and len(self.waypoints_E_m) < 1:
            raise ConfigError(f"waypoints_E_m needs at least one point for track = 'waypoints'; got {self.waypoints_E_m!r}")


@dataclass(frozen=True, slots=True)
class WindConfig(Section):
    """[wind]: constant mean plus Dryden gusts (MIL-F-8785C / MIL-HDBK-1797 low altitude)."""

    mean_E_mps: Vec3 = param((3.0, -4.0, 0.2), "mean wind (air velocity) in E", length=3)
    gusts: bool = param(True, "add Dryden gusts")
    wind_at_6m_mps: float = param(-1.0, "W20-style reference wind at 6 m for the gust intensities; < 0 means |mean|")
    turbulence_scale: float = param(1.0, "multiplies the gust intensities", ge=0.0)
    min_airspeed_mps: float = param(2.0, "airspeed floor in the gust filter's V (near hover)", gt=0.0)


@dataclass(frozen=True, slots=True)
class ImuConfig(Section):
    """[imu]: gyro, accelerometer and the autopilot's attitude (docs/paper.md "Sensor models")."""

    rate_hz: float = param(100.0, "sample rate", gt=0.0, limit_le=2000.0)
    gyro_noise_std_radps: float = param(0.005, "white gyro noise", ge=0.0)
    gyro_bias_std_radps: float = param(0.002, "constant gyro bias, drawn per run", ge=0.0)
    accel_noise_std_mps2: float = param(0.05, "white accelerometer noise", ge=0.0)
    accel_bias_std_mps2: float = param(0.02, "constant accelerometer bias, drawn per run", ge=0.0)
    attitude_noise_std_deg: float = param(0.5, "white noise on reported roll and pitch", ge=0.0)
    yaw_noise_std_deg: float = param(1.0, "white noise on reported (magnetometer) yaw", ge=0.0)
    heading_bias_deg: float = param(20.0, "initial magnetometer heading bias b_psi")
    heading_bias_std_deg: float = param(2.0, "steady-state std of the Gauss-Markov part of b_psi", ge=0.0)
    heading_bias_tau_s: float = param(120.0, "correlation time of b_psi", gt=0.0)


@dataclass(frozen=True, slots=True)
class GpsConfig(Section):
    """[gps] and [ship_gps]: y = P + b + eps, b first-order Gauss-Markov (docs/paper.md "Sensor models")."""

    enabled: bool = param(True, "the receiver reports at all")
    rate_hz: float = param(10.0, "fix rate", gt=0.0, limit_le=100.0)
    noise_std_m: Vec2 = param((0.5, 1.0), "white noise std (horizontal, vertical)", ge=0.0, length=2)
    bias_std_m: Vec2 = param((3.5, 1.0), "steady-state std of the Gauss-Markov bias (horizontal per axis, vertical)", ge=0.0, length=2)
    bias_tau_s: float = param(300.0, "correlation time of the bias", gt=0.0)
    initial_bias_E_m: Vec3 | None = param(None, "bias at t = 0; unset draws it from the stationary distribution", length=3)
    velocity: bool = param(False, "also report velocity")
    velocity_noise_std_mps: float = param(0.1, "white noise on reported velocity", ge=0.0)
    outages_s: tuple[Vec2, ...] = param((), "[start, end] intervals without fixes")

    def check(self) -> None:
        for interval in self.outages_s:
            if len(interval) != 2 or not interval[0] < interval[1]:
                raise ConfigError(f"outages_s intervals must be [start, end] with start < end; got {list(interval)!r}")


@dataclass(frozen=True, slots=True)
class BaroConfig(Section):
    """[baro]: the quadrotor's barometer, static pressure from the ISA atmosphere (shipnav.atmosphere) at the altitude
    plus a first-order Gauss-Markov drift and white noise, both in metres of altitude (no ground effect near the deck)."""

    enabled: bool = param(True, "the barometer reports at all")
    rate_hz: float = param(25.0, "sample rate", gt=0.0, limit_le=1000.0)
    noise_std_m: float = param(0.2, "white noise, as metres of altitude", ge=0.0)
    drift_std_m: float = param(1.0, "steady-state std of the Gauss-Markov drift, m of altitude", ge=0.0)
    drift_tau_s: float = param(120.0, "correlation time of the drift", gt=0.0)
    initial_drift_m: float | None = param(None, "drift at t = 0, m; unset draws it from the stationary distribution")
    sea_level_pressure_pa: float = param(
        101325.0, "the day's pressure at sea level (QNH), Pa; the ISA standard is 101325", gt=50000.0, lt=120000.0
    )


@dataclass(frozen=True, slots=True)
class PadTagConfig(Section):
    """[[tag.pad]]: one AprilTag of the landing pad, on the deck (frame M, z up)."""

    tag_id: int = param(0, "tag id", ge=0)
    size_m: float = param(0.8, "edge length of the black square", gt=0.0)
    offset_M_m: Vec2 = param((0.0, 0.0), "tag centre relative to the pad origin (starboard, forward)", length=2)


def _default_pad() -> tuple[PadTagConfig, ...]:
    return (
        PadTagConfig(tag_id=0, size_m=0.8, offset_M_m=(0.0, 0.9)),
        PadTagConfig(tag_id=1, size_m=0.15, offset_M_m=(0.0, -0.15)),
        PadTagConfig(tag_id=2, size_m=0.05, offset_M_m=(0.0, 0.0)),
    )


@dataclass(frozen=True, slots=True)
class TagConfig(Section):
    """[tag]: the pad's AprilTags and the synthetic detector (docs/paper.md "Sensor models": 3 cm noise)."""

    family: str = param("tag16h5", "AprilTag family", choices=("tag16h5", "tag25h9", "tag36h11"))
    pad: tuple[PadTagConfig, ...] = param(_default_pad, "tags of the landing pad")
    position_noise_std_m: float = param(0.03, "synthetic mode: std of the relative position", ge=0.0)
    attitude_noise_std_deg: float = param(1.0, "synthetic mode: std of the relative attitude", ge=0.0)
    range_per_size: float = param(33.3, "detection range / tag size (paper: a 15 cm tag to 5 m)", gt=0.0)
    max_off_axis_deg: float = param(60.0, "tags seen more obliquely than this are not detected", gt=0.0, le=90.0)
    dropout_prob: float = param(0.02, "probability a visible tag is missed in a frame", ge=0.0, le=1.0)
    latency_s: float = param(0.0, "delay from exposure to delivery", ge=0.0, le=1.0)
    occlusions_s: tuple[Vec2, ...] = param((), "[start, end] intervals with the tags hidden")


@dataclass(frozen=True, slots=True)
class CameraConfig(Section):
    """[camera]: downward pinhole camera mounted at T_Q_C."""

    width_px: int = param(376, "processed image width", gt=0, limit_le=4096)
    height_px: int = param(240, "processed image height", gt=0, limit_le=4096)
    hfov_deg: float = param(60.0, "horizontal field of view", gt=0.0, lt=180.0)
    rate_hz: float = param(20.0, "frame rate", gt=0.0, limit_le=200.0)
    distortion: tuple[float, float, float, float, float] = param((0.0, 0.0, 0.0, 0.0, 0.0), "plumb_bob k1 k2 t1 t2 k3", length=5)
    offset_Q_m: Vec3 = param((0.0, 0.0, -0.08), "camera centre in the body frame", length=3)
    rpy_Q_C_deg: Vec3 = param((180.0, 0.0, -90.0), "ZYX roll, pitch, yaw of R_Q_C (default: looking down, image x along body -y)", length=3)
    vision: str = param(
        "synthetic",
        "where tag detections come from: 'synthetic' (noisy truth poses, the [tag] noise model) or 'rendered' "
        "(render each frame, AprilTag 3 detection, IPPE pose; see docs/vision.md)",
        choices=("synthetic", "rendered"),
    )
    log_every_n_frames: int = param(10, "rendered vision: log every n-th frame as CompressedImage with CameraInfo (0 = no images)", ge=0)
    image_format: str = param(
        "png", "encoding of the logged frames (png is lossless: re-detection reproduces the live run)", choices=("png", "jpeg")
    )


@dataclass(frozen=True, slots=True)
class InitialConfig(Section):
    """[initial]: where the quadrotor starts."""

    position_E_m: Vec3 = param((-150.0, -120.0, 10.0), "start position (east, north, up)", length=3)
    yaw_deg: float = param(45.0, "start yaw, counter-clockwise from east")
    velocity_E_mps: Vec3 = param((0.0, 0.0, 0.0), "start velocity", length=3)


@dataclass(frozen=True, slots=True)
class ControlConfig(Section):
    """[control]: paper gains (docs/paper.md "Numbers from the paper") and mission geometry."""

    inertial_rate_hz: float = param(10.0, "stages A-B control rate", gt=0.0, limit_le=1000.0)
    relative_rate_hz: float = param(20.0, "stage C control rate", gt=0.0, limit_le=1000.0)
    approach_speed_mps: float = param(5.0, "v_m, rendezvous speed (> ship speed)", gt=0.0)
    rendezvous_at_gains: Vec2 = param((0.04, 0.3), "[K_at,i, K_at,d]", ge=0.0, length=2)
    rendezvous_ct_gains: Vec3 = param((0.2, 0.04, 0.4), "[K_ct,p, K_ct,i, K_ct,d]", ge=0.0, length=3)
    inertial_gains: Vec3 = param((0.4, 0.05, 1.0), "acquisition (stage B) [K_E,p, K_E,i, K_E,d]", ge=0.0, length=3)
    relative_gains: Vec3 = param((3.0, 0.6, 3.0), "relative (stage C) [K_r,p, K_r,i, K_r,d]", ge=0.0, length=3)
    altitude_gains: Vec3 = param((4.0, 0.5, 4.0), "altitude [K_p, K_i, K_d]", ge=0.0, length=3)
    max_horizontal_accel_mps2: float = param(5.0, "saturation of [u_x, u_y]", gt=0.0)
    integrator_limit_mps2: float = param(3.0, "anti-windup clamp on each integral term", gt=0.0)
    integrator_seeding: bool = param(True, "carry integrators across controller switches (paper)")
    relative_error_limit_m: float = param(
        1.0, "stage C clips the relative position error to +- this per axis (approach speed ~ K_p/K_d times it)", gt=0.0
    )
    relative_feedback_frame: str = param("bfi", "stage-C feedback frame (ablation: 'inertial')", choices=("bfi", "inertial"))
    wind_feedforward: bool = param(
        True,
        "feed forward the drag of the estimated airspeed and seed the integrators from the estimated wind "
        "(off: the drag of the ground speed only, the paper's eq. 17)",
    )
    wind_max_std_mps: float = param(
        1.0, "the wind estimate is used (feed-forward, seeding, lean) while its horizontal std is at most this", gt=0.0
    )


@dataclass(frozen=True, slots=True)
class MissionConfig(Section):
    """[mission]: switching rules of the state machine."""

    switch_radius_m: float = param(15.0, "A -> B inside this distance of the ship estimate", gt=0.0)
    min_time_to_rendezvous_s: float = param(3.0, "A -> B when t_r drops below this", ge=0.0)
    acquisition_altitude_m: float = param(10.0, "altitude above the deck while acquiring", gt=0.0)
    tag_loss_timeout_s: float = param(2.0, "coast on prediction this long after the tag is lost, then revert to B", gt=0.0)
    descent_threshold_m: float = param(0.3, "start (and keep) descending while the horizontal relative error is below", gt=0.0)
    descent_rate_mps: float = param(0.4, "descent speed relative to the deck", gt=0.0)
    final_descent_height_m: float = param(
        0.5, "at this height above the deck, wait for the touchdown timing, then descend without holding", ge=0.0
    )
    descent_footprint_fraction: float = param(
        0.3,
        "pause descending (at the final height: do not commit) while the pad is off-centre by over this fraction of the half footprint",
        gt=0.0,
    )
    final_descent_rate_mps: float = param(0.4, "descent speed relative to the deck once committed to touchdown", gt=0.0)
    touchdown_timing: bool = param(True, "commit to touchdown only while the deck is not rising fast (estimated deck heave)")
    max_height_std_m: float = param(0.1, "above the final height, climb back while the relative height std exceeds this (tag lost)", gt=0.0)
    touchdown_max_tilt_deg: float = param(
        11.0,
        "in the committed descent below touchdown_flare_height_m, the thrust is held within this tilt of the estimated deck normal",
        gt=0.0,
        lt=90.0,
    )
    max_blind_s: float = param(
        2.0, "if the committed final descent has not touched down after this long, un-commit and back off until the tag is seen", gt=0.0
    )
    max_deck_rise_mps: float = param(0.1, "touchdown timing: largest estimated deck climb rate at which to commit", ge=-5.0)
    search_radius_m: float = param(
        6.0, "radius of the search spiral's first turn around the ship estimate, and its growth per turn", ge=0.0
    )
    search_period_s: float = param(20.0, "the search flies at the speed of one first-turn circle in this time", gt=0.0)
    acquire_timeout_s: float = param(40.0, "abort if the tag is not acquired within this time in B", gt=0.0)
    abort_climb_m: float = param(5.0, "climb this far above the acquisition altitude on abort", ge=0.0)
    max_retries: int = param(2, "aborts allowed before the mission ends as aborted", ge=0)
    lean_compensation: bool = param(
        True, "hold where the fixed camera's axis meets the deck: the pad target is offset by h tan(lean) of the predicted lean"
    )
    lean_filter_s: float = param(
        3.0, "time constant of the low-pass on the wind-holding acceleration (integral term + feed-forward) that predicts the lean", gt=0.0
    )
    tag_loss_hold_s: float = param(
        6.0, "after a tag loss in stage C, hold on the coasting relative estimate this long before reverting to B", ge=0.0
    )
    hold_climb_m: float = param(1.5, "while holding after a tag loss, climb at most this far above the height of the loss", ge=0.0)
    hold_max_std_m: float = param(
        0.5, "hold on the coasting relative estimate only while its horizontal position std is at most this", gt=0.0
    )
    touchdown_window_tilt_deg: float = param(
        18.0,
        "quiescent window: commit only while the lean that holds against the wind is within this of the predicted deck normal",
        gt=0.0,
        lt=90.0,
    )
    touchdown_max_deck_speed_mps: float = param(
        1.0, "quiescent window: commit only while the estimated deck vertical speed is at most this in magnitude", gt=0.0
    )
    touchdown_waveoff_closing_mps: float = param(
        0.7, "wave off a committed descent above 0.3 m when the closing speed on the deck exceeds this", gt=0.0
    )
    touchdown_flare_height_m: float = param(
        0.35,
        "below this height above the deck the committed descent's tilt is held inside touchdown_max_tilt_deg of the deck normal",
        ge=0.0,
    )
    track_max_lean_deviation_deg: float = param(
        90.0,
        "in stage C above 4 m (not committed), the commanded tilt deviates at most this from the predicted wind lean, so a centred "
        "pad stays in the camera's view; 90 disables",
        gt=0.0,
        le=90.0,
    )
    waveoff_climb_m: float = param(0.5, "a wave-off climbs this far above final_descent_height_m, then descends to wait again", ge=0.0)
    yaw_to_wind_min_lean_deg: float = param(
        90.0,
        "outside the rendezvous, while the predicted wind lean exceeds this, yaw so that it lies along the body's y axis "
        "(the camera's wide axis); 90 disables",
        gt=0.0,
        le=90.0,
    )
    yaw_to_wind_rate_dps: float = param(10.0, "the largest yaw rate of that turn (deg/s)", gt=0.0)


@dataclass(frozen=True, slots=True)
class TouchdownConfig(Section):
    """[touchdown]: what counts as landed on the moving deck."""

    pad_radius_m: float = param(1.0, "feet must be inside this radius of the pad centre", gt=0.0)
    max_vertical_speed_mps: float = param(1.0, "largest vertical speed relative to the deck", gt=0.0)
    max_tilt_deg: float = param(15.0, "largest tilt relative to the deck", gt=0.0, lt=90.0)
    leg_height_m: float = param(0.1, "CG height above the feet", ge=0.0)


@dataclass(frozen=True, slots=True)
class EkfConfig(Section):
    """[estimator.ekf]: the paper's inertial and BFI filters."""

    accel_noise_std_mps2: float = param(0.5, "process noise of the quadrotor inertial filter", gt=0.0)
    ship_accel_noise_std_mps2: float = param(0.1, "constant-velocity ship process noise", gt=0.0)
    relative_accel_noise_std_mps2: float = param(0.6, "process noise of the BFI relative filter", gt=0.0)
    gate_probability: float = param(0.999, "chi-square gate probability for updates", gt=0.0, lt=1.0)
    relative_prediction: str = param(
        "accelerometer",
        "BFI prediction input: the accelerometer's specific force or the paper's thrust + drag model",
        choices=("accelerometer", "thrust"),
    )
    relative_vertical_accel_noise_std_mps2: float = param(
        0.1, "vertical process noise of the BFI filter (the vehicle's; the deck's heave is the oscillator's, deck_heave_*)", gt=0.0
    )
    tag_position_std_m: float = param(0.03, "assumed std of a tag's relative position, per axis", gt=0.0)
    tag_attitude_std_deg: float = param(1.0, "assumed std of a tag's relative attitude (acts on the tag's offset from the pad)", ge=0.0)
    attitude_std_deg: float = param(0.5, "assumed std of reported roll/pitch when the IMU record has no attitude_cov", gt=0.0)
    yaw_rate_noise_std_radps: float = param(0.005, "assumed z-gyro noise per sample, for the BFI rotation", ge=0.0)
    heading_bias_std_deg: float = param(30.0, "assumed spread of the (unestimated) heading bias: reported variance", ge=0.0)
    initial_velocity_std_mps: float = param(3.0, "prior velocity std of the quadrotor and ship filters", gt=0.0)
    history_s: float = param(1.0, "BFI filter history kept to apply late tag detections at their exposure time", gt=0.0, le=10.0)
    max_consecutive_rejects: int = param(10, "after this many gated-out updates in a row, a filter re-initialises", ge=1)
    min_tag_span_s: float = param(
        0.25, "the relative estimate is reported valid once tags have been tracked this long since it was initialised", ge=0.0
    )
    max_coast_std_m: float = param(
        0.3, "the relative estimate is reported invalid once its horizontal or vertical position std exceeds this", gt=0.0
    )
    deck_heave_period_s: float = param(
        7.5,
        "natural period, s, of the damped-oscillator model of the pad's vertical motion (heave plus roll and pitch at the pad) "
        "in the BFI filter's vertical channel; 0 = no model (the deck's vertical acceleration is white process noise only)",
        ge=0.0,
    )
    deck_heave_damping: float = param(0.1, "damping ratio of that oscillator", gt=0.0)
    deck_heave_std_m: float = param(
        0.8, "stationary std of the pad's vertical motion the oscillator expects, m (sea state 4 at a pad 20 m from the centre)", gt=0.0
    )
    deck_tilt_periods_s: Vec2 = param(
        (8.0, 8.0),
        "natural periods, s, of damped-oscillator models of the deck's tilt about the pad's x (pitch) and y (roll) axes, "
        "measured by the tags' attitude; 0 = no model (the pad attitude is the last measured one)",
        ge=0.0,
        length=2,
    )
    deck_tilt_damping: Vec2 = param((0.2, 0.2), "damping ratios of those oscillators (x, y)", gt=0.0, length=2)
    deck_tilt_std_deg: Vec2 = param((1.0, 3.0), "stationary std of the deck's tilt the oscillators expect (x, y), deg", gt=0.0, length=2)
    vertical_accel_noise_std_mps2: float = param(
        0.5, "vertical process noise of the quadrotor inertial filter, (m/s^2)/sqrt(Hz) like accel_noise_std_mps2", gt=0.0
    )
    accel_bias_walk_std_mps2: float = param(
        1e-4,
        "random walk of the quadrotor filter's accelerometer bias states, m/s^2/sqrt(s) (start: [estimator.sensors] accel_bias_std_mps2)",
        gt=0.0,
    )


@dataclass(frozen=True, slots=True)
class SensorBeliefsConfig(Section):
    """[estimator.sensors]: the sensor models the estimators assume (the world's are [imu], [gps], [ship_gps], [tag])."""

    imu_rate_hz: float = param(100.0, "IMU sample rate", gt=0.0)
    gyro_noise_std_radps: float = param(0.005, "white gyro noise per sample", ge=0.0)
    gyro_bias_std_radps: float = param(0.002, "std of the gyro bias at start", ge=0.0)
    accel_noise_std_mps2: float = param(0.05, "white accelerometer noise per sample", ge=0.0)
    accel_bias_std_mps2: float = param(0.02, "std of the accelerometer bias at start", ge=0.0)
    attitude_noise_std_deg: float = param(0.5, "white noise on reported roll and pitch", ge=0.0)
    yaw_noise_std_deg: float = param(1.0, "white noise on reported (magnetometer) yaw", ge=0.0)
    gps_noise_std_m: Vec2 = param((0.5, 1.0), "quadrotor GPS white noise std (horizontal, vertical)", ge=0.0, length=2)
    gps_bias_std_m: Vec2 = param((3.5, 1.0), "quadrotor GPS bias steady-state std (horizontal per axis, vertical)", ge=0.0, length=2)
    gps_bias_tau_s: float = param(300.0, "quadrotor GPS bias correlation time", gt=0.0)
    gps_velocity_noise_std_mps: float = param(0.1, "quadrotor GPS white velocity noise (when it reports velocity)", ge=0.0)
    ship_gps_noise_std_m: Vec2 = param((0.5, 1.0), "ship GPS white noise std (horizontal, vertical)", ge=0.0, length=2)
    ship_gps_bias_std_m: Vec2 = param((3.5, 1.0), "ship GPS bias steady-state std (horizontal per axis, vertical)", ge=0.0, length=2)
    ship_gps_bias_tau_s: float = param(300.0, "ship GPS bias correlation time", gt=0.0)
    ship_gps_velocity_noise_std_mps: float = param(0.1, "ship GPS white velocity noise (when it reports velocity)", ge=0.0)
    tag_position_noise_std_m: float = param(0.03, "std of a tag's relative position (fgo)", ge=0.0)
    tag_attitude_noise_std_deg: float = param(1.0, "std of a tag's relative attitude (fgo)", ge=0.0)
    baro_noise_std_m: float = param(0.2, "barometer white noise, m of altitude", ge=0.0)
    baro_drift_std_m: float = param(1.0, "barometer drift steady-state std, m of altitude (its zero is unknown: estimated)", ge=0.0)
    baro_drift_tau_s: float = param(120.0, "barometer drift correlation time", gt=0.0)


@dataclass(frozen=True, slots=True)
class FgoConfig(Section):
    """[estimator.fgo]: GTSAM factor-graph estimators."""

    lag_s: float = param(
        1.0,
        "fixed-lag window of the smoother, s; tag detections up to this late are still used",
        gt=0.0,
        limit_le=30.0,
    )
    keyframe_rate_hz: float = param(
        20.0,
        "keyframes per second of fgo; at the camera rate each tag frame gets a keyframe of its own",
        gt=0.0,
        limit_le=200.0,
    )
    heading_bias_walk_std_dps: float = param(
        0.25,
        "random walk of the heading bias, deg/sqrt(s) (a Gauss-Markov bias of std s and time constant tau: s sqrt(2 / tau))",
        gt=0.0,
    )
    accel_bias_walk_std_mps2: float = param(
        1e-4,
        "random walk of the accelerometer bias, m/s^2/sqrt(s); the simulator's are constant: give a real IMU's bias instability",
        gt=0.0,
    )
    gyro_bias_walk_std_radps: float = param(1e-5, "random walk of the gyro bias, rad/s/sqrt(s)", gt=0.0)
    imu_integration: str = param(
        "trapezoid",
        "how an IMU sample enters the preintegration: 'trapezoid' holds the mean of two consecutive samples over the interval "
        "between them (samples are values at their stamp); 'hold' holds each sample over the interval it closes (interval means)",
        choices=("trapezoid", "hold"),
    )
    attitude_reports: str = param(
        "all",
        "which autopilot attitude reports enter the graph: the one at each keyframe, or all of them, carried to their keyframe "
        "with the gyro and averaged (right for white report noise; use 'keyframe' for a real autopilot's correlated attitude)",
        choices=("keyframe", "all"),
    )
    tag_robust_k: float = param(
        3.5,
        "Huber threshold of the tag factors, on the norm of the whitened 6-D residual (3.5 ~ sqrt(chi2_6(0.95)): inliers at full weight)",
        gt=0.0,
    )
    gate_probability: float = param(0.999, "chi-square gate probability for tag factors", gt=0.0, lt=1.0)
    heading_bias_prior_std_deg: float = param(30.0, "prior std of the heading bias at start (mean 0)", gt=0.0)
    ship_sideslip_std_mps: float = param(
        0.3,
        "prior on the ship's sideways (starboard) velocity at its centre of motion, per keyframe at 10 Hz (scaled with the "
        "keyframe interval, so the prior is as firm per second at any rate)",
        gt=0.0,
    )
    ship_heave_rate_std_mps: float = param(
        1.0,
        "prior on the pad's vertical (deck-normal) velocity, per keyframe at 10 Hz (scaled likewise): the deck heaves about a "
        "mean. Not used with the heave oscillator on (deck_heave_period_s > 0)",
        gt=0.0,
    )
    ship_prior_point_M_m: Vec3 | None = param(
        None,
        "the deck point P (from the pad, pad axes) whose pose and twist the graph estimates under the motion prior, m; "
        "unset, the ship's roll-axis point below the pad, (-x, 0, -z) for pad_offset_M_m = (x, y, z); (0, 0, 0): the pad",
        length=3,
    )
    pad_offset_M_m: Vec3 = param(
        (0.0, -20.0, 5.0), "the landing pad from the ship's centre of motion (starboard, fwd, up), m, as the deck model assumes", length=3
    )
    deck_tilt_periods_s: Vec2 = param(
        (5.0, 9.0),
        "natural periods, s, of damped-oscillator priors on the deck's tilt about the pad's x (pitch) and y (roll) axes "
        "(factors.deck_tilt_error); (0, 0) puts a mean-0 prior on the roll and pitch rates instead",
        ge=0.0,
        length=2,
    )
    deck_tilt_damping: Vec2 = param((0.3, 0.1), "damping ratios of those oscillators (x, y), [ship.deck] damping_ratio", ge=0.0, length=2)
    deck_tilt_accel_psd: Vec2 = param(
        (1e-4, 1e-4),
        "power spectral density of the tilt oscillators' forcing (x, y), rad^2/s^3; a stationary tilt std sigma needs 4 zeta w0^3 sigma^2",
        gt=0.0,
        length=2,
    )
    deck_heave_period_s: float = param(
        7.5,
        "natural period, s, of a damped-oscillator prior on the deck point's heave velocity (factors.heave_oscillator_factor), "
        "in place of the mean-0 heave-rate prior (ship_heave_rate_std_mps); 0 = off",
        ge=0.0,
    )
    deck_heave_damping: float = param(0.2, "damping ratio of that oscillator", ge=0.0)
    deck_heave_rate_psd: float = param(
        0.2,
        "power spectral density of the heave oscillator's forcing, (m/s)^2/s^3; a stationary heave-rate std s needs 4 zeta w0^3 s^2",
        gt=0.0,
    )
    ship_angular_accel_psd: Vec3 = param(
        (0.002, 0.002, 1e-4),
        "white-noise-on-acceleration (WNOA) power spectral density of the ship's roll, pitch and yaw acceleration, rad^2/s^3",
        gt=0.0,
        length=3,
    )
    ship_linear_accel_psd: Vec3 = param(
        (1e-5, 1e-5, 1.0),
        "WNOA power spectral density of the deck point P's body acceleration (x, y, z), m^2/s^3; stiff horizontally, "
        "since P follows the ship's smooth track (a ship that changes speed needs more)",
        gt=0.0,
        length=3,
    )
    marginalize_quantum_s: float = param(
        2.0,
        "smoother timestamps are quantised to this, s, so marginalisation is batched: one slow update per quantum",
        gt=0.0,
    )
    relinearize_threshold: float = param(0.05, "ISAM2 relinearisation threshold of rotations, rates and biases (rad)", gt=0.0)
    relinearize_threshold_m: float = param(
        1.0, "ISAM2 relinearisation threshold of positions and velocities (m, m/s); GPS biases (linear) never", gt=0.0
    )
    relinearize_skip: int = param(10, "ISAM2 relinearisation skip", ge=1)
    ship_init_wait_s: float = param(1.5, "ship GPS fixes to collect before initialising the ship's course", ge=0.0)
    max_speed_mps: float = param(60.0, "an estimated speed above this is a divergence: reset", gt=0.0)
    batch_iterations: int = param(8, "Gauss-Newton iterations of fgo-batch", ge=1, limit_le=100)
    batch_keyframe_rate_hz: float = param(
        10.0, "keyframes per second of fgo-batch (its tag factors come from smoothed states)", gt=0.0, limit_le=200.0
    )
    batch_causal_solve_every: int = param(
        10, "fgo-batch's causal pass (initial values, tag gate) updates its smoother every this many keyframes", ge=1
    )
    batch_tag_passes: int = param(
        1,
        "fgo-batch solves, each with the tag factors rebuilt from the previous solution (the first: the causal pass's)",
        ge=1,
        limit_le=10,
    )


@dataclass(frozen=True, slots=True)
class WindEstimatorConfig(Section):
    """[estimator.wind]: the wind observer both estimators run (``shipnav.estimation.wind``, docs/wind.md)."""

    enabled: bool = param(True, "run the wind observer (off: the estimate reports no wind, zeros with a huge variance)")
    rate_hz: float = param(10.0, "update rate: the accelerometer is averaged over each 1 / rate_hz", gt=0.0, le=1000.0)
    gust_std_mps: float = param(1.5, "gust scale: std of the wind's wander about its mean, per horizontal axis", gt=0.0)
    gust_tau_s: float = param(5.0, "gust scale: correlation time; the wind is a random walk of intensity 2 gust_std^2 / gust_tau", gt=0.0)
    initial_std_mps: float = param(10.0, "prior std of the horizontal wind, per axis", gt=0.0)
    vertical_std_mps: float = param(0.5, "the vertical wind is held at zero with this std (reported, and a noise of the update)", ge=0.0)
    specific_force_std_mps2: float = param(
        0.02, "std of the drag model's error on the averaged horizontal specific force (beside the accelerometer noise)", gt=0.0
    )
    accel_bias_walk_std_mps2: float = param(1e-4, "random walk of the horizontal accelerometer bias states, per sqrt(s)", ge=0.0)
    heading_bias_walk_std_dps: float = param(
        0.25, "random walk of the heading bias state (ekf only: fgo hands the observer its own heading bias), per sqrt(s)", ge=0.0
    )
    gate_probability: float = param(0.9999, "chi-square gate of an update", gt=0.0, lt=1.0)
    max_consecutive_rejects: int = param(20, "after this many gated-out updates in a row the observer re-initialises", ge=1)


@dataclass(frozen=True, slots=True)
class EstimatorConfig(Section):
    """[estimator]: per-estimator tables."""

    ekf: EkfConfig = param(EkfConfig, "the paper's EKF")
    fgo: FgoConfig = param(FgoConfig, "factor graphs")
    sensors: SensorBeliefsConfig = param(SensorBeliefsConfig, "the sensor models both estimators assume")
    wind: WindEstimatorConfig = param(WindEstimatorConfig, "the wind observer both estimators run")


@dataclass(frozen=True, slots=True)
class SimConfig(Section):
    """[sim]: how the truth simulator steps and records."""

    truth_rate_hz: float = param(50.0, "rate of the truth records (quadrotor, ship, wind, sensor biases)", gt=0.0, limit_le=1000.0)
    wind_rate_hz: float = param(50.0, "update rate of the Dryden gust filter (held between updates)", gt=0.0, limit_le=1000.0)


@dataclass(frozen=True, slots=True)
class Scenario(Section):
    """A whole scenario: one TOML file (``shipnav/scenarios/*.toml``, or a file of the user's)."""

    scenario: ScenarioInfo = param(ScenarioInfo, "what the run is")
    datum: DatumConfig = param(DatumConfig, "origin of E")
    quadrotor: QuadrotorConfig = param(QuadrotorConfig, "truth vehicle")
    vehicle: VehicleConfig = param(VehicleConfig, "the nominal vehicle of the controllers and estimators")
    inner_loop: InnerLoopConfig = param(InnerLoopConfig, "autopilot stand-in")
    ship: ShipConfig = param(ShipConfig, "ship track and deck motion")
    wind: WindConfig = param(WindConfig, "wind")
    imu: ImuConfig = param(ImuConfig, "IMU")
    gps: GpsConfig = param(GpsConfig, "quadrotor GPS")
    ship_gps: GpsConfig = param(GpsConfig, "ship GPS")
    baro: BaroConfig = param(BaroConfig, "quadrotor barometer")
    tag: TagConfig = param(TagConfig, "AprilTags and the synthetic detector")
    camera: CameraConfig = param(CameraConfig, "camera")
    initial: InitialConfig = param(InitialConfig, "initial conditions")
    control: ControlConfig = param(ControlConfig, "controllers")
    mission: MissionConfig = param(MissionConfig, "mission state machine")
    touchdown: TouchdownConfig = param(TouchdownConfig, "touchdown")
    estimator: EstimatorConfig = param(EstimatorConfig, "estimators")
    sim: SimConfig = param(SimConfig, "truth simulator")

    def check(self) -> None:
        if not self.scenario.beyond_limits:
            _check_limits(self, "")
        if self.inner_loop.rate_hz * self.quadrotor.physics_dt_s > 1.0 + 1e-9:
            raise ConfigError(
                f"inner_loop.rate_hz ({self.inner_loop.rate_hz}) must be <= 1 / quadrotor.physics_dt_s "
                f"({1.0 / self.quadrotor.physics_dt_s:g}): the inner loop runs on physics steps"
            )
        if self.ship.speed_mps >= self.control.approach_speed_mps:
            raise ConfigError(
                f"ship.speed_mps ({self.ship.speed_mps}) must be below control.approach_speed_mps "
                f"({self.control.approach_speed_mps}): the rendezvous assumes v_m > |v_s|"
            )


def _check_limits(section: Section, prefix: str) -> None:
    """The resource limits (``limit_ge``, ``limit_le``) of every field below ``section``."""
    for f in dataclasses.fields(section):  # type: ignore[arg-type]
        value = getattr(section, f.name)
        items = value if isinstance(value, tuple) and value and isinstance(value[0], Section) else (value,)
        for i, item in enumerate(items):
            if isinstance(item, Section):
                _check_limits(item, f"{prefix}{f.name}{f'[{i}]' if items is value else ''}.")
        lo, hi = f.metadata.get("limit_ge"), f.metadata.get("limit_le")
        if (lo is None and hi is None) or not isinstance(value, (int, float)):
            continue
        if (lo is not None and value < lo) or (hi is not None and value > hi):
            bound = f">= {lo:g}" if lo is not None and value < lo else f"<= {hi:g}"
            raise ConfigError(
                f"{prefix}{f.name} = {value:g} is past its resource limit ({bound}, what a run affords on a 2-core 24 GiB machine); "
                f"set scenario.beyond_limits = true to run it anyway"
            )
