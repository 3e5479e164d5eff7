"""How far the fake participants who depart from the cue are off it: for participants drawn
by `ParticipantTraits.sample(rng, follows_cue=0)`, the share of a 90 s session in which what
they breathed is not the cue at their own lag, per cadence and per style (docs/fake-rig.md).
Pure simulation, no devices: the participant's truth against the schedule.

.venv/bin/python bench/bench_departures.py [--participants 300]
"""

from __future__ import annotations

import argparse
import statistics

import numpy as np

from devices.simulation.departures import off_cue
from devices.simulation.participant import ParticipantTraits, SimulatedParticipant
from ommdb_collect.fake_rig import breathing_instructions, participant_seed
from protocols.cadence import CADENCE_NAMES, parse_cadence
from protocols.schedule import build_schedule

GRID = np.arange(0.0, 90.0, 0.05)


def share_off(traits: ParticipantTraits, cadence: str, seed: int) -> float:
    schedule = build_schedule(parse_cadence(cadence), 90.0)
    person = SimulatedParticipant(traits, seed)
    person.begin(0, breathing_instructions(schedule))
    cued = [(p.phase.value, p.start_s) for p in schedule]
    truth = [(p.phase, p.start_ns / 1e9, p.end_ns / 1e9) for p in person.true_phases()]
    return float(off_cue(GRID, cued, truth, traits.lag_s).mean())


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("--participants", type=int, default=300)
    args = parser.parse_args()
    rows = []
    for i in range(args.participants):
        seed = participant_seed(str(1000 + i))
        traits = ParticipantTraits.sample(np.random.default_rng(seed), follows_cue=0.0)
        cadence = CADENCE_NAMES[i % len(CADENCE_NAMES)]
        rows.append((cadence, traits.departures.styles, share_off(traits, cadence, seed + 1)))
    followers = [
        share_off(ParticipantTraits.sample(np.random.default_rng(i)), "4444", i) for i in range(50)
    ]
    print(f"departures: {args.participants} participants who depart from the cue, 90 s each")
    print(f"departures: who follow it (50, 4444) are off it {statistics.mean(followers):.1%}")
    print(f"{'group':28s} {'n':>4s} {'p10':>5s} {'median':>6s} {'p90':>5s} {'in 15-40%':>9s}")
    groups = [("all", rows)] + [(c, [r for r in rows if r[0] == c]) for c in CADENCE_NAMES]
    for combo in sorted({r[1] for r in rows}):
        groups.append((" + ".join(combo), [r for r in rows if r[1] == combo]))
    for name, group in groups:
        shares = np.array([r[2] for r in group])
        p10, median, p90 = np.quantile(shares, [0.1, 0.5, 0.9])
        inside = np.mean((shares >= 0.15) & (shares <= 0.40))
        print(f"{name:28s} {len(group):4d} {p10:5.2f} {median:6.2f} {p90:5.2f} {inside:9.0%}")


if __name__ == "__main__":
    main()
