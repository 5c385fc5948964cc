"""The public names of one generated policy, all spelled from one prefix (`--prefix NAME`)."""

from __future__ import annotations

import re
from dataclasses import dataclass

DEFAULT_PREFIX = "quadpilot"
PREFIX = re.compile(r"[A-Za-z][A-Za-z0-9_]{0,30}\Z")


@dataclass(frozen=True)
class Names:
    """Functions `<prefix>_policy[_arena|_q]`, macros `<PREFIX>_*` and types `<prefix>_*`
    (QP_* and qp_* for the default prefix), header guard, file names. Two policies with
    different prefixes link into one program, float or integer alike."""
    prefix: str = DEFAULT_PREFIX

    def __post_init__(self):
        if not PREFIX.match(self.prefix):
            raise ValueError(f"prefix {self.prefix!r} is not a C identifier of 1 to 31 "
                             "characters starting with a letter")
        low = self.prefix.lower()
        if not self.default and (low in ("qp", DEFAULT_PREFIX) or low.startswith("qp_")):
            raise ValueError(f"prefix {self.prefix!r} collides with the default policy's "
                             "names (quadpilot_policy, QP_*, QUADPILOT_POLICY_H) or the "
                             "runtime's (qp_*); choose another")

    @property
    def default(self) -> bool:
        return self.prefix == DEFAULT_PREFIX

    @property
    def macro(self) -> str:
        return "QP" if self.default else self.prefix.upper()

    @property
    def entry(self) -> str:
        return f"{self.prefix}_policy"

    @property
    def stem(self) -> str:
        return "policy" if self.default else f"{self.prefix}_policy"

    @property
    def guard(self) -> str:
        return f"{self.prefix.upper()}_POLICY_H"

    def m(self, name: str) -> str:
        """A public macro: QP_NAME, or PREFIX_NAME."""
        return f"{self.macro}_{name}"

    def symbol(self, name: str) -> str:
        """A public type or other lower-case symbol: qp_name, or prefix_name."""
        return f"{'qp' if self.default else self.prefix}_{name}"
