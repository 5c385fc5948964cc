"""Post-training integer quantisation of a policy (`quadpilot export c --quantize`).

partition.py splits the float program into head / core / tail; scales.py derives scales and
fixed-point multipliers; qprogram.py quantises the core; boundary.py turns the head and the
tail into the integer input quantiser and output map; qreference.py is the integer
reference (the bit oracle) over c_runtime/mirror/qkernels.py, the numpy mirror of the C
integer kernels; qdq_onnx.py writes the QDQ ONNX model for onnxruntime; calibration.py and
accuracy.py feed and judge it.
"""
