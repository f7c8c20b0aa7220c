"""``--metadata F.toml``: what a chart office asks for, read and checked with one-line
errors naming the file; the survey period (``survey_start``/``survey_end``) as TOML
dates or strings."""

from __future__ import annotations

import pytest

from tin_refine.errors import InputError
from tin_refine.products.metadata import read_metadata


def test_a_full_file_is_read_with_its_survey_period(tmp_path):
    path = tmp_path / "m.toml"
    path.write_text('organisation = "O"\nsurvey_ids = ["H1"]\n'
                    'survey_start = 2019-06-03\nsurvey_end = "2019-07-21"\n')  # fmt: skip
    meta = read_metadata(path)
    assert meta.survey_period() == ("2019-06-03", "2019-07-21")
    assert meta.survey_ids == ("H1",)
    assert "survey_start" not in meta.missing() and "individual" in meta.missing()


@pytest.mark.parametrize(
    "text, message",
    [
        ('survey_start = "June 2019"\nsurvey_end = "2019-07-21"', "ISO 8601 date"),
        ('survey_start = "2019-06-03"', "go together"),
        ('survey_start = 2019-08-01\nsurvey_end = 2019-07-21', "is after survey_end"),
        ('surveyor = "x"', "unknown metadata key 'surveyor'"),
        ('role = "boss"', "role must be one of"),
    ],
)
def test_bad_metadata_is_one_line_naming_the_file(tmp_path, text, message):
    path = tmp_path / "m.toml"
    path.write_text(text + "\n")
    with pytest.raises(InputError, match=message) as caught:
        read_metadata(path)
    assert str(caught.value).startswith(str(path)) and "\n" not in str(caught.value)
