"""Draws docs/cove_point_tin.png: the sample TIN over its depths, constraints in black,
Steiner points in red. `python scripts/plot_sample.py` (needs matplotlib)."""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np

import tin_refine

ROOT = Path(__file__).resolve().parents[1]


def main() -> None:
    data = np.load(ROOT / "sample_surveys/noaa_us4md81m/cove_point.npz")
    tin = tin_refine.conforming_delaunay(data["points"], data["segments"])
    # Depth of each vertex: input points carry their own; added points take the mean of
    # their segment's two ends (linear Z along constraints is the pipeline's job).
    seg = data["segments"][tin.added_vertex_segment]
    z = np.concatenate([data["z"], data["z"][seg].mean(axis=1)])
    v = tin.vertices / 1000.0
    fig, ax = plt.subplots(figsize=(8, 7.5), dpi=90)
    shade = ax.tripcolor(v[:, 0], v[:, 1], tin.triangles, z, shading="gouraud", cmap="viridis_r")
    ax.triplot(v[:, 0], v[:, 1], tin.triangles, color="white", lw=0.15, alpha=0.6)
    e = tin.constraint_edges
    ax.plot(v[e.T, 0], v[e.T, 1], color="black", lw=0.5)
    steiner = v[tin.n_input + tin.n_crossing_vertices :]
    ax.plot(steiner[:, 0], steiner[:, 1], "o", color="red", ms=2.5, label="Steiner points (ETCM)")
    ax.set_aspect("equal")
    ax.set_xlabel("easting, km (UTM 18N)")
    ax.set_ylabel("northing, km")
    ax.set_title(
        f"NOAA ENC US4MD81M near Cove Point (not for navigation)\n"
        f"{tin.n_triangles} triangles, {tin.n_steiner} Steiner points; land not yet removed"
    )
    fig.colorbar(shade, ax=ax, label="depth below MLLW, m (positive down)")
    ax.legend(loc="lower left")
    out = ROOT / "docs/cove_point_tin.png"
    fig.savefig(out, bbox_inches="tight")
    print(f"wrote {out}")


if __name__ == "__main__":
    main()
