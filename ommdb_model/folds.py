"""Which sessions train, validate and test each fold, from the release's own splits: for
participant folds, each fold in turn tests, the next one validates, the rest train; for the
condition split, one model learns every condition and one each condition alone (the paper's
Table 2)."""

from __future__ import annotations

from dataclasses import dataclass

from ommdb_model.errors import ModelInputError
from ommdb_model.release_data import Release


@dataclass(frozen=True)
class Fold:
    name: str
    train: list[dict]
    validation: list[dict]
    test: list[dict]
    only: str = ""  # the one condition it trains and tests on; "" for every condition


def participant_folds(release: Release) -> list[Fold]:
    fold_of = release.folds("participant")
    by_fold: dict[int, list[dict]] = {}
    for s in release.sessions:
        if s["participant"] not in fold_of:
            raise ModelInputError(
                f"{release.folder}: participant {s['participant']} has no fold in "
                "splits/participant_folds.tsv; run `label verify` on the release"
            )
        by_fold.setdefault(fold_of[s["participant"]], []).append(s)
    numbers = sorted(by_fold)
    if len(numbers) < 3:
        raise ModelInputError(
            f"{release.folder}: its video sessions fall in {len(numbers)} participant fold(s); "
            "training, validation and test need 3: add participants with video consent"
        )
    folds = []
    for i, k in enumerate(numbers):
        v = numbers[(i + 1) % len(numbers)]
        train = [s for n in numbers if n not in (k, v) for s in by_fold[n]]
        folds.append(Fold(f"participant fold {k}", train, by_fold[v], by_fold[k]))
    return folds


def condition_split(release: Release) -> list[Fold]:
    """The model of every condition first, then, where there is more than one condition, a
    model of each alone that has sessions to train, validate and test on; each tests on the
    split's test sessions of what it learned."""
    split_of = release.folds("condition")
    every = _split_fold(release, split_of, "")
    empty = [part for part in ("train", "validation", "test") if not getattr(every, part)]
    if empty:
        raise ModelInputError(
            f"{release.folder}: no video session in the condition split's {', '.join(empty)}; "
            "use --folds participant or a release with more sessions"
        )
    conditions = sorted({s["condition"] for s in release.sessions})
    alone = [_split_fold(release, split_of, c) for c in conditions] if len(conditions) > 1 else []
    return [every, *(f for f in alone if f.train and f.validation and f.test)]


def _split_fold(release: Release, split_of: dict[str, str], only: str) -> Fold:
    def part(name: str) -> list[dict]:
        return [
            s
            for s in release.sessions
            if split_of.get(s["session"]) == name and only in ("", s["condition"])
        ]

    name = f"condition split, {only} only" if only else "condition split"
    return Fold(name, part("train"), part("validation"), part("test"), only)


def folds_of(release: Release, scheme: str) -> list[Fold]:
    if scheme == "participant":
        return participant_folds(release)
    if scheme == "condition":
        return condition_split(release)
    raise ModelInputError(f"--folds {scheme}: use participant or condition")
