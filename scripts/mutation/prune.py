"""Mark as skipped the cosmic-ray mutants left out of the count, and optionally keep a random
sample of the rest (docs/mutation-testing.md).

usage: prune.py SESSION.sqlite MODULE.py [--sample N] [--seed S]

Left out:
* binary-operator mutants inside a type annotation: every module has
  `from __future__ import annotations`, so annotations are never evaluated (equivalent);
* arithmetic replaced by `**`, `%`, a shift or a bitwise operator; bitwise replaced by
  anything but bitwise; any comparison replaced by `is` / `is not`.
"""

from __future__ import annotations

import argparse
import ast
import random
import re

from cosmic_ray.work_db import WorkDB, use_db
from cosmic_ray.work_item import WorkerOutcome, WorkResult

ARITH = {"Add", "Sub", "Mul", "Div", "FloorDiv", "Mod", "Pow"}
BITS = {"BitOr", "BitAnd", "BitXor"}


def annotation_spans(source: str) -> list[tuple[tuple[int, int], tuple[int, int]]]:
    spans = []
    for node in ast.walk(ast.parse(source)):
        annotations = []
        if isinstance(node, ast.FunctionDef | ast.AsyncFunctionDef):
            a = node.args
            for arg in [*a.posonlyargs, *a.args, *a.kwonlyargs, a.vararg, a.kwarg]:
                if arg is not None and arg.annotation is not None:
                    annotations.append(arg.annotation)
            if node.returns is not None:
                annotations.append(node.returns)
        elif isinstance(node, ast.AnnAssign):
            annotations.append(node.annotation)
        for n in annotations:
            spans.append(((n.lineno, n.col_offset), (n.end_lineno, n.end_col_offset)))
    return spans


def left_out_operator(name: str) -> bool:
    m = re.match(r"core/ReplaceBinaryOperator_(\w+?)_(\w+)$", name)
    if m:
        source, target = m.groups()
        if source in ARITH:
            return target not in ARITH - {"Pow", "Mod"}
        if source in BITS:
            return target not in BITS
        return True  # shifts: none in these modules
    return bool(re.match(r"core/ReplaceComparisonOperator_(Eq|NotEq|Lt|LtE|Gt|GtE)_Is", name))


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("db")
    parser.add_argument("module")
    parser.add_argument("--sample", type=int)
    parser.add_argument("--seed", type=int, default=2026)
    args = parser.parse_args()
    with open(args.module) as f:
        spans = annotation_spans(f.read())

    def in_annotation(pos) -> bool:
        return any(start <= tuple(pos) <= end for start, end in spans)

    with use_db(args.db, WorkDB.Mode.open) as db:
        kept = []
        for item in list(db.pending_work_items):
            mutation = item.mutations[0]
            reason = None
            if "BinaryOperator" in mutation.operator_name and in_annotation(mutation.start_pos):
                reason = "annotation (never evaluated)"
            elif left_out_operator(mutation.operator_name):
                reason = "operator outside the subset"
            if reason:
                skip = WorkResult(output=reason, worker_outcome=WorkerOutcome.SKIPPED)
                db.set_result(item.job_id, skip)
            else:
                kept.append(item)
        print(f"{args.module}: {len(kept)} mutants kept")
        if args.sample and len(kept) > args.sample:
            # pending items come in random order: sort them first so that the seed decides
            kept.sort(key=lambda i: (i.mutations[0].operator_name, i.mutations[0].occurrence))
            random.Random(args.seed).shuffle(kept)
            skip = WorkResult(output="not in the sample", worker_outcome=WorkerOutcome.SKIPPED)
            for item in kept[args.sample :]:
                db.set_result(item.job_id, skip)
            print(f"  sampled {args.sample} of {len(kept)} (seed {args.seed})")


if __name__ == "__main__":
    main()
