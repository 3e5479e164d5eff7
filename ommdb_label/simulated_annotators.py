"""Simulated annotators for demos and tests on fake sessions: each labels the fake
participant's true phases with a personal boundary error (and misses some deviance), and
posts the result to Label Studio as that user's annotation."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ommdb_collect.log.session import Session
from ommdb_label.phases import DEVIANCE, Region
from ommdb_label.studio import call
from ommdb_label.tasks import region_results
from ommdb_label.truth import true_regions


@dataclass(frozen=True)
class SimulatedAnnotator:
    email: str
    boundary_sd_s: float
    misses_deviance: float  # chance of not marking a deviant stretch
    seed: int

    def label(self, session: Session) -> list[Region]:
        rng = np.random.default_rng([self.seed, *str(session.id).encode()])
        truth = true_regions(session)
        phases = [r for r in truth if r.label != DEVIANCE]
        cuts = [phases[0].start_s] + [r.end_s for r in phases] if phases else []
        moved = [c + rng.normal(0, self.boundary_sd_s) for c in cuts]
        moved = list(np.maximum.accumulate(moved))  # boundaries stay in order
        out = [
            Region(a, b, r.label)
            for a, b, r in zip(moved, moved[1:], phases, strict=False)
            if b > a
        ]
        for d in (r for r in truth if r.label == DEVIANCE):
            if rng.random() >= self.misses_deviance:
                out.append(Region(d.start_s + rng.normal(0, self.boundary_sd_s), d.end_s, DEVIANCE))
        return out


PAIR = (
    SimulatedAnnotator("annotator-a@ommdb.local", 0.12, 0.1, 1),
    SimulatedAnnotator("annotator-b@ommdb.local", 0.18, 0.3, 2),
)


def annotate(client, url: str, tasks: list, session_for, users: dict[str, int]) -> int:
    """The first simulated annotator labels every task, the second the overlap tasks."""
    made = 0
    for task in tasks:
        done_by = (
            {a.completed_by for a in (task.annotations or [])}
            if hasattr(task, "annotations")
            else set()
        )
        session = session_for(task.data["session"])
        for i, annotator in enumerate(PAIR):
            if i == 1 and not task.data.get("overlap"):
                continue
            uid = users[annotator.email]
            if uid in done_by:
                continue
            result = region_results(annotator.label(session))
            call(
                url,
                lambda t=task, r=result, u=uid: client.annotations.create(
                    id=t.id, result=r, completed_by=u
                ),
            )
            made += 1
    return made


def ensure_users(client, url: str) -> dict[str, int]:
    existing = {u.email: u.id for u in call(url, lambda: list(client.users.list()))}
    for annotator in PAIR:
        if annotator.email not in existing:
            user = call(
                url,
                lambda a=annotator: client.users.create(
                    email=a.email, username=a.email.split("@")[0]
                ),
            )
            existing[annotator.email] = user.id
    return existing
