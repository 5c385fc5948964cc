"""The mocap feed for PX4 SITL (firmware_sim/px4_mocap.py) without PX4: the projection PX4's
EKF uses, the ODOMETRY message as pymavlink's own parser reads it, integer parameters' wire
encoding. The feed flown in PX4 is in test_px4_sitl.py (marked px4)."""

from __future__ import annotations

import math
import os
import struct

import pytest

from quadpilot.cli import main as quadpilot_main
from quadpilot.firmware_sim.px4_mocap import (EARTH_RADIUS_M, MOCAP_PARAMS, Origin,
                                              has_position, ned_from_geodetic, origin_of,
                                              send_pose)
from quadpilot.firmware_sim.px4_params import Px4Param

SIH_HOME = Origin(47.397742, 8.545594, 488.0)   # SIH's default home (SIH_LOC_LAT0, _LON0, _H0)


def _mavlink():
    os.environ["MAVLINK20"] = "1"
    from pymavlink.dialects.v20 import common
    return common


class _Wire:
    def __init__(self):
        self.data = bytearray()

    def write(self, b):
        self.data += b


def _roundtrip(send):
    m = _mavlink()
    wire = _Wire()
    sender = m.MAVLink(wire, srcSystem=245, srcComponent=190)
    send(sender)
    msgs = m.MAVLink(None).parse_buffer(bytes(wire.data))
    assert len(msgs) == 1
    return msgs[0]


def test_projection_is_pxs_azimuthal_equidistant_near_the_origin():
    d = 1e-5   # degrees: 1.11 m north, 0.75 m east at SIH's home
    north = ned_from_geodetic(SIH_HOME.lat_deg + d, SIH_HOME.lon_deg, SIH_HOME.alt_m, SIH_HOME)
    # acos near 1 costs PX4's formula digits (in double, as PX4 computes it): nanometres.
    assert north == pytest.approx((math.radians(d) * EARTH_RADIUS_M, 0.0, 0.0), abs=1e-8)
    east = ned_from_geodetic(SIH_HOME.lat_deg, SIH_HOME.lon_deg + d, SIH_HOME.alt_m + 1.0,
                             SIH_HOME)
    expect = math.radians(d) * EARTH_RADIUS_M * math.cos(math.radians(SIH_HOME.lat_deg))
    assert east[1] == pytest.approx(expect, abs=1e-8)
    assert abs(east[0]) < 1e-5   # the great circle bends north by micrometres
    assert east[2] == -1.0       # one metre up is -1 m down
    assert ned_from_geodetic(*(SIH_HOME.lat_deg, SIH_HOME.lon_deg, SIH_HOME.alt_m),
                             SIH_HOME) == (0.0, 0.0, 0.0)


class _Truth:
    """A HIL_STATE_QUATERNION as PX4 fills it from SIH's ground truth."""
    lat = round((SIH_HOME.lat_deg + 2e-6) * 1e7)
    lon = round((SIH_HOME.lon_deg - 3e-6) * 1e7)
    alt = round((SIH_HOME.alt_m + 1.25) * 1e3)
    attitude_quaternion = [0.7071, 0.0, 0.0, 0.7071]
    vx, vy, vz = 12, -3, -50     # cm/s NED


def test_pose_is_an_odometry_px4_routes_to_ekf2s_external_vision():
    m = _mavlink()
    sent = []
    msg = _roundtrip(lambda mav: sent.append(send_pose(mav, m, _Truth, SIH_HOME, 1234)))
    assert msg.get_type() == "ODOMETRY"
    # PX4's mavlink_receiver publishes VISION (not MOCAP, which EKF2 does not read) to
    # vehicle_visual_odometry; LOCAL_NED is taken as POSE_FRAME_NED, fused without rotation.
    assert msg.estimator_type == m.MAV_ESTIMATOR_TYPE_VISION
    # child frame LOCAL_NED: PX4 takes the velocity as VELOCITY_FRAME_NED.
    assert msg.frame_id == m.MAV_FRAME_LOCAL_NED and msg.child_frame_id == m.MAV_FRAME_LOCAL_NED
    assert (msg.x, msg.y, msg.z) == pytest.approx(sent[0], abs=1e-6)
    assert sent[0][0] == pytest.approx(0.2224, abs=1e-3) and sent[0][2] == pytest.approx(-1.25)
    assert list(msg.q) == pytest.approx(_Truth.attitude_quaternion, abs=1e-7)
    assert (msg.vx, msg.vy, msg.vz) == pytest.approx((0.12, -0.03, -0.5), abs=1e-7)
    # No covariance (NaN first): EKF2 uses EKF2_EVP_NOISE / EVV_NOISE / EVA_NOISE.
    assert math.isnan(msg.pose_covariance[0]) and math.isnan(msg.velocity_covariance[0])
    assert math.isnan(msg.rollspeed)
    assert msg.time_usec == 1234


def test_a_truth_without_a_position_is_no_origin():
    """PX4 sends HIL_STATE_QUATERNION once SIH's attitude exists, its position zeroed until
    then: the feed's origin waits for a real one (0, 0 would put the room 5,000 km away)."""
    class _AttitudeOnly(_Truth):
        lat = lon = alt = 0
    assert not has_position(_AttitudeOnly) and not has_position(None)
    assert has_position(_Truth)
    assert origin_of(_Truth).lat_deg == pytest.approx(SIH_HOME.lat_deg + 2e-6, abs=1e-9)


def test_integer_parameters_travel_as_their_int32_bytes():
    m = _mavlink()
    ev_ctrl = next(p for p in MOCAP_PARAMS if p.name == "EKF2_EV_CTRL")
    assert ev_ctrl.is_integer and not Px4Param("X", 1.0, "").is_integer
    msg = _roundtrip(lambda mav: mav.param_set_send(1, 1, b"EKF2_EV_CTRL", ev_ctrl.wire_value(),
                                                    m.MAV_PARAM_TYPE_INT32))
    # PX4 copies param_value's four bytes into the INT32 (mavlink_parameters.cpp).
    assert struct.unpack("<i", struct.pack("<f", msg.param_value))[0] == ev_ctrl.value == 15
    assert msg.param_value == ev_ctrl.wire_value()   # the echo PX4 sends back compares equal
    assert Px4Param("X", 0.1, "").wire_value() == struct.unpack("<f", struct.pack("<f", 0.1))[0]


def test_a_bad_estimate_is_one_line(capsys, tmp_path):
    with pytest.raises(SystemExit) as e:
        quadpilot_main(["px4-sitl", "--px4", str(tmp_path), "--scenario", "hover",
                        "--controller", "stock", "--estimate", "vicon"])
    assert e.value.code == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "--estimate" in err[0]


def test_a_run_dir_that_is_a_file_is_one_line(capsys, tmp_path):
    not_a_folder = tmp_path / "run"
    not_a_folder.write_text("x")
    code = quadpilot_main(["px4-sitl", "--px4", str(tmp_path), "--scenario", "hover",
                           "--controller", "stock", "--run-dir", str(not_a_folder)])
    assert code == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "--run-dir" in err[0]
    assert not_a_folder.read_text() == "x"


def test_build_python_is_put_on_path_as_given_not_as_its_symlink_resolves(tmp_path):
    """A venv's python is a symlink to the base interpreter: PATH must get the venv's bin
    (where PX4's build requirements are), not the base interpreter's folder."""
    import sys

    from quadpilot.firmware_sim.px4_process import MODULE, build
    venv_bin = tmp_path / "venv" / "bin"
    venv_bin.mkdir(parents=True)
    (venv_bin / "python").symlink_to(sys.executable)
    tree = tmp_path / "px4"
    tree.mkdir()
    (tree / "Makefile").write_text(
        "px4_sitl_default:\n\t@command -v python > which_python.txt\n"
        f"\t@mkdir -p build/px4_sitl_default/bin && touch build/px4_sitl_default/bin/px4-{MODULE}"
        "\n")
    build(tree, {}, tmp_path / "build.log", str(venv_bin / "python"))
    assert (tree / "which_python.txt").read_text().strip() == str(venv_bin / "python")


def test_a_reused_run_dir_does_not_carry_the_last_flights_parameters(tmp_path):
    """PX4 SITL imports parameters.bson (or its backup) from its working folder at boot (rcS):
    a mocap flight's EKF2_GPS_CTRL 0 left there would fly the next GPS flight without GPS.
    The stand-in for bin/px4 reports what it would import."""
    from quadpilot.firmware_sim.px4_process import BUILD, Px4Process
    bin_dir = tmp_path / "px4" / BUILD / "bin"
    bin_dir.mkdir(parents=True)
    fake = bin_dir / "px4"
    fake.write_text('#!/bin/sh\ncd "$5" && ls parameters*.bson 2>/dev/null; echo booted\n')
    fake.chmod(0o755)
    run = tmp_path / "run"
    run.mkdir()
    for name in ("parameters.bson", "parameters_backup.bson"):
        (run / name).write_bytes(b"EKF2_GPS_CTRL=0")
    px4 = Px4Process(tmp_path / "px4", run, 0)
    px4.start()
    try:
        px4.wait_for_log("booted", 10.0)
    finally:
        px4.stop()
    assert px4.log_text().split() == ["booted"]
