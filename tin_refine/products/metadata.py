"""Who made a product and on what terms: the metadata a chart office checks (BAG's ISO
19139 citation, contact and legal constraints; S-102's discovery metadata).

Given to ``tin-refine grid``/``build`` as ``--metadata F.toml``::

    title = "Cove Point, Chesapeake Bay: 10 m bathymetry"
    organisation = "Example Hydrographic Office"
    individual = "A. Surveyor"          # contact person
    position = "Hydrographer"
    role = "author"                     # ISO 19115 CI_RoleCode
    email = "survey@example.org"
    licence = "CC-BY-4.0"               # goes to the legal constraints
    survey_ids = ["H13000", "F00788"]   # the source surveys
    producer_code = "US00"              # S-102 file names: 102PPPP…
    abstract = "…"                      # replaces the generated one
    geographic_identifier = "Cove Point, MD, USA"   # S-102 geographicIdentifier
    survey_start = "2019-06-03"         # when the source surveys were run (ISO 8601
    survey_end = "2019-07-21"           # dates): the temporal extent of BAG, S-102, netCDF

Every key is optional; a product without them says "not given" rather than inventing a
value, and the command's summary names the missing ones.
"""

from __future__ import annotations

import datetime as _dt
import os
from dataclasses import dataclass, field, fields
from pathlib import Path

from ..errors import InputError

#: ISO 19115 CI_RoleCode values.
ROLES = (
    "resourceProvider", "custodian", "owner", "user", "distributor", "originator",
    "pointOfContact", "principalInvestigator", "processor", "publisher", "author",
)  # fmt: skip


@dataclass(frozen=True)
class ProductMetadata:
    """See the module notes; every field optional."""

    title: str | None = None
    organisation: str | None = None
    individual: str | None = None
    position: str | None = None
    role: str = "author"
    email: str | None = None
    licence: str | None = None
    survey_ids: tuple[str, ...] = field(default_factory=tuple)
    producer_code: str | None = None
    abstract: str | None = None
    geographic_identifier: str | None = None
    survey_start: str | None = None
    survey_end: str | None = None

    def __post_init__(self) -> None:
        if self.role not in ROLES:
            raise InputError(f"metadata role must be one of {', '.join(ROLES)}, got {self.role!r}")
        dates = [_iso_date(k, getattr(self, k)) for k in ("survey_start", "survey_end")]
        if None in dates and dates != [None, None]:
            raise InputError("metadata survey_start and survey_end go together (give both)")
        if dates[0] is not None and dates[0] > dates[1]:
            raise InputError(
                f"metadata survey_start {self.survey_start} is after survey_end {self.survey_end}"
            )

    def survey_period(self) -> tuple[str, str] | None:
        """``(start, end)`` as given (ISO 8601 dates), or None."""
        if self.survey_start and self.survey_end:
            return self.survey_start, self.survey_end
        return None

    def missing(self) -> list[str]:
        """What a chart office would ask for and is not given."""
        wanted = ("organisation", "individual", "licence", "survey_ids", "survey_start")
        return [name for name in wanted if not getattr(self, name)]


def _iso_date(key: str, value: str | None) -> _dt.date | None:
    if value is None:
        return None
    try:
        return _dt.date.fromisoformat(value)
    except ValueError:
        raise InputError(f"metadata {key} must be an ISO 8601 date (YYYY-MM-DD), got {value!r}") from None


def read_metadata(path: str | os.PathLike[str]) -> ProductMetadata:
    """The :class:`ProductMetadata` of a TOML file; a one-line error names a bad key."""
    try:
        import tomllib
    except ImportError:  # Python < 3.11
        import tomli as tomllib

    path = Path(path)
    try:
        data = tomllib.loads(path.read_text(encoding="utf-8"))
    except OSError as exc:
        raise InputError(f"{path}: cannot read the metadata file: {exc.strerror}") from None
    except tomllib.TOMLDecodeError as exc:
        raise InputError(f"{path}: not valid TOML: {exc}") from None
    known = {f.name for f in fields(ProductMetadata)}
    unknown = sorted(set(data) - known)
    if unknown:
        raise InputError(f"{path}: unknown metadata key {unknown[0]!r}; known: {sorted(known)}")
    ids = data.get("survey_ids", ())
    if isinstance(ids, str):
        ids = (ids,)
    if not all(isinstance(i, (str, int)) for i in ids):
        raise InputError(f"{path}: survey_ids must be a list of strings")
    for key in ("survey_start", "survey_end"):  # a TOML date as well as a string
        if isinstance(data.get(key), _dt.date):
            data[key] = data[key].isoformat()
    for key, value in data.items():
        if key != "survey_ids" and not isinstance(value, str):
            raise InputError(f"{path}: metadata {key!r} must be a string, got {value!r}")
    data["survey_ids"] = tuple(str(i) for i in ids)
    try:
        return ProductMetadata(**data)
    except InputError as exc:
        raise InputError(f"{path}: {exc}") from None
