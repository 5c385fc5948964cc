"""ONNX program -> dependency-free C99 (policy.h, policy.c) calling the c_runtime kernels.

One generator (generator.py), two back ends: floating.py (a float program: straight-line
float kernel calls, each step's C from its op module in export/ops/) and integer.py (a
quantised program: the integer core and its fixed-point boundaries). Both share, through
frame.py, the stamp, policy.h with the float API and the contract's macros, the preamble of
policy.c and the two public entries; `Names` (names.py) spells every public symbol, macro
and file name from one prefix (`--prefix NAME`), for either back end, so two policies, float
or integer, link into one firmware. buffers.py plans the activation memory; c_format.py
spells constants; context.py is the state of one float policy.c while it is written.
"""
