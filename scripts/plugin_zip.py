#!/usr/bin/env python3
"""Build ``dist/tin_refine_qgis.zip``, the archive QGIS's "Install from ZIP" accepts.

The zip holds one folder, ``tin_refine_qgis/``, at its root (the plugin: metadata.txt,
``__init__.py`` with ``classFactory``, the provider and algorithms, icon) plus the plugin's
README.md and the project's licence files inside that folder. Caches are left out. The
archive is deterministic: sorted entries, fixed timestamps and permissions, so the same
tree gives the same bytes.

    python3 scripts/plugin_zip.py [--output dist/tin_refine_qgis.zip]

Standard library only. The plugin's version (metadata.txt) must equal the core's
(pyproject.toml): the plugin says which core wheel to install by that version.
"""

from __future__ import annotations

import argparse
import configparser
import re
import sys
import zipfile
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
PLUGIN = ROOT / "plugin" / "tin_refine_qgis"
FOLDER = "tin_refine_qgis"
EXTRAS = {  # files copied into the plugin folder of the zip: zip name -> source
    "README.md": ROOT / "plugin" / "README.md",
}
LICENCES = ("LICENSE", "LICENSE-MIT", "LICENSE-APACHE", "COPYING")
SKIP_DIRS = {"__pycache__", ".pytest_cache", ".mypy_cache", ".ruff_cache"}
SKIP_SUFFIXES = {".pyc", ".pyo", ".orig", ".rej", ".swp"}
TIMESTAMP = (2024, 1, 1, 0, 0, 0)
REQUIRED_METADATA = ("name", "qgisMinimumVersion", "description", "version", "author", "email")


def plugin_files() -> list[tuple[str, Path]]:
    """(name in the zip, source file) for every file of the plugin, sorted."""
    files = []
    for path in sorted(PLUGIN.rglob("*")):
        rel = path.relative_to(PLUGIN)
        if path.is_dir() or SKIP_DIRS.intersection(rel.parts) or path.suffix in SKIP_SUFFIXES:
            continue
        if path.name.startswith("."):
            continue
        files.append((f"{FOLDER}/{rel.as_posix()}", path))
    for name, source in EXTRAS.items():
        if source.is_file():
            files.append((f"{FOLDER}/{name}", source))
    for name in LICENCES:
        if (ROOT / name).is_file():
            files.append((f"{FOLDER}/{name}", ROOT / name))
    return sorted(files)


def check_metadata() -> str:
    """The plugin's version, after checking metadata.txt has what QGIS needs."""
    meta = configparser.ConfigParser()
    if not meta.read(PLUGIN / "metadata.txt", encoding="utf-8"):
        raise SystemExit(f"plugin_zip: {PLUGIN / 'metadata.txt'} is missing")
    general = meta["general"]
    missing = [key for key in REQUIRED_METADATA if not general.get(key)]
    if missing:
        raise SystemExit(f"plugin_zip: metadata.txt lacks {', '.join(missing)}")
    if general.get("hasProcessingProvider", "").lower() not in ("yes", "true"):
        raise SystemExit("plugin_zip: metadata.txt must say hasProcessingProvider=yes")
    version = general["version"]
    pyproject = (ROOT / "pyproject.toml").read_text(encoding="utf-8")
    core = re.search(r'^version\s*=\s*"([^"]+)"', pyproject, re.MULTILINE)
    if core and core.group(1) != version:
        raise SystemExit(
            f"plugin_zip: plugin version {version} (metadata.txt) differs from the core's "
            f"{core.group(1)} (pyproject.toml)"
        )
    return version


def build(output: Path) -> list[str]:
    """Write the zip (atomically: a temporary name beside it, then rename)."""
    check_metadata()
    files = plugin_files()
    names = [name for name, _ in files]
    for needed in ("metadata.txt", "__init__.py"):
        if f"{FOLDER}/{needed}" not in names:
            raise SystemExit(f"plugin_zip: the plugin has no {needed}")
    output.parent.mkdir(parents=True, exist_ok=True)
    tmp = output.with_name(f".{output.name}.tmp")
    with zipfile.ZipFile(tmp, "w", compression=zipfile.ZIP_DEFLATED) as archive:
        folders = sorted({name.rsplit("/", 1)[0] + "/" for name in names})
        for folder in folders:
            info = zipfile.ZipInfo(folder, TIMESTAMP)
            info.external_attr = (0o40755 << 16) | 0x10
            archive.writestr(info, b"")
        for name, source in files:
            info = zipfile.ZipInfo(name, TIMESTAMP)
            info.external_attr = 0o100644 << 16
            info.compress_type = zipfile.ZIP_DEFLATED
            archive.writestr(info, source.read_bytes())
    tmp.replace(output)
    return names


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("-o", "--output", type=Path, default=ROOT / "dist" / "tin_refine_qgis.zip")
    args = parser.parse_args(argv)
    names = build(args.output)
    print(f"{args.output}: {len(names)} files in {FOLDER}/", file=sys.stderr)
    return 0


if __name__ == "__main__":
    sys.exit(main())
