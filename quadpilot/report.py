"""`quadpilot report DIR`: DIR/report.md, DIR/report.json and DIR/figures/*.png from a finished
`quadpilot experiment thesis` folder, every table beside the thesis's numbers and the baseline.

All inputs are loaded and checked before anything is written (quadpilot.report_data); the
numbers of every table also go to report.json, and each table cell is formatted from them.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from quadpilot import report_figures as F
from quadpilot.base.json_doc import json_bytes
from quadpilot.evals import flight_key
from quadpilot.sim.scenarios import SPEEDS_M_S
from quadpilot.report_data import Run, first_crossing, learning_curve, load_experiment
from quadpilot.stats import ALPHA, one_way_anova, tukey_hsd
from quadpilot.thesis_numbers import TABLE_5_1, TABLE_5_2, TRAINING
from quadpilot.sim.contract import INTEGRAL_BAND_M, INTEGRAL_LIMIT_M_S
from quadpilot.sim.vec_env import TaskConfig, max_return
from quadpilot.sim.vehicle import DISTURBANCES, DomainRandomization
from quadpilot.artifacts import atomic_write_bytes, provenance

AXES = "xyz"
TARGET_SS_ERROR_M = 0.02
TARGET_INTEGRAL_SS_ERROR_M = 0.005
HOVER = flight_key("hover", 0.2)


def m(x) -> str:
    """Metres, 5 decimals (10 micrometres): the precision every table uses."""
    return "n/a" if x is None else f"{x:.5f}"


def span(lo_hi, scale: float = 1.0) -> str:
    """A (lo, hi) range as "lo-hi", for the text that names randomisation ranges."""
    return "-".join(f"{v * scale:g}" for v in lo_hi)


def failure(error, limit: int = 80) -> str:
    """A table cell for a failed step: the error's first line, cut short (evals.json keeps it whole)."""
    line = (str(error).strip().splitlines() or ["unknown error"])[0].replace("|", "/")
    return f"n/a ({line if len(line) <= limit else line[:limit - 3] + '...'})"


def table(header: list[str], rows: list[list]) -> str:
    lines = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    lines += ["| " + " | ".join(str(c) for c in row) + " |" for row in rows]
    return "\n".join(lines) + "\n"


class Report:
    def __init__(self, root: Path):
        self.root = root
        self.manifest, self.runs, self.baseline = load_experiment(root)
        self.thesis_runs = [r for r in self.runs if r.variant == ""]
        if not self.thesis_runs:
            raise ValueError(f"{str(root)!r} has no thesis runs (rewards x seeds)")
        self.rewards = sorted({r.reward for r in self.thesis_runs}, key=["rp", "rpi", "rpid"].index)
        self.fig_dir = root / "figures"
        self.md: list[str] = []
        self.data: dict = {}

    def by_reward(self, reward: str, variant: str = "") -> list[Run]:
        return [r for r in self.runs if r.reward == reward and r.variant == variant]

    @property
    def lead(self) -> Run:
        """The controller of the single-controller figures: thesis controller 1 (rp, first seed)."""
        return (self.by_reward("rp") or self.thesis_runs)[0]

    def fig(self, name: str) -> Path:
        return self.fig_dir / name

    def image(self, filename: str, caption: str) -> None:
        self.md.append(f"![{caption}](figures/{filename})\n\n*{caption}*\n\n")

    # -- sections ------------------------------------------------------------------------------
    def summary(self) -> None:
        wall = sum(s.get("wall_s", 0) for s in self.manifest["sessions"])
        sessions = [f"{s['started_utc']}: {len(s['runs_to_do'])} runs in {s.get('wall_s', 0):.0f} s "
                    f"({s['workers']} in parallel, {s['backend']})" for s in self.manifest["sessions"]]
        ss = np.array([r.evals["flights"][HOVER]["ss_abs_error_m"] for r in self.thesis_runs])
        mean_ss, max_ss = ss.mean(axis=0).tolist(), ss.max(axis=0).tolist()
        self.data["summary"] = {"n_controllers": len(self.thesis_runs), "steps_per_controller": self.manifest["steps"],
                                "experiment_wall_s": wall, "mean_ss_abs_error_m": mean_ss, "max_ss_abs_error_m": max_ss}
        self.md.append(f"# Thesis experiment: {len(self.thesis_runs)} controllers\n\n"
                       f"Folder `{self.root}`; {self.manifest['steps']} environment steps per controller; "
                       f"experiment wall time {wall:.0f} s over {len(self.manifest['sessions'])} session(s) "
                       f"({'; '.join(sessions)}; training, evaluation and deployment of every run). The thesis trained "
                       f"{TRAINING['steps_trained']:,} steps per controller in {TRAINING['wall']}.\n\n"
                       "Steady-state error: the error target - vehicle averaged over the last 5 s of a "
                       "12.5 s flight with start and target at (0, 0, 1.7) m, deterministic policy.\n\n")
        self.md.append(table(["", *[f"{a} [m]" for a in AXES]], [
            [f"mean over the {len(ss)} controllers of the mean absolute error", *map(m, mean_ss)],
            ["largest of the controllers", *map(m, max_ss)],
            ["classical baseline", *map(m, self.baseline.evals["flights"][HOVER]["ss_abs_error_m"])],
            ["target of this project", *[m(TARGET_SS_ERROR_M)] * 3],
            ["thesis, typical (sec. 5.3.4)", "0.05 to 0.1", "0.05 to 0.1", "0.05 to 0.1"]]))

    def learning(self) -> None:
        threshold = 0.9 * max_return(TaskConfig())
        curves = {r: learning_curve(self.by_reward(r)) for r in self.rewards}
        name = F.learning_curves(self.fig("fig5_1_learning_curves.png"), curves, threshold, max_return(TaskConfig()))
        rows, data = [], {}
        for r in self.thesis_runs:
            cross = first_crossing(r, threshold)
            data[r.name] = {**cross, "final_mean_return_100": r.metrics[-1]["mean_return_100"],
                            "train_wall_s": r.metrics[-1]["wall_s"]}
            rows.append([r.name, cross["env_steps"] or "not reached",
                         "n/a" if cross["wall_s"] is None else f"{cross['wall_s']:.0f}",
                         f"{data[r.name]['final_mean_return_100']:.1f}", f"{data[r.name]['train_wall_s']:.0f}"])
        self.data["learning"] = {"threshold": threshold, "runs": data}
        self.md.append("\n## 1. Learning curves (thesis Fig. 5.1)\n\nMean return of the last 100 episodes "
                       "after each update, mean and 95 % t-interval over seeds, per reward.\n\n")
        self.image(name, "Fig. 5.1: learning curves")
        self.md.append(table(["run", f"steps to {threshold:g} (90 % of max)", "training wall time to it [s]",
                              "final mean return", "training wall time [s]"], rows))
        self.md.append(f"\nThesis: about {TRAINING['steps_to_converge']:,} steps to converge, "
                       f"{TRAINING['steps_trained']:,} trained, {TRAINING['wall']}.\n")

    def fixed_target(self) -> None:
        lead, base = self.lead, self.baseline
        flights = [("stochastic policy", lead.flight(flight_key("hover", 0.2, True))),
                   ("deterministic policy", lead.flight(HOVER)), ("baseline", base.flight(HOVER))]
        fig, _ = F.flights_figure(f"Figs. 5.2/5.3/5.5/5.6: fixed target (0, 0, 1.7) m, {lead.name}", flights)
        path_fig = F.save(fig, self.fig("fig5_2_5_6_fixed_target.png"))
        stoch = lead.evals["flights"][flight_key("hover", 0.2, True)]
        det, bl = lead.evals["flights"][HOVER], base.evals["flights"][HOVER]
        bars = F.error_bars(self.fig("fig5_3d_5_6d_ss_error.png"), "Figs. 5.3(d)/5.6(d): steady-state error",
                            {"stochastic": stoch["ss_abs_error_m"], "deterministic": det["ss_abs_error_m"],
                             "baseline": bl["ss_abs_error_m"]})
        fig, axes = F.plt.subplots(2, 1, figsize=(9, 6), sharex=True, layout="constrained")
        F.pwm_axes(axes[0], flights[0][1]["pwm"], "Fig. 5.4: stochastic policy")
        F.pwm_axes(axes[1], flights[1][1]["pwm"], "Fig. 5.7: deterministic policy")
        pwm = F.save(fig, self.fig("fig5_4_5_7_pwm.png"))
        self.md.append(f"\n## 2. Fixed target: stochastic vs deterministic policy (Figs. 5.2 to 5.7), {lead.name}\n\n")
        self.image(path_fig, "3D path and position per axis against the reference")
        self.image(bars, "mean absolute steady-state error per axis")
        self.image(pwm, "motor PWM, stochastic and deterministic policy")
        rows = [[label, *map(m, f["ss_abs_error_m"]), m(f["rms_error_m"]), f"{np.mean(f['pwm_std']):.2f}"]
                for label, f in (("stochastic", stoch), ("deterministic", det), ("baseline", bl))]
        self.md.append(table(["controller", "abs. ss error x [m]", "y [m]", "z [m]", "RMS distance [m]",
                              "PWM std [%]"], rows))
        self.data["fixed_target"] = {"run": lead.name, "stochastic": stoch, "deterministic": det, "baseline": bl}

    def step_and_recovery(self) -> None:
        lead, base = self.lead, self.baseline
        key = flight_key("step", 0.2)
        fl, fb = lead.flight(key), base.flight(key)
        fig, extra = F.flights_figure(f"Figs. 5.8/5.9: step response from (1.9, -2.3, 1.7) m, {lead.name}",
                                      [("policy", fl), ("baseline", fb)], extra_rows=2)
        F.pwm_axes(extra[0], fl["pwm"], "Fig. 5.9(a): policy motor PWM")
        for label, f in (("policy", fl), ("baseline", fb)):
            extra[1].plot(np.arange(len(f["position"]) - 1) / 20, F.speed_norm(f["position"]), label=label)
        extra[1].set_xlabel("time [s]"), extra[1].set_ylabel("speed [m/s]"), extra[1].set_xlim(0, F.EPISODE_S)
        extra[1].legend(), extra[1].grid(alpha=0.3)
        extra[1].set_title("Fig. 5.9(b): norm of the velocity", fontsize=9)
        step_fig = F.save(fig, self.fig("fig5_8_5_9_step.png"))
        rkey = flight_key("recovery90", 0.2)
        fig, _ = F.flights_figure(f"Fig. 5.10: recovery from a 90-degree attitude, {lead.name}",
                                  [("policy", lead.flight(rkey)), ("baseline", base.flight(rkey))])
        rec_fig = F.save(fig, self.fig("fig5_10_recovery90.png"))
        self.md.append("\n## 3. Step response and 90-degree recovery (Figs. 5.8 to 5.10)\n\n")
        self.image(step_fig, "step response: path, positions, PWM, speed")
        self.image(rec_fig, "recovery from 90 degrees of roll in midair")
        rows, data = [], {}
        for scen, k in (("step", key), ("recovery90", rkey)):
            for label, run in (("policy", lead), ("baseline", base)):
                f, tr = run.evals["flights"][k], run.flight(k)
                peak = float(F.speed_norm(tr["position"]).max())
                data[f"{scen}/{label}"] = {**f, "peak_speed_m_s": peak}
                rows.append([scen, label, f["steps"], f["terminated"], f"{max(f['pwm_max']):.1f}",
                             f"{peak:.2f}", m(f["rms_error_m"]), *map(m, f["ss_abs_error_m"])])
        self.md.append(table(["scenario", "controller", "steps", "terminated", "max PWM [%]", "peak speed [m/s]",
                              "RMS distance [m]", "abs. ss x [m]", "abs. ss y [m]", "abs. ss z [m]"], rows))
        self.md.append("\nThesis (Fig. 5.8): PWM reached about 70 % in some motors during the step.\n")
        self.data["step_recovery"] = data

    def moving_targets(self) -> None:
        lead, base = self.lead, self.baseline
        self.md.append(f"\n## 4. Moving targets at {SPEEDS_M_S[0]} and {SPEEDS_M_S[1]} m/s (Figs. 5.11 to 5.13), {lead.name}\n\n")
        rows, data = [], {}
        for num, scen in (("5.11", "line"), ("5.12", "square"), ("5.13", "sine")):
            flights = [(f"{label}, {v:g} m/s", run.flight(flight_key(scen, v)))
                       for v in SPEEDS_M_S for label, run in (("policy", lead), ("baseline", base))]
            fig, _ = F.flights_figure(f"Fig. {num}: {scen} at {' and '.join(f'{v:g}' for v in SPEEDS_M_S)} m/s", flights)
            self.image(F.save(fig, self.fig(f"fig{num.replace('.', '_')}_{scen}.png")), f"Fig. {num}: {scen}")
            for v in SPEEDS_M_S:
                for label, run in (("policy", lead), ("baseline", base)):
                    f = run.evals["flights"][flight_key(scen, v)]
                    data[f"{scen}_{v:g}/{label}"] = f
                    rows.append([scen, f"{v:g}", label, f["steps"], f["terminated"], m(f["rms_error_m"]), m(f["max_dist_m"])])
        self.md.append(table(["trajectory", "speed [m/s]", "controller", "steps", "terminated", "RMS distance [m]",
                              "max distance [m]"], rows))
        self.data["moving_targets"] = data

    def fifteen(self) -> None:
        self.md.append(f"\n## 5. The {len(self.thesis_runs)} controllers at the fixed target (Figs. 5.14 to 5.16, Table 5.1)\n\n")
        for num, reward in zip(("5.14", "5.15", "5.16"), self.rewards):
            runs = self.by_reward(reward)
            fig, _ = F.flights_figure(f"Fig. {num}: the {len(runs)} controllers trained with {reward}",
                                      [(f"controller {i + 1} ({r.name})", r.flight(HOVER)) for i, r in enumerate(runs)])
            self.image(F.save(fig, self.fig(f"fig{num.replace('.', '_')}_{reward}_controllers.png")), f"Fig. {num}: {reward}")
        self.md.append("Table 5.1, signed steady-state error (reference - vehicle) in m: ours | thesis.\n\n")
        n = max(len(self.by_reward(r)) for r in self.rewards)
        data = {}
        for k, axis in enumerate(AXES):
            rows = []
            for i in range(n):
                row = [f"{axis}, controller {i + 1}"]
                for reward in self.rewards:
                    runs = self.by_reward(reward)
                    ours = runs[i].evals["flights"][HOVER]["ss_error_m"][k] if i < len(runs) else None
                    thesis = TABLE_5_1[axis][reward][i] if i < 5 else None
                    row += [m(ours), m(thesis)]
                rows.append(row)
            means = [np.mean([abs(r.evals["flights"][HOVER]["ss_error_m"][k]) for r in self.by_reward(rw)])
                     for rw in self.rewards]
            rows.append([f"{axis}, mean absolute", *[c for rw, mu in zip(self.rewards, means)
                                                     for c in (m(mu), m(np.mean(np.abs(TABLE_5_1[axis][rw]))))]])
            rows.append([f"{axis}, baseline", m(self.baseline.evals["flights"][HOVER]["ss_error_m"][k]), "",
                         *[""] * (2 * len(self.rewards) - 2)])
            self.md.append(table(["axis, controller", *[c for rw in self.rewards for c in (f"{rw} ours", f"{rw} thesis")]], rows))
            self.md.append("\n")
            data[axis] = {rw: [r.evals["flights"][HOVER]["ss_error_m"][k] for r in self.by_reward(rw)] for rw in self.rewards}
        self.data["table_5_1"] = data

    def anova(self) -> None:
        self.md.append("\n## 6. One-way ANOVA per axis (Table 5.2) and Tukey HSD (Figs. 5.17 to 5.19)\n\n"
                       "Treatment: the reward; response: the signed steady-state error of each controller, as in "
                       "the thesis. The thesis row is set beside ours, and also recomputed from the thesis's own "
                       "Table 5.1.\n\n")
        rows, data, tukeys = [], {}, {}
        for axis in AXES:
            groups = self.data["table_5_1"][axis]
            try:
                ours = one_way_anova(groups)
                tk = tukey_hsd(groups)
            except ValueError as exc:  # fewer than 2 seeds per reward: nothing to test
                self.md.append(f"ANOVA for {axis} not computed: {exc}.\n\n")
                continue
            redo, th = one_way_anova(TABLE_5_1[axis]), TABLE_5_2[axis]
            data[axis], tukeys[axis] = {"ours": ours, "thesis": th, "thesis_recomputed": redo}, tk
            for label, a in (("ours", ours), ("thesis (Table 5.2)", th), ("thesis, recomputed from Table 5.1", redo)):
                rows.append([axis, label, f"{a['df'][0]}, {a['df'][1]}", f"{a['sum_sq'][0]:.5f}, {a['sum_sq'][1]:.5f}",
                             f"{a['mean_sq'][0]:.6f}, {a['mean_sq'][1]:.6f}", f"{a['F']:.3f}", f"{a['p']:.3f}",
                             "yes" if a["p"] < ALPHA else "no"])
        if rows:
            self.md.append(table(["axis", "source", "D.o.F. (reward, residual)", "Sum Sq.", "Mean Sq.", "F", "Pr(>F)",
                                  f"significant at {ALPHA}"], rows))
            self.md.append("\nThe thesis's z row does not follow from its own Table 5.1 (recomputed p above); "
                           "x and y do.\n\n")
        for num, axis in zip(("5.17", "5.18", "5.19"), AXES):
            if axis not in tukeys:
                continue
            self.md.append(table([f"Tukey HSD {axis}: pair", "mean difference [m]", "95 % interval [m]", "p adj.",
                                  "reject H0"],
                                 [[f"{t['group2']} - {t['group1']}", m(t["meandiff"]), f"{m(t['lower'])} to {m(t['upper'])}",
                                   f"{t['p_adj']:.3f}", "yes" if t["reject"] else "no"] for t in tukeys[axis]]))
            name = F.anova_diagnostics(self.fig(f"fig{num.replace('.', '_')}_anova_{axis}.png"), axis,
                                       self.data["table_5_1"][axis], tukeys[axis])
            self.image(name, f"Fig. {num}: Tukey HSD and ANOVA diagnostics, {axis}")
        self.data["anova"], self.data["tukey"] = data, tukeys

    def integral(self) -> None:
        self.md.append("\n## 7. Beyond the thesis: integral-of-error observation\n\n")
        integ, plain = self.by_reward("rp", "integral"), self.by_reward("rp")
        if not integ:
            self.md.append("Not run in this experiment (add `--variants integral` to `quadpilot experiment thesis`).\n")
            return
        rows, data = [], {}
        for axis_k, axis in enumerate(AXES):
            groups = {"rp": [r.evals["flights"][HOVER]["ss_abs_error_m"][axis_k] for r in plain],
                      "rp + integral": [r.evals["flights"][HOVER]["ss_abs_error_m"][axis_k] for r in integ]}
            try:
                a = one_way_anova(groups)
            except ValueError as exc:
                a = {"p": float("nan"), "F": float("nan"), "significant": False, "note": str(exc)}
            data[axis] = {"groups": groups, "anova": a}
            reduced = np.mean(groups["rp + integral"]) < np.mean(groups["rp"])
            rows.append([axis, m(np.mean(groups["rp"])), m(np.mean(groups["rp + integral"])), f"{a['F']:.3f}",
                         f"{a['p']:.3f}", "yes" if a["significant"] and reduced else "no"])
        self.md.append(f"Mean absolute steady-state error of rp controllers without ({len(plain)}) and with "
                       f"({len(integ)}) the integral observation, on the nominal vehicle (the same hover as "
                       f"Table 5.1); one-way ANOVA per axis. Target of this project with the integral: "
                       f"{m(TARGET_INTEGRAL_SS_ERROR_M)} m on every axis.\n\n"
                       f"The integral controllers observe the position error integrated only while within "
                       f"+-{INTEGRAL_BAND_M} m (conditional integration, clamped to +-{INTEGRAL_LIMIT_M_S} m*s), "
                       f"and train against constant per-episode disturbances (`sim.vehicle.DISTURBANCES`: "
                       f"steady wind {span(DISTURBANCES.wind_n)} N, mass x{span(DISTURBANCES.mass_scale)}, "
                       f"thrust gain x{span(DISTURBANCES.thrust_gain)}), the offsets an integrator exists to "
                       f"remove.\n\n")
        self.md.append(table(["axis, integral test", "rp [m]", "rp + integral [m]", "F", "p",
                              f"significantly reduced at {ALPHA}"], rows))
        fig, _ = F.flights_figure(f"The {len(integ)} rp controllers with the integral observation",
                                  [(f"controller {i + 1} ({r.name})", r.flight(HOVER)) for i, r in enumerate(integ)])
        self.image(F.save(fig, self.fig("integral_rp_controllers.png")), "rp + integral at the fixed target "
                   "(compare Fig. 5.14)")
        self.data["integral"] = data

    def robustness(self) -> None:
        dr = DomainRandomization()
        self.md.append("\n## 8. Beyond the thesis: domain randomisation and robustness\n\n"
                       "Perturbed vehicles: 100 random starts and 10 hovers on vehicles drawn from "
                       f"`sim.vehicle.DomainRandomization()` (mass x{span(dr.mass_scale)}, thrust gain "
                       f"x{span(dr.thrust_gain)}, motor lag {span(dr.motor_time_constant_s, 1000)} ms, sensor "
                       "noise), the same fleet for every controller.\n\n")
        groups = [("classical baseline", [self.baseline], ""), ("rp, nominal training", self.by_reward("rp"), ""),
                  ("rp + integral, constant-disturbance training", self.by_reward("rp", "integral"), "integral"),
                  ("rp, domain-randomised training", self.by_reward("rp", "dr"), "dr")]
        rows, data = [], {}
        for label, runs, variant in groups:
            if not runs:
                rows.append([label, f"not run (add `--variants {variant}`)", "", "", ""])
                continue
            rb = [r.evals["robustness"] for r in runs]
            entry = {cond: {"success_rate": float(np.mean([x[cond]["success_rate"] for x in rb])),
                            "ss_abs_error_m": np.mean([x[cond]["ss_abs_error_m"] for x in rb], axis=0).tolist()}
                     for cond in ("nominal", "perturbed")}
            data[label] = {**entry, "n_controllers": len(runs)}
            rows.append([f"{label} ({len(runs)})", f"{entry['nominal']['success_rate']:.2f}",
                         ", ".join(map(m, entry["nominal"]["ss_abs_error_m"])),
                         f"{entry['perturbed']['success_rate']:.2f}", ", ".join(map(m, entry["perturbed"]["ss_abs_error_m"]))])
        self.md.append(table(["controllers (count)", "success, nominal vehicle", "abs. ss error x, y, z [m], nominal",
                              "success, perturbed vehicles", "abs. ss error x, y, z [m], perturbed"], rows))
        self.data["robustness"] = data

    def deployment(self) -> None:
        self.md.append("\n## 9. Deployment: ONNX, C, SITL over MAVLink, Cortex-M4F footprint\n\n")
        rows = []
        for r in self.runs:
            d = r.evals.get("deploy", {})
            exp = d.get("export", {})
            if not exp.get("ok"):
                rows.append([r.name, failure(exp.get('error', 'not exported')), "", "", "", "", ""])
                continue
            sitl = [d["sitl"].get(k, {}) for k in ("hover_0.2", "square_0.2")]
            cells = [f"{s['bit_exact_steps']}/{s['steps']}" if "steps" in s else failure(s.get('error')) for s in sitl]
            fp = d.get("footprint", {})
            fpc = ([str(fp.get(k)) for k in ("policy_flash_bytes", "policy_ram_bytes", "policy_stack_bytes")]
                   if "error" not in fp else [failure(fp['error']), "", ""])
            rows.append([r.name, "ONNX + C", *cells, *fpc])
        self.md.append(table(["run", "export", "SITL hover bit-exact/steps", "SITL square 0.2 m/s bit-exact/steps",
                              "M4F flash [B]", "static RAM [B]", "stack [B]"], rows))
        self.md.append("\nThe baseline is not a network and has nothing to export.\n")

    def write(self) -> None:
        self.fig_dir.mkdir(exist_ok=True)
        for section in (self.summary, self.learning, self.fixed_target, self.step_and_recovery, self.moving_targets,
                        self.fifteen, self.anova, self.integral, self.robustness, self.deployment):
            section()
        self.data["provenance"] = provenance()
        atomic_write_bytes(self.root / "report.json", json_bytes(self.data, default=float))
        atomic_write_bytes(self.root / "report.md", "".join(self.md).encode())


def write_report(folder) -> int:
    """The `quadpilot report` command (its parser is quadpilot.report_cli)."""
    root = Path(folder)
    report = Report(root)  # loads and checks everything first: nothing is written on bad input
    report.write()
    print(f"wrote {root / 'report.md'} ({len(list(report.fig_dir.glob('*.png')))} figures)")
    return 0
