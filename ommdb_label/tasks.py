"""Label Studio tasks: one per session, with the series inline (valueType json) so the server
needs no access to the data folder, and the segmenter's regions as a prediction."""

from __future__ import annotations

from typing import Any

import numpy as np

from ommdb_collect.log.session import Session
from ommdb_label.belt_series import belt_series
from ommdb_label.phases import STUDIO_NAMES, Region
from ommdb_label.segmenter import pre_annotate
from ommdb_label.studio_config import FROM_NAME, TO_NAME

MODEL_VERSION = "ommdb-belt-decoder-segmenter-3"


def region_results(regions: list[Region]) -> list[dict[str, Any]]:
    return [
        {
            "id": f"r{i}",
            "from_name": FROM_NAME,
            "to_name": TO_NAME,
            "type": "timeserieslabels",
            "value": {
                "start": round(r.start_s, 3),
                "end": round(r.end_s, 3),
                "instant": False,
                "timeserieslabels": [STUDIO_NAMES[r.label]],
            },
        }
        for i, r in enumerate(regions)
    ]


def build_task(session: Session, overlap: bool) -> dict[str, Any]:
    series = belt_series(session)
    m = series.metadata
    data = {
        "session": series.session,
        "participant": m.participant,
        "condition": m.condition,
        "cadence": m.cadence,
        "origin_ns": str(series.origin_ns),
        "overlap": overlap,
        "belt": {
            "time": np.round(series.t_s, 3).tolist(),
            "force": np.round(series.force_n, 4).tolist(),
            "smoothed": np.round(series.smoothed_n, 4).tolist(),
            "cue": series.cue.tolist(),
        },
    }
    regions = pre_annotate(series)
    return {
        "data": data,
        "predictions": [{"model_version": MODEL_VERSION, "result": region_results(regions)}],
    }
