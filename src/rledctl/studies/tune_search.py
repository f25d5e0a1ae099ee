"""The stages of ``rledctl tune``'s search: the rule, the linear scan, the refinement by short
simulations (σ scales, per-joint Γ steps), the certificate and the full-duration verification."""

from __future__ import annotations

import math
import time
from dataclasses import replace
from typing import Any

import numpy as np

from rledctl.studies.tune_candidates import _Candidates
from rledctl.studies.tune_report import Knobs, TuneReport, _z


class _Tuner(_Candidates):
    """The search of :func:`rledctl.studies.tune.tune`: :meth:`run` the stages, :meth:`finish`."""

    # ------------------------------------------------------------------ the stages

    def elapsed(self) -> float:
        return time.perf_counter() - self.t_start

    def over_budget(self) -> bool:
        return self.elapsed() > self.S.time_budget

    def record(
        self, k: Knobs, stage: str, lin=None, ok=None, why="", sim=None, sim_ok=None, sim_why=""
    ) -> dict[str, Any]:
        row = {"stage": stage, "knobs": k.to_dict(), "label": k.label()}
        if lin is not None:
            row.update(linear=lin, certified=ok, reason=why)
        if sim is not None:
            row.update(sim=sim, sim_ok=sim_ok, sim_reason=sim_why)
        self.search.append(row)
        return row

    def run(self) -> TuneReport:
        S = self.S
        rule = self.rule_knobs
        self.say("linearising the rule")
        rule_lin = self.linear(self.rule_gains, S.scan_points)
        self.rule_lin = self.linear(self.rule_gains, S.points)
        self.min_decay = S.min_decay
        rule_fast = min(rule_lin["fast_decay"], self.rule_lin["fast_decay"])
        if rule_lin["max_abs_z"] < 1.0 and rule_fast < S.min_decay:
            self.min_decay = max(rule_fast * (1 - 1e-6), 0.1 * S.min_decay)
            self.notes.append(
                f"margin relaxed to the rule's own: its oscillatory modes decay at "
                f"{rule_fast:.3g} < min_decay = {S.min_decay:g} 1/s"
            )
        elif rule_lin["max_abs_z"] >= 1.0:
            self.notes.append(
                f"the rule's linearised loop is unstable (max|z| = {_z(rule_lin['max_abs_z'])})"
            )
        self.record(rule, "rule", rule_lin, *self.feasible(rule_lin))

        # ---- linear scan: for each (γ, Γ scale) the largest certified κ/γ. The boundary is
        # tracked: Γ scales ascending, κ/γ descending from the previous scale's boundary (a
        # stiffer loop does not allow a larger κ/γ), so each scale costs one or two points
        self.say("linear scan: γ × Γ scale × κ/γ")
        front: list[tuple[Knobs, dict]] = []
        ratios = sorted(S.ratios)
        seen_gamma = set()
        for gamma in S.gammas:
            g_eff = math.sqrt(self.gains(Knobs(gamma, joint=rule.joint))["gamma_sq"])
            if g_eff in seen_gamma:
                continue
            seen_gamma.add(g_eff)
            top = len(ratios) - 1
            for scale in sorted(S.scales):
                best = None
                for i in range(top, -1, -1):
                    if self.over_budget():
                        break
                    k = Knobs(gamma, ratios[i], scale, 1.0, rule.joint)
                    lin = self.linear(self.gains(k), S.scan_points)
                    ok, why = self.feasible(lin)
                    self.record(k, "scan", lin, ok, why)
                    if ok:
                        best, top = (k, lin), i
                        break
                if best is None:
                    break  # a larger Γ scale fails too at this γ
                front.append(best)
        front.sort(key=lambda kl: (-kl[1]["rate"], -kl[0].scale))
        if not front:
            self.notes.append("no candidate met the certificate: the rule is kept")

        if not S.refine or not front:
            return self.finish(rule, [k for k, _ in front], simulate=S.refine)

        # ---- refinement by short simulations
        dur = min(S.refine_duration, self.T)
        self.say(f"simulating the rule and {min(len(front), S.finalists)} candidates ({dur:g} s)")
        ref = self.simulate(self.rule_gains, dur)
        self.record(rule, "refine", sim=ref, sim_ok=ref["status"] == "ok")
        if ref["status"] != "ok":
            self.notes.append(f"the rule's {dur:g} s run did not finish: {ref['cause']}")
        scored: list[tuple[float, Knobs]] = []
        if ref["status"] == "ok":
            scored.append((ref["worst_rms"], rule))
        for k, lin0 in front[: S.finalists]:
            # the line's largest certified κ/γ first; if its run breaks a simulated bound
            # (chattering, current), back off along the line to a smaller certified κ/γ
            below = [r for r in ratios if r < k.ratio][::-1][: int(S.backoff)]
            for r in [k.ratio, *below]:
                if self.over_budget():
                    break
                kk = replace(k, ratio=r)
                lin = lin0 if r == k.ratio else self.linear(self.gains(kk), S.scan_points)
                if r != k.ratio and not self.feasible(lin)[0]:
                    self.record(kk, "refine", lin, *self.feasible(lin))
                    continue
                sim = self.simulate(self.gains(kk), dur)
                ok, why = self.sim_ok(sim, ref)
                self.record(kk, "refine", lin, True, "", sim, ok, why)
                if ok:
                    scored.append((sim["worst_rms"], kk))
                    break
            if self.over_budget():
                self.notes.append("time budget reached: finalists left out")
                break
        scored.sort(key=lambda sk: sk[0])
        if not scored:
            self.notes.append("no candidate passed the simulated bounds: the rule is kept")
            return self.finish(rule, rule, simulate=True)
        best_rms, best = scored[0]

        # σ scales on the best
        for ss in S.sigma_scales:
            if ss == 1.0 or self.over_budget():
                continue
            k = replace(best, sigma_scale=best.sigma_scale * ss)
            lin = self.linear(self.gains(k), S.scan_points)
            ok, why = self.feasible(lin)
            if not ok:
                self.record(k, "sigma", lin, ok, why)
                continue
            sim = self.simulate(self.gains(k), dur)
            sok, swhy = self.sim_ok(sim, ref)
            self.record(k, "sigma", lin, ok, why, sim, sok, swhy)
            if sok:
                scored.append((sim["worst_rms"], k))
                if sim["worst_rms"] < best_rms:
                    best_rms, best = sim["worst_rms"], k

        # per-joint Γ steps on the worst joint
        last = {row["label"]: row for row in self.search if row.get("sim")}
        for _ in range(int(S.joint_steps)):
            if self.over_budget():
                break
            rms = np.asarray(last[best.label()]["sim"]["rms_last_quarter"], float)
            j = int(np.nanargmax(rms))
            improved = False
            for factor in (S.joint_factor, 1.0 / S.joint_factor):
                joint = list(best.joint)
                joint[j] *= factor
                k = replace(best, joint=tuple(joint))
                lin = self.linear(self.gains(k), S.scan_points)
                ok, why = self.feasible(lin)
                if not ok:
                    self.record(k, "joint", lin, ok, why)
                    continue
                sim = self.simulate(self.gains(k), dur)
                sok, swhy = self.sim_ok(sim, ref)
                row = self.record(k, "joint", lin, ok, why, sim, sok, swhy)
                last[k.label()] = row
                if sok:
                    scored.append((sim["worst_rms"], k))
                    if sim["worst_rms"] < best_rms:
                        best_rms, best, improved = sim["worst_rms"], k, True
                        break
            if not improved:
                break
        scored.sort(key=lambda sk: sk[0])
        ranked: list[Knobs] = []
        for _, k in scored:
            if k not in ranked:
                ranked.append(k)
        return self.finish(rule, ranked, simulate=True)

    def finish(self, rule: Knobs, ranked, simulate: bool) -> TuneReport:
        """Certify the best at ``points``, verify at full duration against the rule, report."""
        S = self.S
        ranked = [ranked] if isinstance(ranked, Knobs) else list(ranked)
        self.say(f"certifying at {S.points} points" + (" and verifying" if simulate else ""))
        rule_lin = self.rule_lin
        rule_sim = self.simulate(self.rule_gains, self.T) if simulate else None
        chosen, chosen_lin, chosen_sim = rule, rule_lin, rule_sim
        tried = 0
        for k in ranked:
            if k == rule:
                continue
            if tried >= S.verify:
                break
            lin = self.linear(self.gains(k), S.points)
            ok, why = self.feasible(lin)
            if not ok:
                self.record(k, "certify", lin, ok, why)
                self.notes.append(f"{k.label()} failed the {S.points}-point certificate: {why}")
                continue
            tried += 1
            if not simulate:
                chosen, chosen_lin = k, lin
                self.record(k, "certify", lin, ok, why)
                break
            sim = self.simulate(self.gains(k), self.T)
            sok, swhy = self.sim_ok(sim, rule_sim)
            self.record(k, "verify", lin, ok, why, sim, sok, swhy)
            if sok and (chosen_sim["status"] != "ok" or sim["worst_rms"] < chosen_sim["worst_rms"]):
                chosen, chosen_lin, chosen_sim = k, lin, sim
        improved = chosen != rule
        if simulate and not improved and tried:
            self.notes.append(
                f"the best short-run candidates did not beat the rule over {self.T:g} s"
            )
        self.timings["total"] = self.elapsed()
        return TuneReport(
            scenario=self.scenario0.name,
            robot=self.robot.name,
            joint_names=list(self.robot.joint_names),
            rule={
                "knobs": rule.to_dict(),
                "gains": self.rule_gains,
                "linear": rule_lin,
                "simulation": rule_sim,
            },
            tuned={
                "knobs": chosen.to_dict(),
                "gains": self.gains(chosen),
                "linear": chosen_lin,
                "simulation": chosen_sim,
            },
            improved=improved,
            margin={
                "min_decay": self.min_decay,
                "margin": 1.0 - math.exp(-self.min_decay * self.Ts),
                "Ts": self.Ts,
                "points": S.points,
            },
            search=self.search,
            timings=dict(self.timings),
            settings={k: getattr(S, k) for k in S.__dataclass_fields__},
            notes=self.notes,
        )
