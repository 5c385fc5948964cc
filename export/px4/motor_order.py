"""PX4's motor order on the SIH quadrotor against the policy's, from the rotor geometry.

The contract's motors are FL, RL, RR, FR (sim/contract.py ACTION_FIELDS). PX4 numbers the
rotors of the airframe 10040_sihsim_quadx by its CA_ROTORn_PX/PY parameters (body FRD, x
forward, y right): ROMFS/px4fmu_common/init.d-posix/airframes/10040_sihsim_quadx lines 21-30 of
PX4-Autopilot at a048a8e (the fork flown here), which is PX4's standard quad X numbering.
"""

from __future__ import annotations

from quadpilot.sim.contract import ACTION_FIELDS

PX4_ROTORS_FRD = ((1.0, 1.0), (-1.0, -1.0), (1.0, -1.0), (-1.0, 1.0))
"""CA_ROTOR0..3 (PX, PY) of 10040_sihsim_quadx: front-right, rear-left, front-left, rear-right."""

POLICY_MOTORS = ("FL", "RL", "RR", "FR")
"""The contract's motor order, as its action field's frame names it."""

_QUADRANT_FRD = {"FL": (1.0, -1.0), "RL": (-1.0, -1.0), "RR": (-1.0, 1.0), "FR": (1.0, 1.0)}
"""Sign of (x, y) in body FRD of each named corner (front = +x, right = +y)."""


def check_contract_order() -> None:
    frame = ACTION_FIELDS[0].frame
    if f"({', '.join(POLICY_MOTORS)})" not in frame:
        raise ValueError(f"the contract's motor order {frame!r} is not {POLICY_MOTORS}")


def _sign(v: float) -> float:
    return 1.0 if v > 0 else -1.0


def px4_motor_sources(rotors_frd=PX4_ROTORS_FRD) -> tuple[int, ...]:
    """For each PX4 motor i, the index of the policy's motor at the same corner."""
    check_contract_order()
    out = []
    for i, (x, y) in enumerate(rotors_frd):
        corner = [name for name, q in _QUADRANT_FRD.items() if q == (_sign(x), _sign(y))]
        if len(corner) != 1 or x == 0.0 or y == 0.0:
            raise ValueError(f"PX4 rotor {i} at ({x}, {y}) is not at a corner of a quad X")
        out.append(POLICY_MOTORS.index(corner[0]))
    if sorted(out) != [0, 1, 2, 3]:
        raise ValueError(f"PX4 rotors {rotors_frd} do not map one to one onto {POLICY_MOTORS}")
    return tuple(out)


def px4_order_names(rotors_frd=PX4_ROTORS_FRD) -> str:
    return ", ".join(POLICY_MOTORS[j] for j in px4_motor_sources(rotors_frd))
