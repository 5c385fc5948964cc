"""quadpilot.c_runtime: the C kernels of generated policies (data) and the ctypes loader that
builds and calls a generated policy folder (ctypes_policy.py). The numpy mirror of the kernels
sits in mirror/ but is installed as quadpilot.export.mirror (see README.md, "Python beside
the C")."""
