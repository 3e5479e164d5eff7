"""The Label Studio project: a time series of the belt force, smoothed force and cued phase,
labeled with the five OMMDB labels (DESIGN.md 7)."""

from __future__ import annotations

from importlib.resources import files

from ommdb_label.phases import STUDIO_LABELS

COLOURS = {
    "Inhale": "#1f77b4",
    "Top Hold": "#2ca02c",
    "Exhale": "#ff7f0e",
    "Bottom Hold": "#9467bd",
    "Deviance": "#d62728",
}
FROM_NAME, TO_NAME = "phase", "belt"


def labeling_config() -> str:
    labels = "\n".join(
        f'    <Label value="{name}" background="{COLOURS[name]}"/>' for name in STUDIO_LABELS
    )
    return f"""<View>
  <Header value="Session $session"/>
  <TimeSeriesLabels name="{FROM_NAME}" toName="{TO_NAME}">
{labels}
  </TimeSeriesLabels>
  <TimeSeries name="{TO_NAME}" valueType="json" value="$belt" timeColumn="time"
              fixedScale="false" overviewChannels="force">
    <Channel column="force" legend="Force (N)" strokeColor="#333333" units="N"/>
    <Channel column="smoothed" legend="Smoothed force (N)" strokeColor="#17becf" units="N"/>
    <Channel column="cue" strokeColor="#bbbbbb"
             legend="Cued phase (0 inhale, 1 top hold, 2 exhale, 3 bottom hold)"/>
  </TimeSeries>
</View>
"""


def annotation_rules() -> str:
    return files("ommdb_label").joinpath("annotation_rules.md").read_text()
