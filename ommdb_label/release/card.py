"""The dataset card (README.md with a Hugging Face YAML header) and the datasheet, with
statistics computed from the release itself, and the paper's naive baselines for calibration."""

from __future__ import annotations

from collections import Counter
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from ommdb_label.agreement import to_three
from ommdb_label.baselines import (
    RELEASE_LAGS,
    RELEASE_ROW_S,
    cue_lag,
    macro_f1,
    motor_slope,
    naive,
)
from ommdb_label.release.inputs import ReleaseInfo

CLASSES = ("inhale", "hold", "exhale")


def statistics(sessions: list[dict], phase3: np.ndarray) -> dict:
    labeled = phase3[phase3 >= 0]
    shares = {
        c: float(np.mean(labeled == i)) if len(labeled) else 0.0 for i, c in enumerate(CLASSES)
    }
    return {
        "sessions": len(sessions),
        "participants": len({s["participant"] for s in sessions}),
        "rows": int(sum(s["n_rows"] for s in sessions)),
        "by_condition_cadence": Counter((s["condition"], s["cadence"]) for s in sessions),
        "shares": shares,
        "deviance_rows": int(np.sum(phase3 == -2)),
        "unlabeled_rows": int(np.sum(phase3 == -1)),
        "baselines": naive(phase3),
    }


@dataclass(frozen=True)
class BlindInput:
    """One session's columns that the guesses reading no person need."""

    phase4: np.ndarray
    phase3: np.ndarray
    cue_phase: np.ndarray
    motor_mm: np.ndarray
    condition: str


def person_blind(sessions: Sequence[BlindInput], folds: Sequence[str]) -> dict[str, float]:
    """Macro F1 of cue + lag (each fold's lag fitted on the other folds) and of the motor's
    slope (breathing conditions), and the share of labeled rows whose phase is the cue's at
    that lag: how much of the release the participants spent on the cue."""
    nan = float("nan")
    if not sessions:
        return {"cue_lag": nan, "motor_slope": nan, "on_cue_share": nan}
    lagged = cue_lag([(s.phase4, s.cue_phase) for s in sessions], folds, RELEASE_LAGS)
    phase4 = np.concatenate([s.phase4 for s in sessions])
    guess4 = np.concatenate(lagged)
    labeled = phase4 >= 0
    breathing = [s for s in sessions if s.condition.startswith("breathing-")]
    motor = nan
    if breathing:
        truth = np.concatenate([s.phase3 for s in breathing])
        guess = np.concatenate(
            [to_three(motor_slope(s.motor_mm, RELEASE_ROW_S)) for s in breathing]
        )
        motor = macro_f1(truth[truth >= 0], guess[truth >= 0])
    return {
        "cue_lag": macro_f1(to_three(phase4[labeled]), to_three(guess4[labeled])),
        "motor_slope": motor,
        "on_cue_share": float(np.mean(phase4[labeled] == guess4[labeled]))
        if labeled.any()
        else nan,
    }


# release.toml's license -> the Hugging Face Hub's identifier; anything else is `other`
HUB_LICENSES = {
    "CC-BY-4.0": "cc-by-4.0",
    "CC-BY-SA-4.0": "cc-by-sa-4.0",
    "CC-BY-NC-4.0": "cc-by-nc-4.0",
    "CC-BY-NC-SA-4.0": "cc-by-nc-sa-4.0",
    "CC-BY-NC-ND-4.0": "cc-by-nc-nd-4.0",
    "CC0-1.0": "cc0-1.0",
    "ODC-BY-1.0": "odc-by",
    "ODBL-1.0": "odbl",
    "CDLA-PERMISSIVE-2.0": "cdla-permissive-2.0",
    "MIT": "mit",
    "APACHE-2.0": "apache-2.0",
}


def license_yaml(info: ReleaseInfo) -> str:
    hub = HUB_LICENSES.get(info.license.upper())
    if hub:
        return f"license: {hub}\n"
    return f"license: other\nlicense_name: {info.license}\nlicense_link: {info.license_link}\n"


def size_category(rows: int) -> str:
    for bound, name in ((1_000, "n<1K"), (10_000, "1K<n<10K"), (100_000, "10K<n<100K")):
        if rows < bound:
            return name
    return "100K<n<1M" if rows < 1_000_000 else "1M<n<10M"


def plural(n: int, word: str) -> str:
    return f"{n} {word}" + ("" if n == 1 else "s")


def bibtex(info: ReleaseInfo, version: str) -> str:
    authors = " and ".join(info.authors)
    return (
        f"@misc{{ommdb_{version.replace('.', '_')},\n  title = {{{info.title}}},\n"
        f"  author = {{{authors}}},\n  version = {{{version}}},\n"
        f"  note = {{{info.citation}}}\n}}"
    )


VIDEO_CONFIG = """- config_name: video
  data_files: "video/*.parquet"
"""


def card(info: ReleaseInfo, version: str, stats: dict) -> str:
    cadences = sorted({k for _, k in stats["by_condition_cadence"]})
    conditions = sorted({c for c, _ in stats["by_condition_cadence"]})
    header = "| condition | " + " | ".join(cadences) + " |\n|---|" + "---|" * len(cadences) + "\n"
    rows = "".join(
        f"| {c} | "
        + " | ".join(str(stats["by_condition_cadence"][(c, k)]) for k in cadences)
        + " |\n"
        for c in conditions
    )
    s, b = stats["shares"], stats["baselines"]
    blind = stats.get("person_blind") or {}
    video = stats.get("video_sessions", 0)
    return f"""---
{license_yaml(info)}pretty_name: {info.title}
task_categories:
- video-classification
- tabular-classification
tags:
- robotics
- breathing
- human-robot-interaction
size_categories:
- {size_category(stats["rows"])}
configs:
- config_name: samples
  data_files: "data/*.parquet"
  default: true
{VIDEO_CONFIG if video else ""}---
# {info.title} {version}

{plural(stats["sessions"], "session")} of {plural(stats["participants"], "participant")}, \
{stats["rows"]} rows at 10 Hz. Each session is one participant breathing to chimes
with the Ommie robot, on a table or in their lap, with the robot's body breathing or still.

## Dataset structure

Sessions per condition and cadence:

{header}{rows}
- `data/<session>.parquet`, one row per 10 Hz step: `t` (s), `belt_force_n` (the respiration
  belt, N), `acc_x..z` (m/s^2) and `gyro_x..z` (rad/s) from the robot's IMU, `motor_mm` (the
  robot body's position), `cue_phase` (what the chimes asked for), `phase4` (0 inhale, 1 top
  hold, 2 exhale, 3 bottom hold, -2 deviance, -1 unlabeled), `phase3` (0 inhale, 1 hold,
  2 exhale, -2, -1) and `age_*_s`, the age of each stream's sample.
- `video/<session>.parquet` (gated: {plural(video, "session")}, only with consent): `t` and
  `frame`, the robot camera's picture at each row (a JPEG with its metadata removed), row for
  row with the session's data file.
- `sessions.parquet`: one row per session, with its participant's pseudonym, condition,
  cadence, rows, annotators, Cohen's kappa where two annotators labeled it, `video`, and the
  streams' alignment measured from their content (`lag_<pair>_ms`, each with its peak's
  correlation, and `alignment`).
  A measured pair places the camera's stamps in {stats.get("camera_placed", 0)} of \
{plural(stats["sessions"], "session")}.
- `participants.tsv`: pseudonym, age band, gender.
- `splits/participant_folds.tsv` (5 participant-disjoint folds, paper 4.4) and
  `splits/condition_folds.tsv` (per condition: 20% test, 10% validation).
- `labels/<session>.parquet`: both annotators' phases where a session was labeled twice.

Label distribution (phase3, labeled rows): inhale {s["inhale"]:.1%}, hold {s["hold"]:.1%},
exhale {s["exhale"]:.1%} (the paper's data: 28%, 41%, 31%). Deviance rows:
{stats["deviance_rows"]}; unlabeled rows: {stats["unlabeled_rows"]}.

## Loading

```python
import datasets
samples = datasets.load_dataset("path/to/this/folder", "samples", split="train")
video = datasets.load_dataset("path/to/this/folder", "video", split="train")  # frames as images

import mlcroissant
release = mlcroissant.Dataset("path/to/this/folder/croissant.json")
rows = release.records(record_set="samples")

import pyarrow.parquet as pq
one = pq.read_table("data/<session>.parquet").to_pandas()
```

## Uses

Training and evaluating models that tell breathing phases from a social robot's own camera
and motion sensors, on participant-disjoint folds. Guesses that read no person, on these
labels (macro F1 over inhale, hold, exhale): always hold {b["always_hold"]:.2f}, random
{b["random"]:.2f}, random weighted by the class distribution {b["weighted_random"]:.2f} (the
paper reports 0.15, 0.34 and 0.33 on its data); the cue shifted by the lag fitted on the
other folds {blind.get("cue_lag", float("nan")):.2f}; the robot body's motion read as
breathing {blind.get("motor_slope", float("nan")):.2f} (breathing conditions). A model that
reads the participant must beat the last two. The participants' phase was the cue's (at that
lag) on {blind.get("on_cue_share", float("nan")):.0%} of the labeled rows.

## Limitations

Young adults (18-28) from one university, in a lab. The belt is the only ground truth, so
labels carry its placement and the annotators' judgement (two annotators agree on a share of
sessions; see `sessions.parquet`). Participants are pseudonymous, but the video tier shows
faces: it is gated, and only sessions with consent carry it.

## Citation

Ethics: {info.ethics_approval}. Contact: {info.contact}.

```bibtex
{bibtex(info, version)}
```
"""


def datasheet(info: ReleaseInfo, version: str, stats: dict) -> str:
    """The datasheets-for-datasets questions, answered from release.toml and the build."""
    answers = {
        "For what purpose was the dataset created?": info.purpose,
        "Who created the dataset and who funded it?": f"{', '.join(info.authors)}. " + info.funding,
        "What do the instances represent?": "One 90 s guided deep-breathing session of one "
        "participant in one robot condition and cadence, as 10 Hz rows of sensor values and "
        "labels.",
        "How many instances are there?": f"{stats['sessions']} sessions of "
        f"{stats['participants']} participants, {stats['rows']} rows.",
        "Is any information missing?": f"{stats['unlabeled_rows']} rows are unlabeled and "
        f"{stats['deviance_rows']} rows are marked deviance; sessions without labels, "
        "incomplete sessions and sessions with unsynchronised clocks are left out.",
        "Does the dataset identify people or contain sensitive data?": "Participants appear under "
        "keyed pseudonyms with age bands and gender only; face video is in a gated tier, only "
        "with consent, with all JPEG metadata removed.",
        "How was the data collected?": "On the Ommie robot: a Pi camera, a BNO055 IMU, the body "
        "motor and a Vernier respiration belt, on clocks kept in sync by chrony.",
        "Was ethical review conducted?": info.ethics_approval,
        "How was the data labeled?": "Belt curves labeled in Label Studio with written rules, "
        "pre-annotated by a slope segmenter; a stratified share labeled twice for agreement.",
        "How is the dataset distributed, and under which license?": info.license,
        "Who maintains it and how to reach them?": info.contact,
        "Will it be updated?": f"Versioned releases; this is {version}. See CHANGES.",
    }
    body = "".join(f"## {q}\n\n{a}\n\n" for q, a in answers.items())
    return f"# Datasheet: {info.title} {version}\n\n{body}"
