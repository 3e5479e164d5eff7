"""Which sessions train, validate and test each fold, from the release's own splits: for
participant folds, each fold in turn tests, the next one validates, the rest train."""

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
    split_of = release.folds("condition")
    parts = {
        name: [s for s in release.sessions if split_of.get(s["session"]) == name]
        for name in ("train", "validation", "test")
    }
    empty = [name for name, sessions in parts.items() if not sessions]
    if empty:
        raise ModelInputError(
            f"{release.folder}: no video session in the condition split's {', '.join(empty)}; "
            "use --folds participant or a release with more sessions"
        )
    return [Fold("condition split", parts["train"], parts["validation"], parts["test"])]


def folds_of(release: Release, scheme: str) -> list[Fold]:
    if scheme == "participant":
        return participant_folds(release)
    if scheme == "condition":
        return condition_split(release)
    raise ModelInputError(f"--folds {scheme}: use participant or condition")
