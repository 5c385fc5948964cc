"""The compiler flags PX4 builds modules with, and the ones the generated module adds.

PX4_C_FLAGS: PX4-Autopilot's cmake/px4_add_common_flags.cmake (a048a8e) as GCC gets them for a
C file of a module in px4_sitl_default (C11 in GNU mode, CMakeLists.txt CMAKE_C_STANDARD 11;
-O2 SITL, -Os on NuttX boards); the float flags among them change results
(/work/shared/firmware-flags.md). MODULE_FLAGS come after them in the module's CMakeLists.txt
(GCC: the last flag wins) and give the policy its IEEE-754 semantics back.
"""

PX4_C_FLAGS = (
    "-std=gnu11", "-g", "-fdata-sections", "-ffunction-sections", "-fomit-frame-pointer",
    "-fmerge-all-constants", "-fno-signed-zeros", "-fno-trapping-math", "-freciprocal-math",
    "-fno-math-errno", "-fno-strict-aliasing", "-Wall", "-Wextra", "-Werror", "-Warray-bounds",
    "-Wcast-align", "-Wdisabled-optimization", "-Wdouble-promotion", "-Wfatal-errors",
    "-Wfloat-equal", "-Wformat-security", "-Winit-self", "-Wlogical-op", "-Wpointer-arith",
    "-Wshadow", "-Wuninitialized", "-Wunknown-pragmas", "-Wunused-variable",
    "-Wno-missing-field-initializers", "-Wno-missing-include-dirs", "-Wno-unused-parameter",
    "-fno-builtin-printf", "-fno-strength-reduce", "-Wformat=1", "-Wunused-but-set-variable",
    "-Wno-format-truncation",
)

CORTEX_M7_FLAGS = ("-mcpu=cortex-m7", "-mthumb", "-mfpu=fpv5-d16", "-mfloat-abi=hard", "-Os")
"""PX4's NuttX boards with an M7 (e.g. fmu-v5/v6x): cmake/px4_impl_os.cmake picks these."""

MODULE_FLAGS = ("-ffp-contract=off", "-fno-reciprocal-math", "-fsigned-zeros", "-ftrapping-math")
