"""Flash and RAM of the PIL image, each byte attributed to its part, from the linker map.

The image is linked with --gc-sections from one object per source file, so the map's memory
section lists exactly the input sections kept and the object each came from. Parts:
  policy       the exported policy.c and the c_runtime kernels it calls
  observation  c_runtime's observation builder (state + target -> observation)
  mavlink      fw_link.c + fw_stream.c: the generated MAVLink code inlined there (framing,
               CRC, signing/SHA-256, packing, the message CRC table) and its thin glue;
               fw_mavlink_crc.c: the CRC-16 lookup table
  core         fw_core.c: validation, failsafe, timers, counters, arming and modes
  services     fw_services.c + fw_params.c: HEARTBEAT, SYS_STATUS, AUTOPILOT_VERSION, the
               parameter table and protocol, commands, mission count, GCS telemetry
  board        the board code (pil/*.c), c_runtime/m4's start-up and semihosting
  libc         the image's own memcpy, memset, memcmp, strlen, strncpy (pil/pil_libc.c: it
               links without newlib) and libgcc
  padding      alignment between sections
"""

from __future__ import annotations

import re
from pathlib import Path

FLASH_SECTIONS = (".text", ".data")  # .data is copied from flash at start-up
RAM_SECTIONS = (".data", ".bss")
_OUTPUT = re.compile(r"^(\.\w+)\s")
_INPUT = re.compile(r"^ (\S+)?\s+0x([0-9a-f]+)\s+0x([0-9a-f]+)\s+(\S+)$")
_PIL_STACK = re.compile(r"PIL_STACK_BYTES = (\d+);")
_PIL_CONFIG = re.compile(r"PIL_CONFIG_BYTES = (\d+);")


def part_of(origin: str) -> str:
    name = Path(origin.split("(")[0]).name
    if origin.endswith(")") or name.endswith(".a"):
        return "libc"
    stem = name.removesuffix(".o")
    if stem == "policy" or (stem.startswith("qp_") and stem != "qp_observation"):
        return "policy"
    if stem == "qp_observation":
        return "observation"
    if stem in ("fw_link", "fw_stream", "fw_mavlink_crc"):
        return "mavlink"
    if stem == "fw_core":
        return "core"
    if stem in ("fw_services", "fw_params"):
        return "services"
    if stem == "pil_libc":
        return "libc"
    return "board"


def parse_map(text: str) -> dict:
    """{"flash": {part: bytes}, "ram": {part: bytes}} from a GNU ld map file."""
    flash: dict[str, int] = {}
    ram: dict[str, int] = {}
    body = text.split("Linker script and memory map", 1)[-1]
    section, pending_name = None, None
    for line in body.splitlines():
        m = _OUTPUT.match(line)
        if m:
            section = m.group(1)
            continue
        if line.startswith(" *fill*") and section in FLASH_SECTIONS:  # alignment padding
            flash["padding"] = flash.get("padding", 0) + int(line.split()[2], 16)
            continue
        m = _INPUT.match(line)
        if m and section is not None and (m.group(1) or pending_name):
            size, origin = int(m.group(3), 16), m.group(4)
            part = part_of(origin)
            if section in FLASH_SECTIONS:
                flash[part] = flash.get(part, 0) + size
            if section in RAM_SECTIONS:
                ram[part] = ram.get(part, 0) + size
            pending_name = None
            continue
        # A long input-section name stands alone; its address, size and file follow.
        stripped = line.strip()
        pending_name = stripped if line.startswith(" .") and " " not in stripped else None
    return {"flash": flash, "ram": ram}


# Flash for everything but the policy and the MAVLink code: 3 KiB until the board answered
# the ground-station microservices (parameters, commands, SYS_STATUS, AUTOPILOT_VERSION) on
# its link like the SITL firmware; 9 KiB since (firmware_sim/README "Flash").
BEYOND_POLICY_AND_MAVLINK_BUDGET = 9 * 1024


def footprint(map_path, linker_script) -> dict:
    parts = parse_map(Path(map_path).read_text())
    script = Path(linker_script).read_text()
    stack = int(_PIL_STACK.search(script).group(1))
    config = int(_PIL_CONFIG.search(script).group(1))  # outside every section: added here
    flash, ram = parts["flash"], parts["ram"]
    static_ram = sum(ram.values())
    return {
        "flash_bytes": sum(flash.values()),
        "ram_bytes": static_ram + stack + config,
        "static_ram_bytes": static_ram,
        "stack_reserved_bytes": stack,
        "config_block_bytes": config,
        "flash_by_part": dict(sorted(flash.items())),
        "ram_by_part": dict(sorted(ram.items())),
        # Everything but the policy and the MAVLink code (BEYOND_POLICY_AND_MAVLINK_BUDGET).
        "flash_beyond_policy_and_mavlink": sum(v for k, v in flash.items()
                                               if k not in ("policy", "mavlink")),
    }
