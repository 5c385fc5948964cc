"""PX4 parameters set over MAVLink, with the reason for each, as the reports record them."""

from __future__ import annotations

import struct
from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class Px4Param:
    name: str
    value: float | int
    """An int for PX4's INT32 parameters (bitmasks, enums), a float for its FLOAT ones: PX4
    refuses a PARAM_SET whose type is not the parameter's."""
    why: str

    @property
    def is_integer(self) -> bool:
        return isinstance(self.value, int) and not isinstance(self.value, bool)

    def wire_value(self) -> float:
        """PARAM_SET / PARAM_VALUE's param_value: the float32, or, for an INT32, its four
        bytes read as a float (MAVLink's byte-wise encoding, which PX4 uses: it copies them)."""
        if self.is_integer:
            return struct.unpack("<f", struct.pack("<i", self.value))[0]
        return float(np.float32(self.value))
