"""File readers and writers. Imports pyogrio / shapely / pyproj, so the core package
(``tin_refine/__init__.py``) never imports this module: the QGIS plugin must be able to use
the core inside QGIS's own Python without those wheels."""
