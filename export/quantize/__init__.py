"""Post-training integer quantisation of a policy (`quadpilot export c --quantize`).

partition.py splits the float program into head / core / tail; scales.py derives scales and
fixed-point multipliers; qprogram.py quantises the core; boundary.py turns the head and the
tail into the integer input quantiser and output map; qreference.py is the integer
reference (the bit oracle) over c_runtime/mirror/qkernels.py, the numpy mirror of the C
integer kernels; qdq_onnx.py writes the QDQ ONNX model for onnxruntime; calibration.py
(input ranges) and sim_calibration.py (flights over the envelope) feed it; accuracy.py
(held-out rows and flights) and closed_loop.py (quantised vs float random starts, at the end
of every export) judge it.
"""
