"""tin-refine for QGIS: a Processing provider that builds conforming Delaunay TINs of
underwater terrain with the tin_refine core (see README.md for installing the core)."""


def classFactory(iface):
    from .plugin import TinRefinePlugin

    return TinRefinePlugin(iface)
