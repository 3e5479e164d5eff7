"""The dataset card (README.md with a Hugging Face YAML header) and the datasheet, with
statistics computed from the release itself, and the paper's naive baselines for calibration."""

from __future__ import annotations

from collections import Counter

import numpy as np

CLASSES = ("inhale", "hold", "exhale")


def macro_f1(truth: np.ndarray, guess: np.ndarray, classes: int = 3) -> float:
    scores = []
    for c in range(classes):
        tp = np.sum((guess == c) & (truth == c))
        fp = np.sum((guess == c) & (truth != c))
        fn = np.sum((guess != c) & (truth == c))
        scores.append(0.0 if tp == 0 else 2 * tp / (2 * tp + fp + fn))
    return float(np.mean(scores))


def naive_baselines(phase3: np.ndarray, seed: int = 0, runs: int = 10) -> dict[str, float]:
    """Paper 5.1: always the dominant class, and random draws by the class distribution."""
    labeled = phase3[phase3 >= 0]
    if len(labeled) == 0:
        return {"always_hold": 0.0, "random_by_distribution": 0.0}
    shares = np.bincount(labeled, minlength=3) / len(labeled)
    rng = np.random.default_rng(seed)
    random_f1 = np.mean(
        [macro_f1(labeled, rng.choice(3, len(labeled), p=shares)) for _ in range(runs)]
    )
    return {
        "always_hold": macro_f1(labeled, np.full(len(labeled), 1)),
        "random_by_distribution": float(random_f1),
    }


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
        "baselines": naive_baselines(phase3),
    }


def card(info: dict, version: str, stats: dict) -> str:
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
    return f"""---
license: other
pretty_name: {info["title"]}
configs:
- config_name: default
  data_files: "data/*.parquet"
---
# {info["title"]} {version}

{stats["sessions"]} sessions of {stats["participants"]} participants, {stats["rows"]} rows at 10 Hz.

Sessions per condition and cadence:

{header}{rows}
Label distribution (phase3, labeled rows): inhale {s["inhale"]:.1%}, hold {s["hold"]:.1%},
exhale {s["exhale"]:.1%} (the paper's data: 28%, 41%, 31%). Deviance rows:
{stats["deviance_rows"]}; unlabeled rows: {stats["unlabeled_rows"]}.

Naive baselines on these labels (macro F1 over inhale, hold, exhale): always hold
{b["always_hold"]:.2f}, random by the class distribution {b["random_by_distribution"]:.2f}
(the paper reports 0.15 and 0.34 on the real data).

Columns of `data/*.parquet`: `t`, `belt_force_n`, `acc_x..z`, `gyro_x..z`, `motor_mm`,
`cue_phase`, `phase4` (0 inhale, 1 top hold, 2 exhale, 3 bottom hold, -2 deviance,
-1 unlabeled), `phase3` (0 inhale, 1 hold, 2 exhale, -2, -1) and `age_*_s`.
Load with `datasets.load_dataset("parquet", data_files="data/*.parquet")` or with the
Croissant description `croissant.json`. The video tier (`video/`) is gated.

Splits: `splits/participant_folds.tsv` (5 participant-disjoint folds, paper 4.4) and
`splits/condition_folds.tsv` (per condition: 20% test, 10% validation).

Ethics: {info["ethics_approval"]}. Contact: {info["contact"]}. Cite: {info["citation"]}
"""


def datasheet(info: dict, version: str, stats: dict) -> str:
    """The datasheets-for-datasets questions, answered from release.toml and the build."""
    answers = {
        "For what purpose was the dataset created?": info.get(
            "purpose", "To classify deep-breathing phases from a social robot's own sensors."
        ),
        "Who created the dataset and who funded it?": f"{', '.join(info['authors'])}. "
        + info.get("funding", "Funding: see the citation."),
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
        "Was ethical review conducted?": info["ethics_approval"],
        "How was the data labeled?": "Belt curves labeled in Label Studio with written rules, "
        "pre-annotated by a slope segmenter; a stratified share labeled twice for agreement.",
        "How is the dataset distributed, and under which license?": info["license"],
        "Who maintains it and how to reach them?": info["contact"],
        "Will it be updated?": f"Versioned releases; this is {version}. See CHANGES.",
    }
    body = "".join(f"## {q}\n\n{a}\n\n" for q, a in answers.items())
    return f"# Datasheet: {info['title']} {version}\n\n{body}"
