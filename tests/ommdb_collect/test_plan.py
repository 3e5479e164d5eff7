"""Counterbalanced plans, `collect run --next` and `collect status`."""

from __future__ import annotations

import itertools
import json
from collections import Counter

import pytest

from ommdb_collect.plan import balanced_latin_square, plan_for
from protocols.conditions import CONDITIONS
from tests.conftest import collect

FAST = ("--rig", "fake", "--speed", "sim", "--yes", "--duration", "12")


@pytest.mark.parametrize("n", [2, 3, 6, 9, 12])
def test_a_balanced_latin_square_balances_positions_and_successions(n):
    rows = balanced_latin_square(n)
    copies = 1 if n % 2 == 0 else 2
    assert len(rows) == n * copies
    for position in range(n):
        assert Counter(row[position] for row in rows) == {s: copies for s in range(n)}
    follows = Counter(pair for row in rows for pair in itertools.pairwise(row))
    assert follows == {(a, b): copies for a in range(n) for b in range(n) if a != b}


def test_twelve_participants_balance_the_twelve_sessions_and_plans_are_stable(tmp_path):
    data = tmp_path / "data"
    people = [str(100 + i) for i in range(12)]
    orders = [
        [str(s).split("_", 1)[1] for s in plan_for(data, p, tuple(CONDITIONS)).sessions]
        for p in people
    ]
    sessions = set(orders[0])
    assert len(sessions) == 12
    for position in range(12):  # each session in every position exactly once
        assert sorted(order[position] for order in orders) == sorted(sessions)
    follows = Counter(pair for order in orders for pair in itertools.pairwise(order))
    assert set(follows.values()) == {1} and len(follows) == 12 * 11  # each follows each once
    again = plan_for(data, "105", tuple(CONDITIONS))  # stable once printed
    assert [str(s).split("_", 1)[1] for s in again.sessions] == orders[5]
    study = (data / "study.toml").read_text()
    assert "seed = " in study


def test_a_subset_of_conditions_is_its_own_square(tmp_path):
    data = tmp_path / "data"
    phase = ("not-breathing-table", "not-breathing-lap")
    orders = [plan_for(data, str(200 + i), phase).sessions for i in range(6)]
    assert all(len(o) == 6 and {s.condition for s in o} <= set(phase) for o in orders)
    for position in range(6):
        assert len({o[position].cadence + o[position].condition for o in orders}) == 6


def test_next_walks_the_plan_then_says_the_participant_is_finished(tmp_path):
    data = tmp_path / "data"
    phase = "not-breathing-table,not-breathing-lap"
    planned = json.loads(
        collect(
            "plan", "--participant", "7", "--conditions", phase, "--data", str(data), "--json"
        ).stdout
    )["sessions"]
    for expected in planned:
        done = collect(
            "run", "--participant", "7", "--next", "--conditions", phase, *FAST, "--data", str(data)
        )
        assert done.returncode == 0, done.stderr
        assert f"wrote {data}/raw/7/{expected['session']}.mcap" in done.stdout
    finished = collect(
        "run", "--participant", "7", "--next", "--conditions", phase, *FAST, "--data", str(data)
    )
    assert finished.returncode == 0
    assert finished.stdout.strip() == "participant 7 is finished: all 6 sessions done"
    states = json.loads(
        collect(
            "plan", "--participant", "7", "--conditions", phase, "--data", str(data), "--json"
        ).stdout
    )["sessions"]
    assert {s["state"] for s in states} == {"done"}


def test_a_session_that_needs_a_retake_is_offered_one_never_overwritten(tmp_path):
    data = tmp_path / "data"
    phase = ("--conditions", "not-breathing-table")
    hidden = tmp_path / "hidden.toml"
    hidden.write_text("[fake]\nbelt_worn = false\n")  # a retake at any duration
    first = collect(
        "run",
        "--participant",
        "8",
        "--next",
        *phase,
        *FAST,
        "--rig",
        str(hidden),
        "--data",
        str(data),
    )
    assert first.returncode == 0 and "verdict: retake advised" in first.stdout
    shown = json.loads(
        collect("plan", "--participant", "8", *phase, "--data", str(data), "--json").stdout
    )["sessions"]
    assert shown[0]["state"] == "retake advised"
    retake = collect("run", "--participant", "8", "--next", *phase, *FAST, "--data", str(data))
    assert "take 2: the last one was retake advised" in retake.stderr
    assert f"{shown[0]['session']}_r2.mcap" in retake.stdout
    assert (data / "raw" / "8" / f"{shown[0]['session']}.mcap").exists()  # take 1 kept
    after = json.loads(
        collect("plan", "--participant", "8", *phase, "--data", str(data), "--json").stdout
    )["sessions"]
    assert after[0]["state"] == "retaken" and after[0]["takes"] == 2


def test_status_counts_sessions_labels_and_what_the_release_would_miss(tmp_path):
    from ommdb_label.cleaning import Cleaned
    from ommdb_label.label_store import write_labels
    from ommdb_label.phases import Region
    from tests.log_surgery import copy_log, renamed

    data = tmp_path / "data"
    phase = ("--conditions", "not-breathing-table")
    for participant in ("1", "2"):
        collect("plan", "--participant", participant, *phase, "--data", str(data))
        assert (
            collect(
                "run", "--participant", participant, "--next", *phase, *FAST, "--data", str(data)
            ).returncode
            == 0
        )
    unsynced = tmp_path / "unsynced.toml"
    unsynced.write_text("[fake]\nclock_synchronised = false\n")
    assert (
        collect(
            "run",
            "--participant",
            "2",
            "--next",
            *phase,
            *FAST,
            "--rig",
            str(unsynced),
            "--allow-unsynced",
            "--data",
            str(data),
        ).returncode
        == 0
    )
    labeled = next((data / "raw" / "1").glob("*.mcap")).stem
    for who in ("a@lab", "b@lab"):
        write_labels(data, labeled, who, 1, Cleaned([Region(0, 3, "inhale")]))
    (data / "participants.tsv").write_text(
        "participant\tage\tgender\tvideo_consent\n1\t20\tf\tyes\n"
    )
    companion = "1_companion-lap_4444"  # an extension session: counted apart from the study
    copy_log(
        data / "raw" / "1" / f"{labeled}.mcap",
        data / "raw" / "1" / f"{companion}.mcap",
        metadata=renamed(companion, "1", condition="companion-lap", cadence="4444"),
    )
    report = json.loads(collect("status", "--data", str(data), "--json").stdout)
    assert report["extension_sessions"] == [companion]
    rows = {r["participant"]: r for r in report["participants"]}
    assert 0.8 <= rows["1"].pop("on_cue_share") <= 1.0  # the fake participant follows the cue
    assert rows["1"] == {
        "participant": "1",
        "recorded": 1,
        "usable": 1,
        "incomplete": 0,
        "retaken": 0,
        "labeled": 1,
        "double_labeled": 1,
    }
    assert rows["2"]["recorded"] == 2 and rows["2"]["labeled"] == 0
    assert sum(c["planned"] for c in report["per_condition_cadence"].values()) == 6
    assert sum(c["recorded"] for c in report["per_condition_cadence"].values()) == 3
    missing = report["missing_from_release"]
    assert "participant 2: no row in participants.tsv" in missing
    assert sum("no labels" in m for m in missing) == 2
    assert sum("unsynchronised clock" in m for m in missing) == 1
    shown = collect("status", "--data", str(data))
    assert shown.returncode == 0 and "missing from the next release: 4" in shown.stdout
    assert f"outside the study and its release: {companion}" in shown.stdout
