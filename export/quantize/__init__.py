"""Post-training integer quantisation of a policy (`quadpilot export c --quantize`).

partition.py splits the float program into head / core / tail; scales.py derives scales and
fixed-point multipliers; qprogram.py quantises the core; boundary.py turns the head and the
tail into the integer input quantiser and output map; qkernels.py mirrors the C integer
kernels; qreference.py is the integer reference (the bit oracle); qdq_onnx.py writes the
QDQ ONNX model for onnxruntime; calibration.py and accuracy.py feed and judge it.
"""
