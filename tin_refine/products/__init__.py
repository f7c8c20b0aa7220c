"""Products built from a :class:`~tin_refine.survey.SurfaceTin` (contours, depth areas, ...)."""
