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

Every key is optional; a product without them says "not given" rather than inventing a
value, and the command's summary names the missing ones.
"""

from __future__ import annotations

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

    def __post_init__(self) -> None:
        if self.role not in ROLES:
            raise InputError(f"metadata role must be one of {', '.join(ROLES)}, got {self.role!r}")

    def missing(self) -> list[str]:
        """What a chart office would ask for and is not given."""
        wanted = ("organisation", "individual", "licence", "survey_ids")
        return [name for name in wanted if not getattr(self, name)]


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
    for key, value in data.items():
        if key != "survey_ids" and not isinstance(value, str):
            raise InputError(f"{path}: metadata {key!r} must be a string, got {value!r}")
    data["survey_ids"] = tuple(str(i) for i in ids)
    try:
        return ProductMetadata(**data)
    except InputError as exc:
        raise InputError(f"{path}: {exc}") from None
