"""Case schema: round trip, generated reference up to date, error messages."""
from __future__ import annotations

from pathlib import Path

import pytest

from granulab.cli import CASES_DIR
from granulab.config import case_from_dict, dump_case, load_case
from granulab.config.reference import case_reference_markdown
from granulab.errors import CaseError

ROOT = Path(__file__).resolve().parents[1]


@pytest.mark.parametrize("path", [p for p in sorted(CASES_DIR.rglob("*.toml"))
                                  if p.relative_to(CASES_DIR).parts[0] not in ("flowsheets", "studies")], ids=lambda p: p.stem)
def test_shipped_case_round_trips_through_toml(path, tmp_path):
    case = load_case(path)
    again = tmp_path / "again.toml"
    again.write_text(dump_case(case))
    assert load_case(again).model_dump() == case.model_dump()


def test_case_reference_is_up_to_date():
    assert (ROOT / "docs" / "case-reference.md").read_text().strip() == case_reference_markdown().strip()


def test_error_names_key_value_and_range():
    data = {"run": {"end_time": -1.0, "dt": 1e-5}, "domain": {"lo": [0, 0, 0], "hi": [1, 1, 1]},
            "materials": [{"name": "g", "density": 2500, "youngs_modulus": 1e7, "poisson_ratio": 0.7}],
            "interactions": [{"materials": ["g", "g"], "restitution": 1.5, "friction": 0.3}]}
    with pytest.raises(CaseError) as ei:
        case_from_dict(data, "my.toml")
    msg = str(ei.value)
    assert "my.toml" in msg
    assert "[run.end_time]" in msg and "greater than 0" in msg and "-1.0" in msg
    assert "[materials.0.poisson_ratio]" in msg and "less than 0.5" in msg
    assert "[interactions.0.restitution]" in msg and "less than or equal to 1" in msg
