"""The numpy mirror of the c_runtime kernels, operation for operation: kernels.py (float32,
src/qp_*.c) and qkernels.py (integer, src/qp_q*.c).

The files live beside the C they specify, but the package is quadpilot.export.mirror: the
exporter executes the mirror (constant folding, the reference, activation tables), and the
layering lets export import nothing downstream of it. The mirror imports numpy only."""
