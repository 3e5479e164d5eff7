"""croissant.json (Croissant 1.1 with the Responsible-AI vocabulary): every file with its
sha256, and record sets for the sessions table and the 10 Hz samples."""

from __future__ import annotations

import json

from ommdb_label.release.inputs import ReleaseInfo

CONTEXT = {
    "@language": "en",
    "@vocab": "https://schema.org/",
    "citeAs": "cr:citeAs",
    "column": "cr:column",
    "conformsTo": "dct:conformsTo",
    "cr": "http://mlcommons.org/croissant/",
    "rai": "http://mlcommons.org/croissant/RAI/",
    "data": {"@id": "cr:data", "@type": "@json"},
    "dataType": {"@id": "cr:dataType", "@type": "@vocab"},
    "dct": "http://purl.org/dc/terms/",
    "examples": {"@id": "cr:examples", "@type": "@json"},
    "extract": "cr:extract",
    "field": "cr:field",
    "fileProperty": "cr:fileProperty",
    "fileObject": "cr:fileObject",
    "fileSet": "cr:fileSet",
    "format": "cr:format",
    "includes": "cr:includes",
    "isLiveDataset": "cr:isLiveDataset",
    "jsonPath": "cr:jsonPath",
    "key": "cr:key",
    "md5": "cr:md5",
    "parentField": "cr:parentField",
    "path": "cr:path",
    "recordSet": "cr:recordSet",
    "references": "cr:references",
    "regex": "cr:regex",
    "repeated": "cr:repeated",
    "replace": "cr:replace",
    "sc": "https://schema.org/",
    "separator": "cr:separator",
    "source": "cr:source",
    "subField": "cr:subField",
    "transform": "cr:transform",
    "samplingRate": "cr:samplingRate",
    "equivalentProperty": "cr:equivalentProperty",
}
PARQUET = "application/x-parquet"
RAI_COLLECTION = (
    "Participants breathed along with audio chimes in 4 robot conditions x 3 cadences, 90 s "
    "each; camera, IMU, body motor and respiration belt recorded on chrony-synchronised clocks."
)
RAI_ANNOTATION = (
    "Two annotators labeled belt-force curves in Label Studio with written rules; a stratified "
    "10% was labeled by both to measure agreement (percent matching, Cohen's kappa)."
)
RAI_SENSITIVE = (
    "Pseudonymous participant ids (keyed HMAC), age bands and gender; video of faces only in a "
    "separate gated tier, for consenting participants, with JPEG metadata stripped."
)
SAMPLE_FIELDS = {
    "t": "sc:Float",
    "belt_force_n": "sc:Float",
    "acc_x": "sc:Float",
    "acc_y": "sc:Float",
    "acc_z": "sc:Float",
    "gyro_x": "sc:Float",
    "gyro_y": "sc:Float",
    "gyro_z": "sc:Float",
    "motor_mm": "sc:Float",
    "cue_phase": "sc:Integer",
    "phase4": "sc:Integer",
    "phase3": "sc:Integer",
}
SESSION_FIELDS = {
    "session": "sc:Text",
    "participant": "sc:Text",
    "condition": "sc:Text",
    "cadence": "sc:Text",
    "n_rows": "sc:Integer",
    "annotators": "sc:Integer",
    "video": "sc:Boolean",
}


def _fields(record_set: str, source: dict, fields: dict[str, str]) -> list[dict]:
    return [
        {
            "@type": "cr:Field",
            "@id": f"{record_set}/{name}",
            "name": name,
            "dataType": kind,
            "source": {**source, "extract": {"column": name}},
        }
        for name, kind in fields.items()
    ]


def croissant(info: ReleaseInfo, version: str, hashes: dict[str, str]) -> bytes:
    """The Croissant metadata of the release whose files (relative path: sha256) are `hashes`."""
    distribution = []
    for rel in sorted(hashes):
        distribution.append(
            {
                "@type": "cr:FileObject",
                "@id": rel,
                "name": rel,
                "contentUrl": rel,
                "encodingFormat": PARQUET if rel.endswith(".parquet") else "text/plain",
                "sha256": hashes[rel],
            }
        )
    distribution.append(
        {
            "@type": "cr:FileSet",
            "@id": "session-files",
            "name": "session-files",
            "encodingFormat": PARQUET,
            "includes": "data/*.parquet",
        }
    )
    record_sets = [
        {
            "@type": "cr:RecordSet",
            "@id": "sessions",
            "name": "sessions",
            "field": _fields(
                "sessions", {"fileObject": {"@id": "sessions.parquet"}}, SESSION_FIELDS
            ),
        },
        {
            "@type": "cr:RecordSet",
            "@id": "samples",
            "name": "samples",
            "description": "10 Hz rows of every session; phase4/phase3 -2 deviance, -1 unlabeled",
            "field": _fields("samples", {"fileSet": {"@id": "session-files"}}, SAMPLE_FIELDS),
        },
    ]
    document = {
        "@context": CONTEXT,
        "@type": "sc:Dataset",
        "conformsTo": "http://mlcommons.org/croissant/1.1",
        "name": info.title,
        "description": info.description or info.title,
        "version": version,
        "license": info.license,
        "url": info.url,
        "citeAs": info.citation,
        "creator": [{"@type": "sc:Person", "name": a} for a in info.authors],
        "datePublished": info.date_published,
        "rai:dataCollection": RAI_COLLECTION,
        "rai:dataAnnotationProtocol": RAI_ANNOTATION,
        "rai:personalSensitiveInformation": RAI_SENSITIVE,
        "rai:dataUseCases": "Classifying deep-breathing phases from robot-mounted sensors.",
        "rai:dataLimitations": "Young adults (18-28) from one university; lab setting.",
        "rai:dataSocialImpact": info.ethics_approval,
        "distribution": distribution,
        "recordSet": record_sets,
    }
    return (json.dumps(document, indent=1, sort_keys=True) + "\n").encode()
