"""The key tables of the study-file reference in docs/studies.md, generated from the
schema (print them with ``python -m granulab.study.reference``; a test checks that
docs/studies.md holds them verbatim)."""
from __future__ import annotations

from ..config.reference import model_table
from .schema import ClusterSection, StudySpec

SECTIONS = [("top-level keys", StudySpec), ("[cluster]", ClusterSection)]


def study_reference_markdown() -> str:
    parts = []
    for title, model in SECTIONS:
        parts += [f"### {title}", "", model_table(model), ""]
    return "\n".join(parts).strip() + "\n"


if __name__ == "__main__":  # pragma: no cover
    print(study_reference_markdown())
