"""Products built from a SurfaceTin: rasters, contours, depth areas and the quality report.

Each product lives in its own module and imports its heavy dependencies lazily.
"""
