"""`label verify` gets a planted fault for each of its checks, and names it; the card's
published numbers agree with scikit-learn."""

from __future__ import annotations

import getpass
import shutil

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq
import pytest
from sklearn.metrics import f1_score

from ommdb_collect.log.layout import SessionId
from ommdb_collect.log.session import load_session
from ommdb_label.baselines import macro_f1, naive
from ommdb_label.cleaning import Cleaned
from ommdb_label.label_store import write_labels
from ommdb_label.phases import DEVIANCE
from ommdb_label.release.build import build_release
from ommdb_label.release.verify import verify_release
from ommdb_label.truth import true_regions
from tests.conftest import record_fake
from tests.ommdb_label.release_surgery import resum
from tests.ommdb_label.test_release_build import KEY, RELEASE_TOML


def truth_labeled_release(data, people: dict[str, tuple[str, str]], seconds: int = 20):
    """A built release of fake 323 sessions labeled with their truth; `people`: id ->
    (condition, video consent)."""
    for person, (condition, _consent) in people.items():
        record_fake(data, person, condition, "323", "--duration", str(seconds))
        session = f"{person}_{condition}_323"
        truth = true_regions(load_session(data, SessionId.parse(session)))
        write_labels(data, session, "a@lab", 1, Cleaned([r for r in truth if r.label != DEVIANCE]))
    (data / "participants.tsv").write_text(
        "participant\tage\tgender\tvideo_consent\n"
        + "".join(f"{p}\t{20 + i}\tf\t{c}\n" for i, (p, (_, c)) in enumerate(people.items()))
    )
    (data / "release.toml").write_text(RELEASE_TOML)
    report = build_release(data, data.parent / "out", "1.0.0", KEY.encode(), jobs=1)
    assert report.problems == []
    return report.root


@pytest.fixture(scope="module")
def release(tmp_path_factory):
    data = tmp_path_factory.mktemp("verify") / "data"
    people = {"501": ("breathing-table", "no"), "502": ("not-breathing-lap", "no")}
    return truth_labeled_release(data, people)


def rewrite(path, change) -> None:
    table = pq.read_table(path)
    pq.write_table(change(table), path)


def set_column(name, change):
    def apply(table: pa.Table) -> pa.Table:
        i = table.column_names.index(name)
        values = table.column(name).to_numpy(zero_copy_only=False).copy()
        return table.set_column(
            i, table.schema.field(i), pa.array(change(values), table.schema.field(i).type)
        )

    return apply


def first_data(root):
    return sorted((root / "data").glob("*.parquet"))[0]


PLANTS = {
    "an unlisted file": (
        lambda r: (r / "extra.txt").write_text("x"),
        "extra.txt: not in SHA256SUMS",
    ),
    "a row too few": (
        lambda r: rewrite(first_data(r), lambda t: t.slice(0, t.num_rows - 1)),
        "rows, sessions.parquet says",
    ),
    "a broken grid": (
        lambda r: rewrite(
            first_data(r), set_column("t", lambda v: v + (np.arange(len(v)) == 5) * 0.05)
        ),
        "time is not a monotonic 10 Hz grid",
    ),
    "a bad phase4": (
        lambda r: rewrite(
            first_data(r), set_column("phase4", lambda v: np.where(np.arange(len(v)) == 0, 7, v))
        ),
        "phase4 values outside",
    ),
    "a bad phase3": (
        lambda r: rewrite(
            first_data(r), set_column("phase3", lambda v: np.where(np.arange(len(v)) == 0, 3, v))
        ),
        "phase3 values outside",
    ),
    "an original id": (
        lambda r: rewrite(
            r / "sessions.parquet",
            set_column("participant", lambda v: np.array(["501", *v[1:]])),
        ),
        "participant '501' is not a pseudonym",
    ),
    "a data file gone": (
        lambda r: first_data(r).unlink(),
        "listed in sessions.parquet but missing",
    ),
    "a participant in two folds": (
        lambda r: (r / "splits" / "participant_folds.tsv").write_text(
            (r / "splits" / "participant_folds.tsv").read_text()
            + (r / "splits" / "participant_folds.tsv").read_text().splitlines()[1]
            + "\n"
        ),
        "a participant is in more than one fold",
    ),
    "a participant in no fold": (
        lambda r: (r / "splits" / "participant_folds.tsv").write_text(
            "\n".join((r / "splits" / "participant_folds.tsv").read_text().splitlines()[:-1]) + "\n"
        ),
        "folds do not cover exactly the participants",
    ),
    "card counts": (
        lambda r: (r / "README.md").write_text(
            (r / "README.md").read_text().replace("2 sessions of", "3 sessions of")
        ),
        "README.md: the card's counts do not match the files",
    ),
    "a file Croissant hashed, changed": (
        lambda r: rewrite(r / "sessions.parquet", set_column("n_rows", lambda v: v + 1)),
        "croissant.json: does not validate or load",
    ),
    "datasets counts": (
        lambda r: rewrite(r / "sessions.parquet", set_column("n_rows", lambda v: v + 1)),
        "README.md: config samples loads",
    ),
    "an absolute path": (
        lambda r: (r / "CHANGES").write_text("built from /home/alice/ommdb/data\n"),
        "CHANGES: contains an absolute path",
    ),
    "a user name": (
        lambda r: (r / "CHANGES").write_text(f"built by {getpass.getuser()}\n"),
        "CHANGES: contains the user name",
    ),
}


def assert_planted_fault_named(release, tmp_path, make, says) -> None:
    """A sound copy of the release verifies clean; with the fault planted (and SHA256SUMS
    made to agree, unless the fault is in it), verify says `says`."""
    copy = tmp_path / release.name
    shutil.copytree(release, copy)
    assert verify_release(copy) == []  # a sound copy
    sums = (copy / "SHA256SUMS").read_bytes()
    make(copy)
    if (copy / "SHA256SUMS").read_bytes() == sums:  # a fault in SHA256SUMS itself stays
        resum(copy)
    problems = verify_release(copy)
    assert any(says in p for p in problems), problems


@pytest.mark.parametrize("plant", list(PLANTS), ids=list(PLANTS))
def test_each_check_names_its_planted_fault(release, tmp_path, plant):
    assert_planted_fault_named(release, tmp_path, *PLANTS[plant])


@pytest.mark.parametrize("seed", range(5))
def test_macro_f1_and_the_baselines_agree_with_scikit_learn(seed):
    rng = np.random.default_rng(seed)
    truth = rng.choice(3, 500, p=[0.3, 0.4, 0.3])
    guess = rng.choice(3, 500)
    assert macro_f1(truth, guess) == pytest.approx(
        f1_score(truth, guess, average="macro", labels=[0, 1, 2])
    )
    labeled = np.concatenate([truth, [-1, -2, -1]])  # unlabeled and deviance are left out
    baselines = naive(labeled)
    always = f1_score(
        truth, np.ones_like(truth), average="macro", labels=[0, 1, 2], zero_division=0
    )
    assert baselines["always_hold"] == pytest.approx(always)
    shares = np.bincount(truth, minlength=3) / len(truth)
    draws = np.random.default_rng(0)
    expected = np.mean(
        [
            f1_score(
                truth, draws.choice(3, len(truth), p=shares), average="macro", labels=[0, 1, 2]
            )
            for _ in range(10)
        ]
    )
    assert baselines["weighted_random"] == pytest.approx(expected)
    uniform = np.random.default_rng(0)
    expected = np.mean(
        [
            f1_score(truth, uniform.choice(3, len(truth)), average="macro", labels=[0, 1, 2])
            for _ in range(10)
        ]
    )
    assert baselines["random"] == pytest.approx(expected)


def test_a_numeric_id_is_found_where_it_reads_as_an_id_not_as_a_count():
    from ommdb_label.release.verify import _needle

    pattern = _needle("502")
    leaks = ["participant 502", "Participant: 502", "502_breathing-lap_4444", "502"]
    counts = ["502 rows", "1502 samples", "0.502", "v502x"]
    assert [bool(pattern.search(t)) for t in leaks] == [True] * 4
    assert [bool(pattern.search(t)) for t in counts] == [False] * 4


@pytest.mark.parametrize("pid", ["7", "A", "r"])  # "r": also a column name prefix
def test_a_one_character_participant_id_is_scanned_for(release, tmp_path, pid):
    """A one-character id is a common word or count, so it is found where it reads as an id."""
    data = tmp_path / "data"
    data.mkdir()
    (data / "participants.tsv").write_text(
        f"participant\tage\tgender\tvideo_consent\n{pid}\t30\tf\tno\n"
    )
    copy = tmp_path / "copy"
    shutil.copytree(release, copy)
    assert not [p for p in verify_release(copy, data) if "participant id" in p]
    readme = copy / "README.md"
    readme.write_text(readme.read_text() + f"\nThe session {pid}_breathing-table_323 is short.\n")
    resum(copy)
    assert "README.md: contains the original participant id " + pid in verify_release(copy, data)


def test_a_two_character_id_with_a_digit_is_found_in_free_text(release, tmp_path):
    data = tmp_path / "data"
    data.mkdir()
    (data / "participants.tsv").write_text(
        "participant\tage\tgender\tvideo_consent\nP7\t30\tf\tno\n"
    )
    copy = tmp_path / "copy"
    shutil.copytree(release, copy)
    (copy / "CHANGES").write_text("P7 withdrew after the second session.\n")
    resum(copy)
    assert "CHANGES: contains the original participant id P7" in verify_release(copy, data)


@pytest.mark.parametrize(
    ("text", "phone"),
    [
        ("+44 20 7946 0958", True),
        ("+33 1 23 45 67 89", True),
        ("+4915112345678", True),
        ("(415) 555-0199", True),
        ("415-555-0199", True),
        ("07700 900123", True),
        ("grant 12 345 678", False),
        ("cites 2021 2022 2023", False),
        ("1234-5678-9012", False),
        ("published 2026-01-01", False),
        ("266,000 rows", False),
        ("(2024) 123 456", False),
        ("lag +291.0 to +305.7 ms", False),
    ],
)
def test_phone_numbers_are_found_and_lists_of_numbers_are_not(text, phone):
    from ommdb_label.release.leaks import leaks

    assert (leaks(text, set()) == ["a phone number"]) is phone


def test_an_email_or_phone_planted_in_the_card_is_found(release, tmp_path):
    for planted, says in (
        ("jane.doe@example.org", "an e-mail address"),
        ("+44 20 7946 0958", "a phone number"),
    ):
        copy = tmp_path / says / release.name
        shutil.copytree(release, copy)
        (copy / "CHANGES").write_text(f"reach the participant at {planted}\n")
        resum(copy)
        assert verify_release(copy) == [f"CHANGES: contains {says}"]


def test_free_text_in_the_release_participants_tsv_is_found(release, tmp_path):
    copy = tmp_path / release.name
    shutil.copytree(release, copy)
    people = copy / "participants.tsv"
    lines = people.read_text().splitlines()
    pseudonym, band, _ = lines[1].split("\t")
    people.write_text("\n".join([lines[0], f"{pseudonym}\t{band}\tJane Doe", *lines[2:]]) + "\n")
    resum(copy)
    assert verify_release(copy) == [
        "participants.tsv:2: a value that is not a pseudonym, an age band or one of female, "
        "male, non-binary, other, undisclosed"
    ]
