"""A motion-capture feed for PX4 SITL: SIH's ground truth sent back as external vision.

Labs fly learned controllers on PX4 with a motion-capture system, not GPS: EKF2 fuses its
poses (external vision, `EKF2_EV_CTRL`) and the estimate is good to millimetres. `--estimate
mocap` builds that room around SIH: every HIL_STATE_QUATERNION PX4 streams (SIH's truth:
latitude and longitude in 1e-7 deg, about 1.1 cm north and 0.75 cm east at SIH's home,
altitude in mm, velocity in cm/s, the attitude quaternion) goes straight back as an ODOMETRY
message (frame LOCAL_NED, estimator VISION; position, velocity and attitude; no covariance, so
EKF2 takes `EKF2_EVP_NOISE`, `EKF2_EVV_NOISE` and `EKF2_EVA_NOISE`). The frame's origin is the
truth where the vehicle stands at boot, given to EKF2 with SET_GPS_GLOBAL_ORIGIN (altitude 0:
`send_origin`), so PX4's modes that need a global position (Hold) have one; GPS fusion is off,
the height reference is vision, the barometer unused. PX4 stamps each sample when it arrives
(no TIMESYNC), so the feed's latency is one loopback round trip and PX4's stream scheduling;
`EKF2_EV_DELAY` stays 0. No noise is added: the truth's own quantisation (above) is the feed's
noise. EKF2 takes roll and pitch from its IMU alone, whatever the feed says (firmware_sim/PX4.md).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from quadpilot.firmware_sim.px4_params import Px4Param

EARTH_RADIUS_M = 6371000.0
"""PX4's CONSTANTS_RADIUS_OF_EARTH (geo.h), the sphere of its map projection."""

ESTIMATES = ("gps", "mocap")
MOCAP_HZ = 100
"""The feed's rate (one pose per HIL_STATE_QUATERNION): motion-capture systems run 100-360 Hz;
SIH publishes its truth at 250 Hz."""

MOCAP_PARAMS = (
    Px4Param("EKF2_GPS_CTRL", 0, "no GNSS fusion: the mocap frame is the position reference"),
    Px4Param("EKF2_EV_CTRL", 15, "external vision: horizontal position (1), vertical position "
             "(2), velocity (4) and yaw (8)"),
    Px4Param("EKF2_HGT_REF", 3, "height reference: vision"),
    Px4Param("EKF2_BARO_CTRL", 0, "no barometer height"),
    Px4Param("EKF2_EVP_NOISE", 0.01, "1 cm position noise (the parameter's minimum; the feed's "
             "quantisation is under 1.1 cm)"),
    Px4Param("EKF2_EVV_NOISE", 0.02, "2 cm/s velocity noise (the feed's resolution is 1 cm/s)"),
    Px4Param("EKF2_EVA_NOISE", 0.05, "0.05 rad heading noise (the parameter's minimum)"),
)
"""Set over MAVLink with the flight's parameters, before the origin and the first sample."""


@dataclass(frozen=True)
class Origin:
    lat_deg: float
    lon_deg: float
    alt_m: float


def ned_from_geodetic(lat_deg: float, lon_deg: float, alt_m: float, origin: Origin):
    """PX4's MapProjection::project (azimuthal equidistant on EARTH_RADIUS_M), NED metres."""
    lat, lon = math.radians(lat_deg), math.radians(lon_deg)
    ref_lat, ref_lon = math.radians(origin.lat_deg), math.radians(origin.lon_deg)
    cos_d_lon = math.cos(lon - ref_lon)
    arg = math.sin(ref_lat) * math.sin(lat) + math.cos(ref_lat) * math.cos(lat) * cos_d_lon
    c = math.acos(max(-1.0, min(1.0, arg)))
    k = 1.0 if abs(c) < 1e-12 else c / math.sin(c)
    north = k * (math.cos(ref_lat) * math.sin(lat) - math.sin(ref_lat) * math.cos(lat) * cos_d_lon)
    east = k * math.cos(lat) * math.sin(lon - ref_lon)
    return north * EARTH_RADIUS_M, east * EARTH_RADIUS_M, -(alt_m - origin.alt_m)


def has_position(truth_msg) -> bool:
    """Whether a HIL_STATE_QUATERNION carries SIH's position: PX4's stream sends once either the
    attitude or the position topic exists, and copies a zeroed struct for the other
    (HIL_STATE_QUATERNION.hpp), so latitude and longitude 0 are no position, not a place."""
    return truth_msg is not None and (truth_msg.lat, truth_msg.lon) != (0, 0)


def origin_of(truth_msg) -> Origin:
    """The mocap frame's origin: where a HIL_STATE_QUATERNION puts the vehicle."""
    return Origin(truth_msg.lat * 1e-7, truth_msg.lon * 1e-7, truth_msg.alt * 1e-3)


def send_origin(mav, target_system: int, origin: Origin) -> None:
    """SET_GPS_GLOBAL_ORIGIN at the frame's latitude and longitude and altitude 0, the floor
    as PX4's altitude reference (as mocap set-ups set it): with vision as its height
    reference this EKF2 keeps -z of the feed as the altitude (ev_height_control.cpp,
    resetAltitudeTo(-measurement)), so PX4's local z is the feed's z only over a 0 m origin."""
    mav.set_gps_global_origin_send(target_system, round(origin.lat_deg * 1e7),
                                   round(origin.lon_deg * 1e7), 0)


def send_pose(mav, mavlink, truth_msg, origin: Origin, time_usec: int) -> tuple:
    """One ODOMETRY from one HIL_STATE_QUATERNION: position NED in the mocap frame, the body
    FRD -> NED quaternion, velocity NED, no covariance (NaN: EKF2's parameters apply)."""
    north, east, down = ned_from_geodetic(truth_msg.lat * 1e-7, truth_msg.lon * 1e-7,
                                          truth_msg.alt * 1e-3, origin)
    nan = float("nan")
    covariance = [nan] + [0.0] * 20
    mav.odometry_send(time_usec, mavlink.MAV_FRAME_LOCAL_NED, mavlink.MAV_FRAME_LOCAL_NED,
                      north, east, down, list(truth_msg.attitude_quaternion),
                      truth_msg.vx * 0.01, truth_msg.vy * 0.01, truth_msg.vz * 0.01,
                      nan, nan, nan, covariance, covariance, 0,
                      mavlink.MAV_ESTIMATOR_TYPE_VISION, 100)
    return north, east, down
