"""Random proposals and pedestrians against a Shield, checked every step (docs/safety.md I1–I8).

An independent ShieldCheck and the checks below look only at the state strings the
shield returns, the intersection's conflict matrix and the snapshots fed in.
"""

from __future__ import annotations

import math
import sys
from collections.abc import Callable
from pathlib import Path
from typing import cast

import hypothesis.strategies as st
from hypothesis import HealthCheck, settings
from hypothesis.stateful import RuleBasedStateMachine, initialize, invariant, rule

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "unit"))
from dataclasses import replace

from _shield_fixtures import plus, snapshot, tee

from crosslight.control.actions import build_action_set
from crosslight.control.base import Stage
from crosslight.control.shield import Shield, ShieldCheck, ShieldConfig
from crosslight.model.topology import Intersection


def _short(inter: Intersection) -> Intersection:
    return replace(inter, crosswalks=tuple(replace(c, length_m=3.0) for c in inter.crosswalks))


INTERSECTIONS: dict[str, Callable[[], Intersection]] = {
    "plus": plus,
    "tee": tee,
    "plus-short": lambda: _short(plus()),
}


class ShieldMachine(RuleBasedStateMachine):
    @initialize(
        kind=st.sampled_from(sorted(INTERSECTIONS)),
        n_actions=st.sampled_from([4, 6, 8, None]),
        recall=st.booleans(),
        recycle=st.booleans(),
        illegal=st.sampled_from(["repick", "penalise"]),
        max_green=st.sampled_from([10.0, 25.0, 60.0]),
        hold=st.sampled_from([5.0, 30.0]),
    )
    def setup(
        self,
        kind: str,
        n_actions: int | None,
        recall: bool,
        recycle: bool,
        illegal: str,
        max_green: float,
        hold: float,
    ) -> None:
        self.inter = inter = INTERSECTIONS[kind]()
        self.config = ShieldConfig(
            max_green_s=max_green,
            ped_recall=recall,
            ped_recycle=recycle,
            illegal=illegal,  # type: ignore[arg-type]
            max_ped_hold_s=hold,
        )
        self.actions = build_action_set(inter, n_actions)
        self.shield = Shield(inter, self.actions, self.config)
        self.monitor = ShieldCheck(inter)
        self.t = 0
        self.occ = [0] * len(inter.crosswalks)
        self.prev: str | None = None
        n = inter.n_links
        self.since = [0.0] * n  # when each link took its current char
        self.requested = [False] * len(inter.crosswalks)
        self.walk_needs = [0.0] * len(inter.crosswalks)
        self.green_start: tuple[int, float] | None = None
        self.cut_steps = 0
        # independent requirements: ITE yellow from approach speed; clearance from length
        self.yellow = [
            0.0
            if link.is_pedestrian
            else min(6.0, max(3.0, 1 + inter.approaches[cast(int, link.approach)].speed_mps / 6.1))
            for link in inter.links
        ]
        self.clearance = [c.length_m / 1.07 for c in inter.crosswalks]
        self.cw_of_link = {p: c.index for c in inter.crosswalks for p in c.links}

    @rule(
        proposal=st.none() | st.integers(min_value=0, max_value=7),
        waiting=st.lists(st.integers(0, 2), min_size=4, max_size=4),
        flip=st.none() | st.integers(0, 3),
        queue=st.integers(0, 1),
        repeat=st.integers(1, 6),
    )
    def step(
        self, proposal: int | None, waiting: list[int], flip: int | None, queue: int, repeat: int
    ) -> None:
        n_cw = len(self.inter.crosswalks)
        if flip is not None and flip < n_cw:
            self.occ[flip] = 0 if self.occ[flip] else 1
        if proposal is not None:
            proposal %= len(self.actions)
        wait = tuple((w, 0) for w in waiting[:n_cw])
        for _ in range(repeat):
            self._one_step(proposal, wait, queue)

    def _one_step(
        self, proposal: int | None, wait: tuple[tuple[int, int], ...], queue: int
    ) -> None:
        inter, t, cfg = self.inter, float(self.t), self.config
        snap = snapshot(inter, t, queue=queue, waiting=wait, crossing=tuple(self.occ))
        before = self.shield.status(t)
        protected = self.shield.pedestrians_protected() or any(self.occ)
        caps_before = self.shield.audit.ped_hold_caps
        state = self.shield.step(t, proposal, snap)
        after = self.shield.status(t)
        # the cheap property the runner records agrees with the full status
        assert self.shield.action == (after.action if after.stage is not Stage.FALLBACK else -1)
        found = self.monitor.check(t, state, snap.ped_crossing)
        kinds = {v.kind.value for v in found}
        # no conflicts, no skipped/short yellow, all-red before conflicting greens, not dark
        assert kinds <= {"pedestrian_cut_off"}, (t, state, self.prev, found)
        if "pedestrian_cut_off" in kinds:
            self.cut_steps += 1
            assert (
                self.shield.audit.ped_hold_caps > caps_before
                or self.shield.audit.ped_hold_caps >= self.cut_steps
            )
        assert set(state) <= set("Ggyr") and len(state) == inter.n_links
        for i in range(inter.n_links):
            for j in range(i + 1, inter.n_links):
                assert not (state[i] == "G" and state[j] == "G" and inter.foes[i][j])
        self._check_intervals(t, state, wait)
        # min green; max green unless pedestrians are protected or nobody waits elsewhere
        if before.stage is Stage.GREEN:
            changed = after.stage is not Stage.GREEN or after.action != before.action
            if changed:
                assert before.green_elapsed_s >= cfg.min_green_s - 1e-6
            elif before.green_elapsed_s >= cfg.max_green_s and queue > 0 and not protected:
                raise AssertionError(f"green {before.green_elapsed_s} s past max green at {t}")
        self.prev = state
        self.t += 1

    def _check_intervals(self, t: float, state: str, wait: tuple[tuple[int, int], ...]) -> None:
        prev = self.prev
        if prev is None:
            return
        for i, (p, s) in enumerate(zip(prev, state, strict=True)):
            link = self.inter.links[i]
            if link.is_pedestrian:
                c = self.cw_of_link[i]
                if p == "G" and s == "r":  # WALK >= 7 s, and >= 13 s with clearance if asked
                    walked = t - self.since[i]
                    assert walked >= 7.0 - 1e-6, (i, walked)
                    assert walked + math.ceil(self.clearance[c] - 1e-9) >= self.walk_needs[c] - 1e-6
                if s == "G" and p != "G":
                    self.walk_needs[c] = 13.0 if self.requested[c] else 0.0
                    self.requested[c] = False
            elif p == "y" and s == "r":
                assert t - self.since[i] >= self.yellow[i] - 1e-6
            if p != s:
                self.since[i] = t
        for c, cw in enumerate(self.inter.crosswalks):
            if sum(wait[c]) > 0 and state[cw.links[0]] != "G" and prev[cw.links[0]] != "G":
                self.requested[c] = True

    @invariant()
    def own_check_clean(self) -> None:
        if hasattr(self, "shield"):  # the shield's self-check agrees: at most cut-offs counted
            assert set(self.shield.self_check.counts) <= {"pedestrian_cut_off"}
            assert not self.shield.latched


ShieldMachine.TestCase.settings = settings(
    max_examples=60,
    stateful_step_count=40,
    deadline=None,
    suppress_health_check=[HealthCheck.too_slow],
)
TestShieldMachine = ShieldMachine.TestCase
