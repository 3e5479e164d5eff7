"""Per-module counts of the cosmic-ray sessions, and with --survivors each surviving mutant
with its diff (docs/mutation-testing.md).

usage: summary.py [--survivors] MODULE ...   (sessions in $MUTATION_OUT, default
/tmp/ommdb-mutation; cosmic-ray from $COSMIC_RAY)
"""

from __future__ import annotations

import collections
import json
import os
import subprocess
import sys


def results(name: str):
    session = os.path.join(os.environ.get("MUTATION_OUT", "/tmp/ommdb-mutation"), f"{name}.sqlite")
    dump = subprocess.run(
        [os.environ.get("COSMIC_RAY", "cosmic-ray"), "dump", session],
        capture_output=True,
        text=True,
        check=True,
    ).stdout
    return [json.loads(line) for line in dump.splitlines()]


def main() -> None:
    show = "--survivors" in sys.argv
    names = [a for a in sys.argv[1:] if not a.startswith("--")]
    print(
        f"{'module':10} {'run':>4} {'killed':>6} {'timeout':>7} {'survived':>8} "
        f"{'incomp.':>7} {'score':>6} {'skipped':>7} pending"
    )
    for name in names:
        c: collections.Counter[str] = collections.Counter()
        survivors = []
        for item, result in results(name):
            if result is None:
                c["pending"] += 1
            elif result["worker_outcome"] == "skipped":
                c["skipped"] += 1
            elif result["worker_outcome"] != "normal":
                c["incompetent"] += 1
            elif result["test_outcome"] == "survived":
                c["survived"] += 1
                survivors.append((item, result))
            elif result["test_outcome"] == "killed":
                c["timeout" if result["output"] == "timeout" else "killed"] += 1
            else:
                c["incompetent"] += 1
        run = c["killed"] + c["timeout"] + c["survived"]
        score = (c["killed"] + c["timeout"]) / run * 100 if run else 0.0
        print(
            f"{name:10} {run:4} {c['killed']:6} {c['timeout']:7} {c['survived']:8} "
            f"{c['incompetent']:7} {score:5.1f}% {c['skipped']:7} {c['pending']}"
        )
        if not show:
            continue
        for item, result in sorted(survivors, key=lambda s: s[0]["mutations"][0]["start_pos"]):
            m = item["mutations"][0]
            op = m["operator_name"].split("/")[1]
            print(f"  L{m['start_pos'][0]} {op} [{m['definition_name']}] {item['job_id'][:8]}")
            for line in result["diff"].splitlines():
                if line[:1] in "+-" and not line.startswith(("---", "+++")):
                    print("     ", line.strip()[:150])


if __name__ == "__main__":
    main()
