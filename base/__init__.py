"""The ground floor: what every layer may import (artifacts, resources, command-line helpers).

Nothing here imports another quadpilot layer (tests/test_layers.py checks it).
"""
