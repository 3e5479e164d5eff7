"""The names a session log speaks in (DESIGN.md 3): conditions, cadences and phases.

They are part of the format, so readers need no protocol code to understand a log; the
protocol package defines what each name means, and a test checks that both agree."""

from __future__ import annotations

CONDITIONS = ("not-breathing-table", "not-breathing-lap", "breathing-table", "breathing-lap")
# beyond the study's four, outside the counterbalanced plan: the body breathes with the
# live estimate of the person's phase (DESIGN.md 3)
EXTENSION_CONDITIONS = ("companion-lap", "companion-table")
CADENCES = ("323", "4444", "535")
PHASES = ("inhale", "top-hold", "exhale", "bottom-hold")  # codes 0..3 in this order
PHASES3 = ("inhale", "hold", "exhale")  # the paper's 3-class target, the holds merged
NO_CUE = -1  # the code where no phase is cued
NS_PER_S = 1_000_000_000
