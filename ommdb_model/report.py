"""The training run's report: results.json, report.md with the per-fold table beside the
naive baselines, the confusion matrix, and one session's predictions against its labels
(the paper's Figure 5) as PNGs."""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np

from ommdb_model.evaluation import Scores
from ommdb_model.network import CLASS_NAMES as NAMES
from ommdb_model.release_data import SessionRows


@dataclass(frozen=True)
class FoldResult:
    name: str
    sessions: dict[str, int]  # train, validation, test
    scores: Scores
    best_epoch: int
    epochs: int
    seconds: float
    breakdown: dict = field(default_factory=dict)  # by_condition, off_cue (evaluation.py)
    only: str = ""  # the one condition it trained and tested on (folds.py)
    threads: int = 0  # torch's, where it trained

    def to_dict(self) -> dict:
        s = self.scores
        return {
            "name": self.name,
            "sessions": self.sessions,
            "frames": s.frames,
            "macro_f1": s.macro_f1,
            "per_class_f1": dict(zip(NAMES, s.per_class_f1, strict=True)),
            "cue_lag": s.cue_lag,
            "motor_slope": s.motor_slope,
            "always_hold": s.always_hold,
            "random": s.random,
            "weighted_random": s.weighted_random,
            "confusion": s.confusion.tolist(),
            "best_epoch": self.best_epoch,
            "epochs": self.epochs,
            "train_seconds": round(self.seconds, 1),
            "only": self.only,
            "threads": self.threads,
            **self.breakdown,
        }


def summary(folds: list[FoldResult]) -> dict:
    mean = float(np.mean([f.scores.macro_f1 for f in folds]))
    naive = float(
        max(
            np.mean([f.scores.always_hold for f in folds]),
            np.mean([f.scores.random for f in folds]),
            np.mean([f.scores.weighted_random for f in folds]),
        )
    )
    cue_lag = float(np.mean([f.scores.cue_lag for f in folds]))
    return {
        "folds_in_mean": len(folds),
        "mean_macro_f1": mean,
        "best_naive_baseline": naive,
        "ratio_to_best_naive": mean / naive if naive else float("nan"),
        "mean_cue_lag": cue_lag,
        "ahead_of_cue_lag": mean - cue_lag,
    }


def table2(folds: list[FoldResult]) -> list[dict]:
    """The paper's Table 2 (5.3): per test condition, the model that learned only it ("same")
    beside the one that learned every condition ("all"), on the same test sessions, with cue +
    lag there as the all-conditions fold fitted it."""
    every = next((f for f in folds if not f.only), None)
    if every is None:
        return []
    same = {f.only: f.scores.macro_f1 for f in folds if f.only}
    if not same:
        return []
    rows = []
    for condition, cell in every.breakdown["by_condition"].items():
        alone = same.get(condition, float("nan"))  # no session of it to train, validate, test
        rows.append(
            {
                "condition": condition,
                "same": alone,
                "all": cell["model"],
                "delta": cell["model"] - alone,
                "cue_lag": cell["cue_lag"],
            }
        )
    return rows


def confusion_png(path: Path, confusion: np.ndarray) -> None:
    shares = confusion / np.maximum(confusion.sum(axis=1, keepdims=True), 1)
    fig, ax = plt.subplots(figsize=(4.2, 3.6))
    ax.imshow(shares, cmap="Blues", vmin=0, vmax=1)
    for i in range(3):
        for j in range(3):
            colour = "white" if shares[i, j] > 0.5 else "black"
            ax.text(
                j,
                i,
                f"{shares[i, j]:.2f}\n{confusion[i, j]}",
                ha="center",
                va="center",
                color=colour,
                fontsize=9,
            )
    ax.set_xticks(range(3), NAMES)
    ax.set_yticks(range(3), NAMES)
    ax.set_xlabel("predicted")
    ax.set_ylabel("labeled")
    ax.set_title("all folds' test frames")
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


def session_png(path: Path, rows: SessionRows, guess: np.ndarray) -> None:
    """Labels and predictions as levels over time, the belt force above them."""
    fig, (belt, phases) = plt.subplots(
        2, 1, figsize=(10, 4), sharex=True, gridspec_kw={"height_ratios": [1, 1.2]}
    )
    belt.plot(rows.t, rows.belt_force_n, color="0.3", linewidth=0.8)
    belt.set_ylabel("belt (N)")
    labeled = np.where(rows.phase3 >= 0, rows.phase3, np.nan)
    phases.step(rows.t, labeled, where="post", color="tab:green", label="labels", linewidth=2)
    phases.step(rows.t, guess, where="post", color="tab:red", label="predicted", linewidth=1)
    phases.set_yticks(range(3), NAMES)
    phases.set_xlabel("time (s)")
    phases.legend(loc="upper right", fontsize=8)
    belt.set_title(f"{rows.session}: predicted phases against the labels")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def markdown(run: dict, folds: list[FoldResult]) -> str:
    lines = [
        f"# Reference model on {run['release']} ({run['folds']} folds)",
        "",
        "| fold | test sessions | frames | macro F1 | inhale | hold | exhale | cue + lag "
        "| motor slope | always hold | random | weighted random | best epoch | seconds |",
        "|---|---|---|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    for f in folds:
        s = f.scores
        lines.append(
            f"| {f.name} | {f.sessions['test']} | {s.frames} | {s.macro_f1:.3f} | "
            + " | ".join(f"{v:.3f}" for v in s.per_class_f1)
            + f" | {s.cue_lag:.3f} | {s.motor_slope:.3f} | {s.always_hold:.3f} | {s.random:.3f} "
            f"| {s.weighted_random:.3f} | {f.best_epoch} "
            f"| {f.seconds:.0f} |"
        )
    lines += _condition_table([f for f in folds if not f.only])
    if run["table2"]:
        lines += [
            "",
            "The paper's Table 2: each test condition's model trained on it alone (same) and on "
            "every condition (all), on the same test sessions.",
            "",
            "| test condition | same F1 | all F1 | delta F1 | cue + lag |",
            "|---|---|---|---|---|",
        ]
        lines += [
            f"| {r['condition']} | "
            + (f"{r['same']:.3f}" if not np.isnan(r["same"]) else "no model of its own")
            + f" | {r['all']:.3f} | {r['delta']:+.3f} | {r['cue_lag']:.3f} |"
            for r in run["table2"]
        ]
    total = run["summary"]
    lines += [
        "",
        f"Mean macro F1 {total['mean_macro_f1']:.3f}; best naive baseline "
        f"{total['best_naive_baseline']:.3f} ({total['ratio_to_best_naive']:.2f}x); "
        f"cue + lag (the cue shifted by the lag fitted on each fold's training sessions, "
        f"reading no person) {total['mean_cue_lag']:.3f}. "
        f"Training took {run['train_seconds']:.0f} s, {run['folds_side_by_side']} fold(s) at a "
        f"time on {run['threads']} CPU thread(s) each.",
        "",
        "![confusion](confusion.png)",
        "",
        f"![one session]({run['figure_session']}.png)",
        "",
    ]
    return "\n".join(lines)


def _condition_table(folds: list[FoldResult]) -> list[str]:
    """Per test condition, and on the off-cue frames: the model beside the guesses that read
    no person, each a mean over the folds that test it."""
    rows = [f.breakdown for f in folds if f.breakdown]
    if not rows:
        return []
    lines = [
        "",
        "| test frames | folds | macro F1 | cue + lag | motor slope | weighted random |",
        "|---|---|---|---|---|---|",
    ]
    conditions = sorted({c for r in rows for c in r["by_condition"]})
    for condition in conditions:
        cells = [r["by_condition"][condition] for r in rows if condition in r["by_condition"]]
        means = [np.mean([c[k] for c in cells]) for k in ("model", "cue_lag", "motor_slope")]
        lines.append(
            f"| {condition} | {len(cells)} | "
            + " | ".join(f"{m:.3f}" for m in means)
            + f" | {np.mean([c['weighted_random'] for c in cells]):.3f} |"
        )
    off = [r["off_cue"] for r in rows if r["off_cue"]["frames"]]
    if off:
        share = np.mean([o["share"] for o in off])
        lines.append(
            f"| off the cue ({share:.0%} of cued frames) | {len(off)} | "
            f"{np.mean([o['model'] for o in off]):.3f} | 0 (by definition) | | "
            f"{np.mean([o['weighted_random'] for o in off]):.3f} |"
        )
    return lines


def write(out: Path, run: dict, folds: list[FoldResult]) -> None:
    # each test frame once: a one-condition fold tests a part of the all-conditions fold's
    total = np.sum([f.scores.confusion for f in folds if not f.only], axis=0)
    confusion_png(out / "confusion.png", total)
    document = {**run, "fold_results": [f.to_dict() for f in folds], "confusion": total.tolist()}
    (out / "results.json").write_text(json.dumps(document, indent=2) + "\n")
    (out / "report.md").write_text(markdown(run, folds))
