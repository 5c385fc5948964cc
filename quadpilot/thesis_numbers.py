"""The thesis's published numbers that the report sets beside ours (Lopes 2018, chapter 5).

Table 5.1 transcribed from the thesis text (rows are controllers 1-5, columns the rewards); a
test recomputes Table 5.2's p-values from it, which checks the transcription.
"""

TABLE_5_1 = {  # signed steady-state error in m, per axis, reward -> controllers 1..5
    "x": {"rp": [0.054715, -0.014954, -0.076585, -0.028075, 0.105132],
          "rpi": [0.065916, -0.002170, -0.050463, 0.000765, 0.002488],
          "rpid": [0.204001, -0.006162, 0.156412, 0.007941, 0.048477]},
    "y": {"rp": [-0.059785, -0.080096, 0.063982, -0.111841, 0.073506],
          "rpi": [-0.155781, 0.067133, -0.000294, -0.101452, -0.059999],
          "rpid": [0.057550, 0.170720, -0.119025, -0.124181, 0.107981]},
    "z": {"rp": [0.006076, -0.149649, -0.022739, -0.068147, -0.022289],
          "rpi": [-0.108414, -0.004127, 0.050328, -0.146001, -0.084503],
          "rpid": [0.126999, -0.121762, -0.078429, -0.075971, -0.005437]},
}

# One-way ANOVA per axis: (treatment, residual) degrees of freedom and sums of squares.
TABLE_5_2 = {
    "x": {"df": (2, 12), "sum_sq": (0.01954, 0.06225), "mean_sq": (0.009771, 0.005188),
          "F": 1.884, "p": 0.194},
    "y": {"df": (2, 12), "sum_sq": (0.01196, 0.13149), "mean_sq": (0.005982, 0.010957),
          "F": 0.546, "p": 0.593},
    "z": {"df": (2, 12), "sum_sq": (0.01308, 0.03093), "mean_sq": (0.006541, 0.002577),
          "F": 2.538, "p": 0.12},
}

TRAINING = {"steps_to_converge": 10_000_000, "steps_trained": 20_000_000,
            "wall": "about three days (i7-7700 + GTX 1080, three runs in parallel, V-REP/Vortex)"}
