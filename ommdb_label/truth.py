"""The fake participant's true phases, rebuilt from a fake-rig log's metadata: the reference
for the segmenter's accuracy and for the simulated annotators."""

from __future__ import annotations

from devices.simulation.participant import ParticipantTraits, SimulatedParticipant
from ommdb_label.belt_series import BeltSeries
from ommdb_label.phases import DEVIANCE, Region
from protocols.cadence import PHASE_ORDER, Cadence
from protocols.schedule import breathing_instructions, build_schedule


def true_regions(series: BeltSeries) -> list[Region]:
    """Phases (and deviance) in seconds from the series' origin; empty for a real rig."""
    m = series.metadata
    profile = m.rig_profile or {}
    if m.rig != "fake" or "participant_traits" not in profile or not series.cues:
        return []
    person = SimulatedParticipant(
        ParticipantTraits(**profile["participant_traits"]), int(profile["session_seed"])
    )
    durations = m.protocol["phase_durations_s"]
    cadence = Cadence(m.cadence, *(durations[p.value] for p in PHASE_ORDER))
    schedule = build_schedule(cadence, m.planned_duration_s)
    t0_ns = min(c["planned_start_ns"] for c in series.cues)
    person.begin(t0_ns, breathing_instructions(schedule))
    shift = (t0_ns - series.origin_ns) / 1e9
    regions: list[Region] = []
    for seg in person.segments[:-1]:  # the last one is the return to normal breathing
        start, end = seg.start_s + shift, seg.end_s + shift
        if seg.level_to > seg.level_from:
            label = "inhale"
        elif seg.level_to < seg.level_from:
            label = "exhale"
        else:
            label = "top-hold" if seg.level_from >= 0.5 else "bottom-hold"
        regions.append(Region(start, end, label))
        if seg.deviant:
            regions.append(Region(start, end, DEVIANCE))
    return regions
