"""The discovery metadata beside an S-102 file: ``MD_<dataset name>.XML``, the ISO 19115-3
record the root attribute ``metadata`` names (as s100py's ``metadataFile`` does).

S-100 (Part 4a and the S-100 4.0 exchange set rules) keeps a dataset's discovery
metadata in an ISO 19115 file named ``MD_`` + the dataset's file name without its
extension + ``.XML``. It holds what a chart office's checker looks for: file identifier,
title, dates, producer and contact, the abstract with the uncertainty model (S-102 has
no place for the interpolation part), the geographic bounding box and the survey period
(``survey_start``/``survey_end`` of ``--metadata``), the horizontal CRS
(EPSG code), the vertical datum, the legal constraints, the source surveys and the
processing step.

Not written: the exchange set's ``CATALOG.XML``. It describes a whole exchange set (its
folder layout, every dataset, its signatures and the producer's certificate), which is
assembled when datasets are issued, not when one grid is made.
"""

from __future__ import annotations

import datetime as _dt
from pathlib import Path
from xml.sax.saxutils import escape

from .metadata import ProductMetadata

NAMESPACES = {
    "mdb": "http://standards.iso.org/iso/19115/-3/mdb/2.0",
    "cit": "http://standards.iso.org/iso/19115/-3/cit/2.0",
    "gco": "http://standards.iso.org/iso/19115/-3/gco/1.0",
    "gex": "http://standards.iso.org/iso/19115/-3/gex/1.0",
    "gml": "http://www.opengis.net/gml/3.2",
    "lan": "http://standards.iso.org/iso/19115/-3/lan/1.0",
    "mcc": "http://standards.iso.org/iso/19115/-3/mcc/1.0",
    "mco": "http://standards.iso.org/iso/19115/-3/mco/1.0",
    "mri": "http://standards.iso.org/iso/19115/-3/mri/1.0",
    "mrl": "http://standards.iso.org/iso/19115/-3/mrl/2.0",
    "mrs": "http://standards.iso.org/iso/19115/-3/mrs/1.0",
}


def discovery_path(dataset: str | Path) -> Path:
    """``102US00COVE.h5`` → ``MD_102US00COVE.XML`` beside it."""
    dataset = Path(dataset)
    return dataset.with_name(f"MD_{dataset.stem}.XML")


def _text(tag: str, value: str) -> str:
    return f"<{tag}><gco:CharacterString>{escape(value)}</gco:CharacterString></{tag}>"


def _party(meta: ProductMetadata) -> str:
    not_given = "not given (tin-refine --metadata)"
    email = (
        "<cit:contactInfo><cit:CI_Contact><cit:address><cit:CI_Address>"
        + _text("cit:electronicMailAddress", meta.email)
        + "</cit:CI_Address></cit:address></cit:CI_Contact></cit:contactInfo>"
        if meta.email
        else ""
    )
    individual = (
        "<cit:individual><cit:CI_Individual>" + _text("cit:name", meta.individual)
        + (_text("cit:positionName", meta.position) if meta.position else "")
        + "</cit:CI_Individual></cit:individual>"
        if meta.individual
        else ""
    )
    return (
        "<cit:CI_Responsibility><cit:role><cit:CI_RoleCode codeList="
        '"http://standards.iso.org/iso/19115/resources/Codelists/cat/codelists.xml#CI_RoleCode"'
        f' codeListValue="{escape(meta.role)}">{escape(meta.role)}</cit:CI_RoleCode></cit:role>'
        "<cit:party><cit:CI_Organisation>"
        + _text("cit:name", meta.organisation or not_given)
        + email + individual
        + "</cit:CI_Organisation></cit:party></cit:CI_Responsibility>"
    )  # fmt: skip


def discovery_xml(
    *,
    dataset: str,
    title: str,
    abstract: str,
    epsg: int,
    vertical_datum: str,
    vertical_datum_code: int,
    bounds: tuple[float, float, float, float] | None,
    created: _dt.datetime,
    meta: ProductMetadata,
    lineage: str,
    generator: str,
) -> str:
    """The ISO 19115-3 discovery record of the module notes."""
    ns = " ".join(f'xmlns:{k}="{v}"' for k, v in NAMESPACES.items())
    date = created.strftime("%Y-%m-%dT%H:%M:%SZ")
    extent = ""
    if bounds is not None:
        west, south, east, north = bounds
        extent = (
            "<gex:geographicElement><gex:EX_GeographicBoundingBox>"
            f"<gex:westBoundLongitude><gco:Decimal>{west:.7f}</gco:Decimal></gex:westBoundLongitude>"
            f"<gex:eastBoundLongitude><gco:Decimal>{east:.7f}</gco:Decimal></gex:eastBoundLongitude>"
            f"<gex:southBoundLatitude><gco:Decimal>{south:.7f}</gco:Decimal></gex:southBoundLatitude>"
            f"<gex:northBoundLatitude><gco:Decimal>{north:.7f}</gco:Decimal></gex:northBoundLatitude>"
            "</gex:EX_GeographicBoundingBox></gex:geographicElement>"
        )  # fmt: skip
    period = meta.survey_period()
    if period is not None:
        extent += (
            "<gex:temporalElement><gex:EX_TemporalExtent><gex:extent>"
            f'<gml:TimePeriod gml:id="survey_period"><gml:beginPosition>{escape(period[0])}'
            f"</gml:beginPosition><gml:endPosition>{escape(period[1])}</gml:endPosition>"
            "</gml:TimePeriod></gex:extent></gex:EX_TemporalExtent></gex:temporalElement>"
        )
    if extent:
        extent = f"<mri:extent><gex:EX_Extent>{extent}</gex:EX_Extent></mri:extent>"
    licence = (f"licence: {meta.licence}" if meta.licence else "licence not given "
               "(tin-refine --metadata)") + "; not for navigation unless the producing office states otherwise"  # fmt: skip
    ids = "".join(
        "<cit:identifier><mcc:MD_Identifier>" + _text("mcc:code", i)
        + _text("mcc:description", "source survey") + "</mcc:MD_Identifier></cit:identifier>"
        for i in meta.survey_ids
    )  # fmt: skip
    place = (
        "<mri:descriptiveKeywords><mri:MD_Keywords>"
        + _text("mri:keyword", meta.geographic_identifier)
        + "</mri:MD_Keywords></mri:descriptiveKeywords>"
        if meta.geographic_identifier
        else ""
    )
    return (
        '<?xml version="1.0" encoding="UTF-8"?>\n'
        f"<mdb:MD_Metadata {ns}>"
        "<mdb:metadataIdentifier><mcc:MD_Identifier>" + _text("mcc:code", Path(dataset).stem)
        + _text("mcc:codeSpace", "S-100 dataset file name") + "</mcc:MD_Identifier></mdb:metadataIdentifier>"
        "<mdb:defaultLocale><lan:PT_Locale><lan:language><lan:LanguageCode codeList="
        '"http://www.loc.gov/standards/iso639-2/" codeListValue="eng">eng</lan:LanguageCode>'
        "</lan:language><lan:characterEncoding><lan:MD_CharacterSetCode codeList="
        '"http://standards.iso.org/iso/19115/resources/Codelists/cat/codelists.xml#MD_CharacterSetCode"'
        ' codeListValue="utf8">utf8</lan:MD_CharacterSetCode></lan:characterEncoding>'
        "</lan:PT_Locale></mdb:defaultLocale>"
        "<mdb:contact>" + _party(meta) + "</mdb:contact>"
        "<mdb:dateInfo><cit:CI_Date><cit:date><gco:DateTime>" + date + "</gco:DateTime></cit:date>"
        "<cit:dateType><cit:CI_DateTypeCode codeList="
        '"http://standards.iso.org/iso/19115/resources/Codelists/cat/codelists.xml#CI_DateTypeCode"'
        ' codeListValue="creation">creation</cit:CI_DateTypeCode></cit:dateType></cit:CI_Date></mdb:dateInfo>'
        "<mdb:metadataStandard><cit:CI_Citation>" + _text("cit:title", "ISO 19115-3")
        + "</cit:CI_Citation></mdb:metadataStandard>"
        "<mdb:referenceSystemInfo><mrs:MD_ReferenceSystem><mrs:referenceSystemIdentifier>"
        "<mcc:MD_Identifier>" + _text("mcc:code", str(epsg)) + _text("mcc:codeSpace", "EPSG")
        + "</mcc:MD_Identifier></mrs:referenceSystemIdentifier></mrs:MD_ReferenceSystem></mdb:referenceSystemInfo>"
        "<mdb:referenceSystemInfo><mrs:MD_ReferenceSystem><mrs:referenceSystemIdentifier>"
        "<mcc:MD_Identifier>" + _text("mcc:code", str(vertical_datum_code))
        + _text("mcc:codeSpace", "S-100 vertical datum") + _text("mcc:description", vertical_datum)
        + "</mcc:MD_Identifier></mrs:referenceSystemIdentifier></mrs:MD_ReferenceSystem></mdb:referenceSystemInfo>"
        "<mdb:identificationInfo><mri:MD_DataIdentification><mri:citation><cit:CI_Citation>"
        + _text("cit:title", title)
        + "<cit:date><cit:CI_Date><cit:date><gco:DateTime>" + date + "</gco:DateTime></cit:date>"
        "<cit:dateType><cit:CI_DateTypeCode codeList="
        '"http://standards.iso.org/iso/19115/resources/Codelists/cat/codelists.xml#CI_DateTypeCode"'
        ' codeListValue="creation">creation</cit:CI_DateTypeCode></cit:dateType></cit:CI_Date></cit:date>'
        + ids + "<cit:citedResponsibleParty>" + _party(meta) + "</cit:citedResponsibleParty>"
        "</cit:CI_Citation></mri:citation>"
        + _text("mri:abstract", abstract) + place + extent
        + "<mri:resourceConstraints><mco:MD_LegalConstraints>" + _text("mco:otherConstraints", licence)
        + "</mco:MD_LegalConstraints></mri:resourceConstraints>"
        "</mri:MD_DataIdentification></mdb:identificationInfo>"
        "<mdb:resourceLineage><mrl:LI_Lineage>" + _text("mrl:statement", lineage)
        + "<mrl:processStep><mrl:LI_ProcessStep>" + _text("mrl:description", f"gridded by {generator}")
        + "</mrl:LI_ProcessStep></mrl:processStep></mrl:LI_Lineage></mdb:resourceLineage>"
        "</mdb:MD_Metadata>\n"
    )  # fmt: skip
