"""Reproduce the experiment of Tian, Xu & Li (2009) with tin-refine and Triangle.

Run from the repository root::

    python benchmarks/paper_experiment.py            # full run (about 20 min)
    python benchmarks/paper_experiment.py --quick    # smoke run, N <= 10 000

For every data set the methods ``etcm``, ``sapidis`` and ``bisect`` of
``tin_refine.conforming_delaunay`` and Shewchuk's Triangle (``pcDQ``:
conforming Delaunay; ``pcQ``: the constrained Delaunay baseline) are run.  Each
method runs in a fresh worker subprocess (``--in-process`` turns that off), so a
crash or a hang of one method is recorded as such and the run goes on.

Results go to ``benchmarks/results/``: ``paper_experiment.md`` (tables),
``paper_experiment.json`` (all raw numbers) and PNG figures like the paper's
Figures 2-5.  See ``benchmarks/README.md`` for what each column means.
"""

from __future__ import annotations

import argparse
import dataclasses
import datetime as _dt
import gc
import importlib.metadata
import json
import math
import os
import platform
import resource
import subprocess
import sys
import time
import traceback
from pathlib import Path
from types import SimpleNamespace
from typing import Any, Callable

import datasets as ds_mod  # the script's folder is on sys.path when run as a script
import numpy as np
from numpy.typing import NDArray

HERE = Path(__file__).resolve().parent
WORK_DIR = HERE / "_work"
RESULTS_DIR = HERE / "results"

# bump when a generator in datasets.py changes, to invalidate the cache
GENERATOR_VERSION = 1

TIN_METHODS = ("etcm", "sapidis", "bisect")
TRI_CDT = "triangle-pcDQ"
TRI_BASE = "triangle-pcQ"
TRI_SWITCHES = {TRI_CDT: "pcDQ", TRI_BASE: "pcQ", "triangle-Q": "Q"}
CONFORMING = (*TIN_METHODS, TRI_CDT)
ALL_METHODS = (*CONFORMING, TRI_BASE)
BIG_N = 100_000  # best of --large-repeats (default 3) at and above, best of 3 below

Json = dict[str, Any]


# ---------------------------------------------------------------------------
# mesh measures (the same code for every method's output)
# ---------------------------------------------------------------------------


def triangle_measures(
    vertices: NDArray[np.float64], triangles: NDArray[np.int64]
) -> tuple[float, float]:
    """Mean inradius/circumradius (the paper's AAR, 0.5 = equilateral) and min angle.

    With side lengths a, b, c and area A: r = 2A / (a + b + c), R = abc / (4A),
    so r / R = 8 A^2 / ((a + b + c) a b c).  Degenerate triangles count as 0.
    """
    if triangles.shape[0] == 0:
        return float("nan"), float("nan")
    p = vertices[triangles[:, 0]]
    q = vertices[triangles[:, 1]]
    r = vertices[triangles[:, 2]]
    a = np.hypot(*(q - r).T)
    b = np.hypot(*(r - p).T)
    c = np.hypot(*(p - q).T)
    area = 0.5 * np.abs(
        (q[:, 0] - p[:, 0]) * (r[:, 1] - p[:, 1]) - (q[:, 1] - p[:, 1]) * (r[:, 0] - p[:, 0])
    )
    denom = (a + b + c) * a * b * c
    with np.errstate(divide="ignore", invalid="ignore"):
        ratio = np.where(denom > 0, 8.0 * area * area / denom, 0.0)
        # smallest angle is opposite the shortest side: sin = 2A / (longer two)
        sides = np.sort(np.stack([a, b, c], axis=1), axis=1)
        s_min = np.where(
            sides[:, 1] * sides[:, 2] > 0, 2.0 * area / (sides[:, 1] * sides[:, 2]), 0.0
        )
    min_angle = float(np.degrees(np.arcsin(np.clip(s_min, 0.0, 1.0))).min())
    return float(ratio.mean()), min_angle


def _bits_equal(x: np.ndarray, y: np.ndarray) -> bool:
    if x.shape != y.shape or x.dtype != y.dtype:
        return False
    return bool(np.ascontiguousarray(x).tobytes() == np.ascontiguousarray(y).tobytes())


def _canonical_triangles(t: NDArray[np.int64]) -> NDArray[np.int64]:
    s = np.sort(t, axis=1)
    return s[np.lexsort((s[:, 2], s[:, 1], s[:, 0]))]


def _json_safe(x: Any) -> Any:
    if isinstance(x, dict):
        return {str(k): _json_safe(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [_json_safe(v) for v in x]
    if isinstance(x, np.ndarray):
        return x.tolist() if x.size <= 64 else f"<array {x.shape} {x.dtype}>"
    if isinstance(x, np.generic):
        return x.item()
    if isinstance(x, float) and not math.isfinite(x):
        return None
    if isinstance(x, (str, int, float, bool)) or x is None:
        return x
    return repr(x)


# ---------------------------------------------------------------------------
# data set cache
# ---------------------------------------------------------------------------


def dataset_path(family: str, n: int) -> Path:
    return WORK_DIR / f"{family}-{n}-v{GENERATOR_VERSION}.npz"


def save_dataset(ds: ds_mod.Dataset, path: Path) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_suffix(".tmp.npz")
    np.savez(
        tmp,
        points=ds.points,
        segments=ds.segments,
        name=np.array(ds.name),
        family=np.array(ds.family),
        meta=np.array(json.dumps(_json_safe(ds.meta))),
    )
    tmp.replace(path)


def load_dataset(path: Path) -> ds_mod.Dataset:
    with np.load(path) as z:
        return ds_mod.Dataset(
            name=str(z["name"]),
            family=str(z["family"]),
            points=np.ascontiguousarray(z["points"], dtype=np.float64),
            segments=np.ascontiguousarray(z["segments"], dtype=np.int64),
            meta=json.loads(str(z["meta"])),
        )


def _info_path(path: Path) -> Path:
    return path.with_suffix(".json")


def generate_job(spec: Json) -> Json:
    """Generate one data set and cache it (run in a worker: keeps the driver small)."""
    family, n, path = spec["family"], int(spec["n"]), Path(spec["dataset"])
    t0 = time.perf_counter()
    ds = ds_mod.paper_uniform(n) if family == "uniform" else ds_mod.clustered(n)
    gen_seconds = time.perf_counter() - t0
    save_dataset(ds, path)
    info = {
        "name": ds.name,
        "family": ds.family,
        "n_points": ds.n_points,
        "n_segments": ds.n_segments,
        "meta": _json_safe(ds.meta),
        "generation_seconds": gen_seconds,
    }
    _info_path(path).write_text(json.dumps(info))
    return {"status": "ok", **info}


def get_dataset(runner: Runner, family: str, n: int) -> tuple[Path, Json]:
    """Path of a cached data set (generated on first use) and its summary.

    The driver never holds the big arrays: a child process inherits its parent's peak
    RSS in ``ru_maxrss``, which would spoil the memory measurements.
    """
    path = dataset_path(family, n)
    info_path = _info_path(path)
    if path.exists() and info_path.exists():
        info = json.loads(info_path.read_text())
        info["generation_seconds"] = None  # cached
        return path, info
    res = runner.run({"kind": "generate", "family": family, "n": n, "dataset": str(path)})
    if res.get("status") != "ok":
        raise RuntimeError(f"generating {family}-{n} failed: {res}")
    runner.log(
        f"  generated {res['name']}: {res['n_points']} points, {res['n_segments']} segments "
        f"in {res['generation_seconds']:.1f} s"
    )
    return path, json.loads(info_path.read_text())


# ---------------------------------------------------------------------------
# worker side: one method on one data set
# ---------------------------------------------------------------------------


def _import_tin_refine() -> Any:
    import tin_refine

    return tin_refine


def _tin_refine_version() -> str:
    try:
        tr = _import_tin_refine()
    except Exception as exc:  # noqa: BLE001
        return f"not importable ({type(exc).__name__})"
    ver = getattr(tr, "__version__", None)
    if ver is None:
        try:
            ver = importlib.metadata.version("tin-refine")
        except importlib.metadata.PackageNotFoundError:
            ver = "unknown"
    where = str(Path(getattr(tr, "__file__", "") or "?").parent)
    return f"{ver} ({where})"


def triangle_constraint_edges(out: dict[str, Any]) -> tuple[NDArray[np.int64], NDArray[np.int64]]:
    """Triangle's subsegments lying on input segments, as ``[lower, higher]`` rows, sorted.

    Input segment ``i`` is passed to Triangle with marker ``i + 2``; hull edges that
    ``c`` adds carry marker 0 or 1 and are dropped.  Returns (edges, segment of each).
    """
    seg = np.asarray(out.get("segments", np.zeros((0, 2))), dtype=np.int64).reshape(-1, 2)
    mk = np.asarray(out.get("segment_markers", np.zeros(seg.shape[0])), dtype=np.int64).ravel()
    keep = mk >= 2
    seg, mk = np.sort(seg[keep], axis=1), mk[keep] - 2
    order = np.lexsort((seg[:, 1], seg[:, 0]))
    return np.ascontiguousarray(seg[order]), np.ascontiguousarray(mk[order])


def _make_tin(
    tr: Any,
    vertices: NDArray[np.float64],
    triangles: NDArray[np.int64],
    constraint_edges: NDArray[np.int64],
    constraint_edge_segment: NDArray[np.int64],
    n: int,
) -> Any:
    """A ``tin_refine.Tin`` (or a look-alike) holding a mesh made by another program."""
    values: dict[str, Any] = {
        "vertices": np.ascontiguousarray(vertices, dtype=np.float64),
        "triangles": np.ascontiguousarray(triangles, dtype=np.int64),
        "constraint_edges": constraint_edges,
        "constraint_edge_segment": constraint_edge_segment,
        "added_vertex_segment": np.full(vertices.shape[0] - n, -1, dtype=np.int64),
        "duplicate_of": np.arange(n, dtype=np.int64),
        "n_input": n,
        "n_crossing_vertices": 0,
        "n_steiner": vertices.shape[0] - n,
        "method": "triangle",
        "stats": {},
    }
    cls = getattr(tr, "Tin", None)
    if cls is not None and dataclasses.is_dataclass(cls):
        names = {f.name for f in dataclasses.fields(cls)}
        try:
            return cls(**{k: v for k, v in values.items() if k in names})
        except TypeError:
            pass
    return SimpleNamespace(**values, n_vertices=vertices.shape[0], n_triangles=triangles.shape[0])


def _validate_foreign(
    tr: Any,
    vertices: NDArray[np.float64],
    triangles: NDArray[np.int64],
    out: dict[str, Any],
    points: NDArray[np.float64],
    segments: NDArray[np.int64],
) -> tuple[bool | None, str]:
    """Run tin_refine's validator on a mesh that Triangle made."""
    n = points.shape[0]
    edges, edge_seg = triangle_constraint_edges(out)
    try:
        tin = _make_tin(tr, vertices, triangles, edges, edge_seg, n)
        rep = tr.validate(tin, points, segments)
        return bool(rep.is_valid), _report_summary(rep)
    except Exception as exc:  # noqa: BLE001
        return None, f"n/a ({type(exc).__name__}: {exc})"[:300]


def _report_summary(rep: Any) -> str:
    """Non-zero counters of a validation report, as a short string."""
    items: dict[str, Any]
    if isinstance(rep, dict):
        items = rep
    else:
        items = {k: getattr(rep, k) for k in dir(rep) if not k.startswith("_")}
    parts = []
    for k, v in items.items():
        if k in ("is_valid", "n_vertices", "n_triangles", "n_edges") or callable(v):
            continue
        if isinstance(v, bool):
            if k.endswith("_ok") and not v:
                parts.append(f"{k}=False")
        elif isinstance(v, (int, np.integer)) and v:
            parts.append(f"{k}={int(v)}")
        elif isinstance(v, (list, tuple)) and v:
            parts.append(f"{k}: {'; '.join(map(str, v[:3]))}")
    return ", ".join(parts)


def _hull_steiner_count(triangles: NDArray[np.int64], n_input: int) -> int:
    """Added vertices on the mesh boundary (Triangle splits encroached hull edges too)."""
    e = np.concatenate([triangles[:, [0, 1]], triangles[:, [1, 2]], triangles[:, [2, 0]]])
    m = int(triangles.max()) + 1 if triangles.size else 1
    key = np.sort(np.minimum(e[:, 0], e[:, 1]) * m + np.maximum(e[:, 0], e[:, 1]))
    if key.size == 0:
        return 0
    starts = np.r_[True, key[1:] != key[:-1]]
    counts = np.diff(np.r_[np.flatnonzero(starts), key.size])
    boundary = key[starts][counts == 1]
    verts = np.unique(np.concatenate([boundary // m, boundary % m]))
    return int((verts >= n_input).sum())


def _run_triangle(points: np.ndarray, segments: np.ndarray, switches: str) -> dict[str, Any]:
    import triangle

    data: dict[str, np.ndarray] = {"vertices": points}
    if "p" in switches:
        data["segments"] = segments
        # markers (segment index + 2) tell input subsegments from hull edges afterwards;
        # they do not change the triangulation
        data["segment_markers"] = np.arange(2, segments.shape[0] + 2, dtype=np.int32)[:, None]
    return triangle.triangulate(data, switches)


def run_method_job(spec: Json) -> Json:
    """Time one method on one data set and measure its output."""
    ds = load_dataset(Path(spec["dataset"]))
    method: str = spec["method"]
    reps = int(spec["reps"])
    points, segments = ds.points, ds.segments
    n = ds.n_points
    res: Json = {"method": method, "status": "ok", "times": []}
    try:
        if method in TRI_SWITCHES:
            sw = TRI_SWITCHES[method]
            out: dict[str, Any] = {}
            for _ in range(reps):
                gc.collect()
                t0 = time.perf_counter()
                out = _run_triangle(points, segments, sw)
                res["times"].append(time.perf_counter() - t0)
            verts = np.asarray(out["vertices"], dtype=np.float64)
            tris = np.asarray(out["triangles"], dtype=np.int64)
            res["n_vertices"] = int(verts.shape[0])
            res["added"] = int(verts.shape[0] - n)
            res["n_triangles"] = int(tris.shape[0])
            res["inputs_preserved"] = _bits_equal(verts[:n], points)
            res["aar"], res["min_angle_deg"] = triangle_measures(verts, tris)
            res["stable"] = None
            if spec.get("swap", True) and "p" in sw:
                out2 = _run_triangle(points, np.ascontiguousarray(segments[:, ::-1]), sw)
                same = _bits_equal(np.asarray(out2["vertices"], dtype=np.float64), verts)
                same = same and _bits_equal(np.asarray(out2["triangles"], dtype=np.int64), tris)
                res["stable"] = "yes" if same else "no"
                del out2
            if "D" in sw:
                res["hull_added"] = _hull_steiner_count(tris, n)
            if spec.get("validate", True) and "D" in sw:
                try:
                    tr = _import_tin_refine()
                    res["valid"], res["validation"] = _validate_foreign(
                        tr, verts, tris, out, points, segments
                    )
                except Exception as exc:  # noqa: BLE001
                    res["valid"], res["validation"] = None, f"n/a ({type(exc).__name__})"
            else:
                # pcQ is constrained, not conforming Delaunay: the validator does not apply
                res["valid"], res["validation"] = None, "n/a (not a conforming method)"
        else:
            tr = _import_tin_refine()
            kwargs: dict[str, Any] = {"method": method}
            if spec.get("max_steiner") is not None:
                kwargs["max_steiner"] = int(spec["max_steiner"])
            tin = None
            budget_error = getattr(tr, "SteinerBudgetError", None)
            for _ in range(reps):
                gc.collect()
                t0 = time.perf_counter()
                try:
                    tin = tr.conforming_delaunay(points, segments, **kwargs)
                except Exception as exc:
                    elapsed = time.perf_counter() - t0
                    if budget_error is not None and isinstance(exc, budget_error):
                        res.update(status="budget exceeded", error=str(exc)[:500])
                        res["times"].append(elapsed)
                        return res
                    raise
                res["times"].append(time.perf_counter() - t0)
            assert tin is not None
            verts = np.asarray(tin.vertices)
            tris = np.asarray(tin.triangles)
            res["n_vertices"] = int(verts.shape[0])
            res["added"] = int(verts.shape[0] - n)
            res["n_steiner"] = int(tin.n_steiner)
            res["n_triangles"] = int(tris.shape[0])
            res["inputs_preserved"] = _bits_equal(verts[:n], points)
            res["aar"], res["min_angle_deg"] = triangle_measures(verts, tris)
            res["stats"] = _json_safe(dict(getattr(tin, "stats", {}) or {}))
            try:
                q = tr.quality(tin)
                res["aar_tin_refine"] = float(q["aar_mean"])
                res["min_angle_tin_refine"] = float(q.get("min_angle_deg", float("nan")))
            except Exception as exc:  # noqa: BLE001
                res["aar_tin_refine"] = None
                res["quality_error"] = f"{type(exc).__name__}: {exc}"[:300]
            if spec.get("validate", True):
                try:
                    rep = tr.validate(tin, points, segments)
                    res["valid"] = bool(rep.is_valid)
                    res["validation"] = _report_summary(rep)
                except Exception as exc:  # noqa: BLE001
                    res["valid"] = False
                    res["validation"] = f"validator raised {type(exc).__name__}: {exc}"[:500]
            if spec.get("swap", True):
                del tin
                gc.collect()
                try:
                    tin2 = tr.conforming_delaunay(
                        points, np.ascontiguousarray(segments[:, ::-1]), **kwargs
                    )
                    same = _bits_equal(np.asarray(tin2.vertices), verts) and _bits_equal(
                        np.asarray(tin2.triangles), tris
                    )
                    res["stable"] = "yes" if same else "no"
                    if not same:
                        res["swap_vertices"] = int(np.asarray(tin2.vertices).shape[0])
                except Exception as exc:  # noqa: BLE001
                    res["stable"] = f"no ({type(exc).__name__} after swap)"
    except BaseException as exc:  # pyo3's PanicException is a BaseException
        if isinstance(exc, KeyboardInterrupt):
            raise
        res["status"] = "error"
        res["error"] = f"{type(exc).__name__}: {exc}"[:500]
        res["traceback"] = traceback.format_exc()[-2000:]
    return res


def run_delaunay_job(spec: Json) -> Json:
    """Unconstrained Delaunay: tin_refine.delaunay vs Triangle ``Q``."""
    ds = load_dataset(Path(spec["dataset"]))
    reps = int(spec["reps"])
    res: Json = {"status": "ok", "triangle_times": [], "tin_refine_times": []}
    out: dict[str, Any] = {}
    for _ in range(reps):
        gc.collect()
        t0 = time.perf_counter()
        out = _run_triangle(ds.points, ds.segments, "Q")
        res["triangle_times"].append(time.perf_counter() - t0)
    t_tri = _canonical_triangles(np.asarray(out["triangles"], dtype=np.int64))
    res["triangle_n_triangles"] = int(t_tri.shape[0])
    del out
    try:
        tr = _import_tin_refine()
        tin = None
        for _ in range(reps):
            gc.collect()
            t0 = time.perf_counter()
            tin = tr.delaunay(ds.points)
            res["tin_refine_times"].append(time.perf_counter() - t0)
        assert tin is not None
        t_tr = np.asarray(tin.triangles, dtype=np.int64)
        res["tin_refine_n_triangles"] = int(t_tr.shape[0])
        res["same_triangles"] = bool(np.array_equal(_canonical_triangles(t_tr), t_tri))
        res["tin_refine_aar"], _ = triangle_measures(np.asarray(tin.vertices), t_tr)
    except BaseException as exc:
        if isinstance(exc, KeyboardInterrupt):
            raise
        res["status"] = "error"
        res["error"] = f"{type(exc).__name__}: {exc}"[:500]
    return res


def _rss_bytes() -> int:
    try:
        import psutil

        return int(psutil.Process().memory_info().rss)
    except ImportError:
        with open("/proc/self/statm") as f:
            return int(f.read().split()[1]) * os.sysconf("SC_PAGE_SIZE")


def _vm_hwm_bytes() -> int | None:
    try:
        for line in Path("/proc/self/status").read_text().splitlines():
            if line.startswith("VmHWM:"):
                return int(line.split()[1]) * 1024
    except OSError:
        pass
    return None


def _reset_vm_hwm() -> bool:
    """Reset the kernel's peak-RSS mark (Linux >= 4.0); ru_maxrss is not reset."""
    try:
        Path("/proc/self/clear_refs").write_text("5")
        return True
    except OSError:
        return False


def run_memory_job(spec: Json) -> Json:
    """Peak RSS of one call, in a process that does nothing else."""
    ds = load_dataset(Path(spec["dataset"]))
    method: str = spec["method"]
    points, segments = ds.points, ds.segments
    res: Json = {"method": method, "status": "ok"}
    try:
        if method in TRI_SWITCHES:
            import triangle  # noqa: F401  (import before measuring)

            switches = TRI_SWITCHES[method]

            def call() -> Any:
                return _run_triangle(points, segments, switches)

        elif method == "tin_refine-delaunay":
            tr = _import_tin_refine()

            def call() -> Any:
                return tr.delaunay(points)

        else:
            tr = _import_tin_refine()
            kwargs: dict[str, Any] = {"method": method}
            if spec.get("max_steiner") is not None:
                kwargs["max_steiner"] = int(spec["max_steiner"])

            def call() -> Any:
                return tr.conforming_delaunay(points, segments, **kwargs)

        gc.collect()
        hwm_reset = _reset_vm_hwm()
        rss0 = _rss_bytes()
        peak0 = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss * 1024
        t0 = time.perf_counter()
        out = call()
        res["seconds"] = time.perf_counter() - t0
        peak1 = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss * 1024
        hwm1 = _vm_hwm_bytes() if hwm_reset else None
        verts = out["vertices"] if isinstance(out, dict) else out.vertices
        k = int(np.asarray(verts).shape[0])
        res.update(
            rss_before=rss0,
            peak_before=peak0,
            peak_after=peak1,
            peak_increase=peak1 - rss0,
            n_vertices=k,
            bytes_per_vertex=(peak1 - rss0) / k if k else None,
            peak_raised=peak1 > peak0,
            vm_hwm_after=hwm1,
            vm_hwm_increase=None if hwm1 is None else hwm1 - rss0,
        )
    except BaseException as exc:
        if isinstance(exc, KeyboardInterrupt):
            raise
        budget_error = getattr(sys.modules.get("tin_refine"), "SteinerBudgetError", None)
        if budget_error is not None and isinstance(exc, budget_error):
            res["status"] = "budget exceeded"
        else:
            res["status"] = "error"
        res["error"] = f"{type(exc).__name__}: {exc}"[:500]
    return res


JOBS: dict[str, Callable[[Json], Json]] = {
    "generate": generate_job,
    "method": run_method_job,
    "delaunay": run_delaunay_job,
    "memory": run_memory_job,
}

RESULT_MARK = "@@RESULT@@"


def worker_main(spec_json: str) -> None:
    spec = json.loads(spec_json)
    res = JOBS[spec["kind"]](spec)
    sys.stdout.write(RESULT_MARK + json.dumps(_json_safe(res)) + "\n")
    sys.stdout.flush()


# ---------------------------------------------------------------------------
# driver side
# ---------------------------------------------------------------------------


class Runner:
    def __init__(self, in_process: bool, timeout: float, log: Callable[[str], None]) -> None:
        self.in_process = in_process
        self.timeout = timeout
        self.log = log

    def run(self, spec: Json) -> Json:
        t0 = time.perf_counter()
        if self.in_process:
            res = JOBS[spec["kind"]](spec)
            res = json.loads(json.dumps(_json_safe(res)))
        else:
            res = self._run_subprocess(spec)
        res["wall_seconds"] = time.perf_counter() - t0
        return res

    def _run_subprocess(self, spec: Json) -> Json:
        cmd = [sys.executable, str(Path(__file__).resolve()), "--worker", json.dumps(spec)]
        try:
            proc = subprocess.run(
                cmd, capture_output=True, text=True, timeout=self.timeout, check=False
            )
        except subprocess.TimeoutExpired:
            return {"status": f"timeout (> {self.timeout:.0f} s)", "times": []}
        for line in reversed(proc.stdout.splitlines()):
            if line.startswith(RESULT_MARK):
                return json.loads(line[len(RESULT_MARK) :])
        rc = proc.returncode
        why = f"signal {-rc}" if rc < 0 else f"exit code {rc}"
        return {
            "status": f"crashed ({why})",
            "times": [],
            "error": (proc.stderr or "")[-1500:],
        }


def _best(res: Json) -> float | None:
    times = res.get("times") or []
    return min(times) if times else None


def run_dataset(
    runner: Runner,
    path: Path,
    info: Json,
    args: argparse.Namespace,
    with_delaunay: bool = True,
) -> Json:
    n = info["n_points"]
    reps = args.large_repeats if n >= BIG_N else 3
    entry: Json = {**info, "reps": reps, "methods": {}}
    for method in (TRI_BASE, TRI_CDT, *TIN_METHODS):
        if (
            method == "sapidis"
            and args.skip_sapidis_above is not None
            and (n > args.skip_sapidis_above)
        ):
            entry["methods"][method] = {"status": "skipped", "times": []}
            continue
        spec = {
            "kind": "method",
            "dataset": str(path),
            "method": method,
            "reps": reps,
            "swap": True,
            "validate": True,
            "max_steiner": args.sapidis_budget if method == "sapidis" else None,
        }
        res = runner.run(spec)
        entry["methods"][method] = res
        runner.log(f"    {method:<14} {_fmt_status(res)}")
    base = entry["methods"][TRI_BASE]
    for method in CONFORMING:
        res = entry["methods"][method]
        if res.get("status") == "ok" and base.get("status") == "ok":
            added = res.get("added") or 0
            res["aar_gain_per_point"] = (res["aar"] - base["aar"]) / added if added > 0 else None
    if with_delaunay:
        res = runner.run({"kind": "delaunay", "dataset": str(path), "reps": reps})
        entry["delaunay"] = res
        tt = min(res["triangle_times"]) if res.get("triangle_times") else None
        tr_t = min(res["tin_refine_times"]) if res.get("tin_refine_times") else None
        runner.log(
            f"    delaunay       triangle-Q {_fs(tt)} s, tin_refine {_fs(tr_t)} s, "
            f"same={res.get('same_triangles')} {res.get('error', '')}"
        )
    return entry


def _fs(x: float | None, digits: int = 3) -> str:
    return "—" if x is None else f"{x:.{digits}f}"


def _fmt_status(res: Json) -> str:
    st = res.get("status", "?")
    if st != "ok":
        err = res.get("error", "")
        return f"{st} {err.splitlines()[-1] if err else ''}"[:200]
    return (
        f"{_fs(_best(res))} s, added {res.get('added')}, AAR {_fs(res.get('aar'), 4)}, "
        f"valid {res.get('valid')}, stable {res.get('stable')}"
    )


def run_hard_cases(runner: Runner, args: argparse.Namespace) -> list[Json]:
    out = []
    for ds in ds_mod.hard_cases():
        path = WORK_DIR / f"hard-{ds.name}-v{GENERATOR_VERSION}.npz"
        save_dataset(ds, path)
        runner.log(f"  {ds.name}: {ds.n_points} points, {ds.n_segments} segments")
        entry: Json = {
            "name": ds.name,
            "family": ds.family,
            "n_points": ds.n_points,
            "n_segments": ds.n_segments,
            "meta": ds.meta,
            "methods": {},
        }
        for method in ("etcm", "bisect", "sapidis", TRI_CDT):
            spec = {
                "kind": "method",
                "dataset": str(path),
                "method": method,
                "reps": 3,
                "swap": True,
                "validate": True,
                "max_steiner": args.sapidis_budget if method == "sapidis" else None,
            }
            res = runner.run(spec)
            entry["methods"][method] = res
            runner.log(f"    {method:<14} {_fmt_status(res)}")
        out.append(entry)
    return out


def run_memory(runner: Runner, path: Path, n: int, args: argparse.Namespace) -> Json:
    out: Json = {"n_points": n, "methods": {}}
    methods = [*TIN_METHODS, TRI_CDT, TRI_BASE, "tin_refine-delaunay", "triangle-Q"]
    for method in methods:
        if (
            method == "sapidis"
            and args.skip_sapidis_above is not None
            and (n > args.skip_sapidis_above)
        ):
            out["methods"][method] = {"status": "skipped"}
            continue
        spec = {
            "kind": "memory",
            "dataset": str(path),
            "method": method,
            "max_steiner": args.sapidis_budget if method == "sapidis" else None,
        }
        res = runner.run(spec)
        out["methods"][method] = res
        k = res.get("n_vertices") or 0
        ru = f"{res['peak_increase'] / k:.0f}" if k and res.get("peak_raised") else "—"
        hwm = res.get("vm_hwm_increase")
        hw = f"{hwm / k:.0f}" if k and hwm is not None else "—"
        runner.log(f"    {method:<20} {res.get('status')} B/vertex: ru_maxrss {ru}, VmHWM {hw}")
    return out


# ---------------------------------------------------------------------------
# machine info, ratios
# ---------------------------------------------------------------------------


def machine_info() -> Json:
    cpu = "unknown"
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.lower().startswith("model name"):
                cpu = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    ram = None
    try:
        for line in Path("/proc/meminfo").read_text().splitlines():
            if line.startswith("MemTotal:"):
                ram = int(line.split()[1]) * 1024
    except OSError:
        pass
    os_name = platform.platform()
    try:
        for line in Path("/etc/os-release").read_text().splitlines():
            if line.startswith("PRETTY_NAME="):
                os_name = f"{line.split('=', 1)[1].strip(chr(34))} ({platform.release()})"
    except OSError:
        pass

    def ver(pkg: str) -> str:
        try:
            return importlib.metadata.version(pkg)
        except importlib.metadata.PackageNotFoundError:
            return "not installed"

    git = None
    try:
        head = subprocess.run(
            ["git", "-C", str(HERE.parent), "rev-parse", "--short", "HEAD"],
            capture_output=True,
            text=True,
            check=False,
            timeout=10,
        ).stdout.strip()
        dirty = subprocess.run(
            ["git", "-C", str(HERE.parent), "status", "--porcelain", "--untracked-files=no"],
            capture_output=True,
            text=True,
            check=False,
            timeout=10,
        ).stdout.strip()
        git = f"{head}{' (modified)' if dirty else ''}" if head else None
    except (OSError, subprocess.SubprocessError):
        pass
    return {
        "cpu": cpu,
        "cores": os.cpu_count(),
        "ram_bytes": ram,
        "os": os_name,
        "python": platform.python_version(),
        "numpy": np.__version__,
        "scipy": ver("scipy"),
        "triangle": ver("triangle"),
        "tin_refine": _tin_refine_version(),
        "git": git,
        "load_average_at_start": list(os.getloadavg()),
        "date": _dt.datetime.now().astimezone().isoformat(timespec="seconds"),
    }


def _series(entries: list[Json], method: str, key: str) -> tuple[list[int], list[float]]:
    xs: list[int] = []
    ys: list[float] = []
    for e in entries:
        res = e["methods"].get(method, {})
        if res.get("status") != "ok":
            continue
        y = _best(res) if key == "seconds" else res.get(key)
        if y is None or not math.isfinite(float(y)):
            continue
        xs.append(e["n_points"])
        ys.append(float(y))
    return xs, ys


def growth_fit_sizes(entries: list[Json]) -> list[int]:
    """The sizes of the last decade of N, over which time growth is fitted."""
    if not entries:
        return []
    n_max = entries[-1]["n_points"]
    return [e["n_points"] for e in entries if e["n_points"] >= n_max / 10 / 1.2]


def run_growth_passes(runner: Runner, entries: list[Json], passes: int) -> Json:
    """Times etcm and Triangle pcDQ at the growth-fit sizes in `passes` interleaved
    passes (each pass visits every size once, in a fresh worker, best of 3)."""
    sizes = growth_fit_sizes(entries)
    out: Json = {"sizes": sizes, "passes": passes, "times": {"etcm": {}, TRI_CDT: {}}}
    for k in range(passes):
        for n in sizes:
            path, _ = get_dataset(runner, "uniform", n)
            for method in ("etcm", TRI_CDT):
                spec = {"kind": "method", "dataset": str(path), "method": method,
                        "reps": 3, "swap": False, "validate": False}  # fmt: skip
                best = _best(runner.run(spec))
                out["times"][method].setdefault(str(n), []).append(best)
                runner.log(f"    growth pass {k + 1}/{passes} N = {n:,} {method} {_fs(best)} s")
    return out


def _growth_per_decade(points: list[tuple[int, float]]) -> tuple[float, float] | None:
    """(10^slope, slope) of a log-log least-squares fit of time against N."""
    pts = [(x, y) for x, y in points if y is not None and y > 0]
    if len(pts) < 2 or max(p[0] for p in pts) <= min(p[0] for p in pts):
        return None
    slope = float(np.polyfit(np.log10([p[0] for p in pts]), np.log10([p[1] for p in pts]), 1)[0])
    return 10.0**slope, slope


def compute_ratios(entries: list[Json], growth: Json | None = None) -> Json:
    if not entries:
        return {}
    last = entries[-1]
    m = last["methods"]

    def val(method: str, key: str) -> float | None:
        res = m.get(method, {})
        if res.get("status") != "ok":
            return None
        v = _best(res) if key == "seconds" else res.get(key)
        return None if v is None else float(v)

    def ratio(a: float | None, b: float | None) -> float | None:
        return a / b if a is not None and b not in (None, 0) else None

    out: Json = {"n_points": last["n_points"]}
    out["etcm_time_over_triangle_time"] = ratio(val("etcm", "seconds"), val(TRI_CDT, "seconds"))
    out["etcm_added_over_triangle_added"] = ratio(val("etcm", "added"), val(TRI_CDT, "added"))
    out["etcm_added_over_bisect_added"] = ratio(val("etcm", "added"), val("bisect", "added"))
    out["etcm_added_over_sapidis_added"] = ratio(val("etcm", "added"), val("sapidis", "added"))
    # time growth over the last decade of N, from a log-log least-squares fit: of each
    # size's minimum over the interleaved passes when they ran, else of the main times
    sizes = growth_fit_sizes(entries)

    def series(method: str) -> list[tuple[int, float]]:
        if growth:
            times = growth["times"][method]
            best = {n: [t for t in times.get(str(n), []) if t is not None] for n in sizes}
            return [(n, min(best[n])) for n in sizes if best[n]]
        xs, ys = _series(entries, method, "seconds")
        return [(x, y) for x, y in zip(xs, ys) if x in sizes]

    out["growth_source"] = (
        f"minimum over {growth['passes']} interleaved passes" if growth else "main table"
    )
    fit = _growth_per_decade(series("etcm"))
    if fit is not None:
        out["etcm_time_growth_per_decade"], out["etcm_time_exponent"] = fit
        out["etcm_time_growth_fit_sizes"] = sizes
        out["etcm_growth_series"] = series("etcm")
    fit = _growth_per_decade(series(TRI_CDT))
    if fit is not None:
        out["triangle_time_growth_per_decade"] = fit[0]
    return out


# ---------------------------------------------------------------------------
# report: markdown and plots
# ---------------------------------------------------------------------------


def _cell_status(res: Json) -> str | None:
    st = res.get("status", "?")
    return None if st == "ok" else st


def _fmt_bool(v: Any) -> str:
    if v is True:
        return "yes"
    if v is False:
        return "**no**"
    return "n/a" if v is None else str(v)


def _fmt_valid(res: Json) -> str:
    """The validity cell: yes / no plus the failed counters / n/a."""
    v = res.get("valid")
    if v is False:
        detail = str(res.get("validation") or "").split(", problems:")[0]
        return f"**no** ({detail})" if detail else "**no**"
    return _fmt_bool(v)


def _fmt_g(v: Any, spec: str) -> str:
    if v is None:
        return "—"
    return format(float(v), spec)


def method_table(entries: list[Json]) -> list[str]:
    lines = [
        (
            "| N | segments | method | added | seconds | AAR | AAR gain / point "
            "| min angle (°) | stable | valid |"
        ),
        "|---:|---:|---|---:|---:|---:|---:|---:|---|---|",
    ]
    for e in entries:
        for method in ALL_METHODS:
            res = e["methods"].get(method)
            if res is None:
                continue
            head = f"| {e['n_points']:,} | {e['n_segments']:,} | {method} |"
            st = _cell_status(res)
            if st is not None:
                secs = _best(res)
                extra = f" after {secs:.2f} s" if secs is not None else ""
                lines.append(f"{head} {st}{extra} | | | | | | |")
                continue
            added = f"{res['added']:,}"
            if "n_steiner" in res and res["n_steiner"] != res["added"]:
                added += f" ({res['n_steiner']:,}†)"
            lines.append(
                f"{head} {added} | {_fs(_best(res))} | {_fmt_g(res.get('aar'), '.4f')} "
                f"| {_fmt_g(res.get('aar_gain_per_point'), '.3e')} "
                f"| {_fmt_g(res.get('min_angle_deg'), '.3g')} "
                f"| {res.get('stable') or 'n/a'} | {_fmt_valid(res)} |"
            )
    return lines


def delaunay_table(entries: list[Json]) -> list[str]:
    lines = [
        "| N | triangle `Q` s | tin_refine.delaunay s | ratio | triangles | same mesh |",
        "|---:|---:|---:|---:|---:|---|",
    ]
    for e in entries:
        d = e.get("delaunay")
        if not d:
            continue
        tt = min(d["triangle_times"]) if d.get("triangle_times") else None
        tr = min(d["tin_refine_times"]) if d.get("tin_refine_times") else None
        rat = tr / tt if tt and tr else None
        same = _fmt_bool(d.get("same_triangles")) if d.get("status") == "ok" else d.get("status")
        lines.append(
            f"| {e['n_points']:,} | {_fs(tt)} | {_fs(tr)} | {_fmt_g(rat, '.2f')} "
            f"| {d.get('triangle_n_triangles', 0):,} | {same} |"
        )
    return lines


def hard_table(entries: list[Json]) -> list[str]:
    lines = [
        "| case | points | segments | method | added | seconds | min angle (°) | stable | valid |",
        "|---|---:|---:|---|---:|---:|---:|---|---|",
    ]
    for e in entries:
        for method, res in e["methods"].items():
            head = f"| {e['name']} | {e['n_points']} | {e['n_segments']} | {method} |"
            st = _cell_status(res)
            if st is not None:
                lines.append(f"{head} {st} | {_fs(_best(res), 4)} | | | |")
                continue
            lines.append(
                f"{head} {res['added']:,} | {_fs(_best(res), 4)} "
                f"| {_fmt_g(res.get('min_angle_deg'), '.3g')} | {res.get('stable') or 'n/a'} "
                f"| {_fmt_valid(res)} |"
            )
    return lines


def memory_table(mem: Json) -> list[str]:
    lines = [
        (
            "| method | N | output vertices | peak increase, ru_maxrss (MiB) "
            "| bytes / output vertex | peak increase, VmHWM (MiB) | bytes / output vertex "
            "| seconds |"
        ),
        "|---|---:|---:|---:|---:|---:|---:|---:|",
    ]
    for method, res in mem.get("methods", {}).items():
        if res.get("status") != "ok":
            lines.append(f"| {method} | {mem['n_points']:,} | {res.get('status')} | | | | | |")
            continue
        k = res["n_vertices"]
        if res.get("peak_raised", True):
            ru = f"{res['peak_increase'] / 2**20:.1f} | {res['peak_increase'] / k:.0f}"
        else:
            ru = "peak not raised | —"
        hwm = res.get("vm_hwm_increase")
        hw = "— | —" if hwm is None else f"{hwm / 2**20:.1f} | {hwm / k:.0f}"
        lines.append(
            f"| {method} | {mem['n_points']:,} | {k:,} | {ru} | {hw} "
            f"| {_fs(res.get('seconds'), 2)} |"
        )
    return lines


def ratios_table(r: Json) -> list[str]:
    if not r:
        return ["(no data)"]
    n = r.get("n_points", 0)
    rows = [
        (f"etcm time / Triangle pcDQ time at N = {n:,}", r.get("etcm_time_over_triangle_time")),
        (f"etcm added / Triangle pcDQ added at N = {n:,}", r.get("etcm_added_over_triangle_added")),
        (f"etcm added / bisect added at N = {n:,}", r.get("etcm_added_over_bisect_added")),
        (f"etcm added / sapidis added at N = {n:,}", r.get("etcm_added_over_sapidis_added")),
        (
            "etcm time growth for 10x N (log-log fit over the last decade)",
            r.get("etcm_time_growth_per_decade"),
        ),
        ("etcm time exponent (t ∝ N^k, same fit)", r.get("etcm_time_exponent")),
        (
            "Triangle pcDQ time growth for 10x N (same fit)",
            r.get("triangle_time_growth_per_decade"),
        ),
    ]
    lines = ["| ratio | value |", "|---|---:|"]
    for name, v in rows:
        lines.append(f"| {name} | {_fmt_g(v, '.3f')} |")
    sizes = r.get("etcm_time_growth_fit_sizes")
    if sizes:
        lines.append("")
        lines.append(
            f"Growth fit over N = {', '.join(f'{s:,}' for s in sizes)}, "
            f"times: {r.get('growth_source', 'main table')}"
        )
        series = r.get("etcm_growth_series") or []
        if series:
            lines.append("(etcm: " + ", ".join(f"{_fs(t, 4)} s at {n:,}" for n, t in series) + ").")
    return lines


def _all_runs(results: Json) -> list[tuple[Json, str, Json]]:
    runs = []
    for fam in ("uniform", "clustered", "hard"):
        for e in results.get(fam) or []:
            for method, res in e["methods"].items():
                runs.append((e, method, res))
    return runs


def notes(results: Json) -> list[str]:
    """Cross-checks worth a line in the report."""
    out = []
    diffs = [
        abs(res["aar"] - res["aar_tin_refine"])
        for _, _, res in _all_runs(results)
        if res.get("aar") is not None and res.get("aar_tin_refine") is not None
    ]
    if diffs:
        out.append(
            f"- `tin_refine.quality(tin)['aar_mean']` agrees with the benchmark's own AAR on "
            f"all {len(diffs)} tin_refine outputs (largest difference {max(diffs):.1e})."
        )
    hull = [
        (e["name"], res["hull_added"])
        for e, m, res in _all_runs(results)
        if m == TRI_CDT and res.get("hull_added") and e.get("family") in ("uniform", "clustered")
    ]
    if hull:
        name, k = hull[-1]
        out.append(
            f"- Triangle `pcDQ` also splits encroached convex-hull edges (`c` makes them "
            f"segments): {k:,} of its added points lie on the boundary on {name}. Rounded "
            f"onto the hull they can make it very slightly non-convex, which tin_refine's "
            f"validator reports as `hull_errors`."
        )
    bad = [
        f"{e['name']}/{m}"
        for e, m, res in _all_runs(results)
        if m in TIN_METHODS and res.get("status") == "ok" and res.get("valid") is False
    ]
    if bad:
        out.append(f"- tin_refine outputs that failed validation: {', '.join(bad)}.")
    unstable = [
        f"{e['name']}/{m}"
        for e, m, res in _all_runs(results)
        if m in TIN_METHODS and res.get("status") == "ok" and res.get("stable") != "yes"
    ]
    if unstable:
        out.append(f"- tin_refine outputs not stable under endpoint swap: {', '.join(unstable)}.")
    failed = [
        f"{e['name']}/{m}: {res.get('status')}"
        for e, m, res in _all_runs(results)
        if res.get("status") not in ("ok", "skipped")
    ]
    if failed:
        out.append(f"- runs that did not finish: {'; '.join(failed)}.")
    return out


def _fmt_load(v: Any) -> str:
    return "?" if not v else " / ".join(f"{x:.2f}" for x in v)


def write_markdown(results: Json, path: Path) -> None:
    mi = results["machine"]
    cfg = results["config"]
    ram = f"{mi['ram_bytes'] / 2**30:.1f} GiB" if mi.get("ram_bytes") else "unknown"
    lines = [
        "# tin-refine: the experiment of Tian, Xu & Li (2009)",
        "",
        (
            "Generated by `benchmarks/paper_experiment.py`; raw numbers in "
            "`paper_experiment.json`; column meanings in `benchmarks/README.md`."
        ),
        "",
        f"- date: {mi['date']}",
        f"- CPU: {mi['cpu']}, {mi['cores']} cores; RAM: {ram}",
        f"- OS: {mi['os']}",
        (
            f"- Python {mi['python']}, numpy {mi['numpy']}, scipy {mi['scipy']}, "
            f"triangle {mi['triangle']}"
        ),
        f"- tin_refine: {mi['tin_refine']}",
        f"- repository: {mi.get('git') or 'unknown'}",
        (
            f"- load average (1/5/15 min) at start {_fmt_load(mi.get('load_average_at_start'))}, "
            f"at end {_fmt_load(mi.get('load_average_at_end'))} (other work on the machine "
            f"slows every timing)"
        ),
        f"- command: `{cfg['command']}`; total wall time {results.get('total_seconds', 0):.0f} s",
        "",
        (
            "Times are `time.perf_counter()` around the call only, best of 3 for N < 100 000 "
            f"and best of {cfg.get('large_repeats', 1)} above. *added* is output vertices - input points; † marks a "
            "tin_refine run whose `n_steiner` differs (noding vertices are counted apart). "
            "*AAR* is the mean inradius/circumradius over triangles (0.5 = equilateral), "
            "computed by the same numpy code for every method. *AAR gain / point* = "
            "(AAR - AAR of Triangle `pcQ`) / added."
        ),
        "",
    ]
    note_lines = notes(results)
    if note_lines:
        lines += ["## Notes", "", *note_lines, ""]
    for key, title in (("uniform", "Uniform data (the paper's)"), ("clustered", "Clustered data")):
        entries = results.get(key) or []
        if not entries:
            continue
        lines += [f"## {title}", ""]
        if key == "clustered":
            lines += [
                (
                    "Survey tracks (80 % of the points, cross-track spacing 20x the "
                    "along-track spacing) in a rotated 500 m block plus a uniform background; "
                    "segments chosen as for the uniform data."
                ),
                "",
            ]
        lines += [*method_table(entries), ""]
        lines += [f"### Unconstrained Delaunay ({key})", "", *delaunay_table(entries), ""]
    lines += ["## Ratios (uniform data)", "", *ratios_table(results.get("ratios", {})), ""]
    if results.get("memory"):
        lines += ["## Peak memory (uniform data, largest N, fresh process per method)", ""]
        lines += [*memory_table(results["memory"]), ""]
        lines += [
            (
                'Peak increase = `ru_maxrss` after the call - RSS just before it ("peak not '
                'raised" if the call never went above the peak the process inherited or '
                "reached while loading); VmHWM = the kernel's peak-RSS mark, reset just "
                "before the call, after it - RSS before. Both include the returned arrays."
            ),
            "",
        ]
    if results.get("hard"):
        lines += ["## Small hard cases", ""]
        lines += [
            (
                "Fans: 8 segments of length 300 m from one apex, consecutive ones 1°, 0.1°, "
                "0.01° apart. Parallel: two 800 m breaklines 1 m / 1 cm apart, each in 4 "
                "segments with staggered break points. Each case has 200 uniform background "
                "points. Best of 3."
            ),
            "",
        ]
        lines += [*hard_table(results["hard"]), ""]
    lines += ["## Figures", ""]
    for name, title in FIGURES:
        if (path.parent / f"{name}.png").exists():
            lines.append(f"![{title}]({name}.png)")
    lines.append("")
    path.write_text("\n".join(lines))


FIGURES = (
    ("fig2_added_points", "added points vs N"),
    ("fig3_time", "time vs N"),
    ("fig4_aar", "AAR vs N"),
    ("fig5_aar_gain", "AAR gain per added point vs N"),
)

STYLE: dict[str, dict[str, str]] = {
    "etcm": {"color": "tab:red", "marker": "o"},
    "sapidis": {"color": "tab:green", "marker": "s"},
    "bisect": {"color": "tab:blue", "marker": "^"},
    TRI_CDT: {"color": "black", "marker": "x"},
    TRI_BASE: {"color": "gray", "marker": ".", "linestyle": "--"},
}


def make_plots(results: Json, out_dir: Path) -> list[Path]:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    families = [k for k in ("uniform", "clustered") if results.get(k)]
    if not families:
        return []
    specs = [
        ("fig2_added_points", "added", "added points", CONFORMING, "loglog"),
        ("fig3_time", "seconds", "seconds", ALL_METHODS, "loglog"),
        ("fig4_aar", "aar", "AAR (mean inradius / circumradius)", ALL_METHODS, "semilogx"),
        ("fig5_aar_gain", "aar_gain_per_point", "AAR gain per added point", CONFORMING, "symlog"),
    ]
    written = []
    for name, key, ylabel, methods, scale in specs:
        fig, axes = plt.subplots(1, len(families), figsize=(6 * len(families), 4.5), squeeze=False)
        for ax, fam in zip(axes[0], families):
            for method in methods:
                xs, ys = _series(results[fam], method, key)
                if scale == "loglog":
                    keep = [(x, y) for x, y in zip(xs, ys) if y > 0]
                    xs, ys = [k[0] for k in keep], [k[1] for k in keep]
                if not xs:
                    continue
                ax.plot(xs, ys, label=method, **STYLE[method])  # type: ignore[arg-type]
            ax.set_xscale("log")
            if scale == "loglog":
                ax.set_yscale("log")
            elif scale == "symlog":
                vals = [abs(y) for m in methods for y in _series(results[fam], m, key)[1] if y]
                if vals:
                    ax.set_yscale("symlog", linthresh=min(vals))
                ax.axhline(0.0, color="gray", linewidth=0.8)
            ax.set_xlabel("N (input points)")
            ax.set_ylabel(ylabel)
            ax.set_title(f"{fam} data")
            ax.grid(True, which="both", alpha=0.3)
            if ax.get_legend_handles_labels()[0]:
                ax.legend(fontsize=8)
        fig.tight_layout()
        p = out_dir / f"{name}.png"
        fig.savefig(p, dpi=110)
        plt.close(fig)
        written.append(p)
    return written


# ---------------------------------------------------------------------------
# main
# ---------------------------------------------------------------------------


def parse_args(argv: list[str] | None = None) -> argparse.Namespace:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--max-n", type=int, default=1_000_000, help="largest N (default 1e6)")
    ap.add_argument("--sizes", type=int, default=15, help="number of uniform sizes (15)")
    ap.add_argument(
        "--clustered-sizes",
        type=int,
        default=6,
        help="number of clustered sizes up to --max-n (6; 0 = none)",
    )
    ap.add_argument(
        "--quick", action="store_true", help="smoke run: sizes up to 10 000 only, fewer of them"
    )
    ap.add_argument(
        "--skip-sapidis-above",
        type=int,
        default=None,
        metavar="N",
        help="do not run sapidis on data sets with more than N points",
    )
    ap.add_argument(
        "--sapidis-budget",
        type=int,
        default=None,
        metavar="K",
        help="max_steiner passed to sapidis (default: the library's own budget)",
    )
    ap.add_argument(
        "--growth-passes",
        type=int,
        default=3,
        metavar="K",
        help="after the main runs, time etcm and Triangle pcDQ again at the sizes of the "
        "growth fit in K interleaved passes over those sizes (fresh worker, best of 3 each) "
        "and fit the growth to each size's minimum over the passes, so that a slow stretch "
        "of this shared host cannot fall on one size alone (0: fit the main table's times)",
    )
    ap.add_argument(
        "--large-repeats",
        type=int,
        default=3,
        metavar="K",
        help="best of K runs per method for N >= 100 000 (default 3: on a shared 2-core "
        "machine one run of the same code varied by a third, enough to swing the "
        "growth fit by several x)",
    )
    ap.add_argument("--no-memory", action="store_true", help="skip the peak-memory runs")
    ap.add_argument("--no-hard", action="store_true", help="skip the small hard cases")
    ap.add_argument(
        "--timeout", type=float, default=900.0, help="seconds allowed per worker job (default 900)"
    )
    ap.add_argument(
        "--in-process",
        action="store_true",
        help="run methods in this process (no crash isolation, no timeout)",
    )
    ap.add_argument("--out", type=Path, default=RESULTS_DIR, help="results folder")
    return ap.parse_args(argv)


def main(argv: list[str] | None = None) -> int:
    args = parse_args(argv)
    t_start = time.perf_counter()
    if args.quick:
        args.max_n = min(args.max_n, 10_000)
        args.sizes = min(args.sizes, 5)
        args.clustered_sizes = min(args.clustered_sizes, 3)
    out_dir: Path = args.out
    out_dir.mkdir(parents=True, exist_ok=True)
    WORK_DIR.mkdir(parents=True, exist_ok=True)

    def log(msg: str) -> None:
        el = time.perf_counter() - t_start
        print(f"[{el:7.1f}s] {msg}", file=sys.stderr, flush=True)

    runner = Runner(args.in_process, args.timeout, log)
    results: Json = {
        "config": {
            "command": " ".join(
                ["python", "benchmarks/paper_experiment.py", *(argv or sys.argv[1:])]
            ),
            **{k: (str(v) if isinstance(v, Path) else v) for k, v in vars(args).items()},
            "generator_version": GENERATOR_VERSION,
        },
        "machine": machine_info(),
    }
    log(f"tin_refine: {results['machine']['tin_refine']}")
    json_path = out_dir / "paper_experiment.json"

    def save() -> None:
        results["total_seconds"] = time.perf_counter() - t_start
        json_path.write_text(json.dumps(_json_safe(results), indent=1))

    sizes = ds_mod.paper_sizes(args.max_n, args.sizes)
    results["uniform"] = []
    for n in sizes:
        log(f"uniform N = {n:,}")
        path, info = get_dataset(runner, "uniform", n)
        results["uniform"].append(run_dataset(runner, path, info, args))
        save()
    if args.growth_passes > 0 and results["uniform"]:
        log(f"growth: {args.growth_passes} interleaved passes over the last decade of N")
        results["growth"] = run_growth_passes(runner, results["uniform"], args.growth_passes)
        save()
    results["ratios"] = compute_ratios(results["uniform"], results.get("growth"))

    if not args.no_memory and sizes:
        log(f"peak memory at N = {sizes[-1]:,}")
        path, _ = get_dataset(runner, "uniform", sizes[-1])
        results["memory"] = run_memory(runner, path, sizes[-1], args)
        save()

    results["clustered"] = []
    if args.clustered_sizes > 0:
        for n in ds_mod.paper_sizes(args.max_n, args.clustered_sizes):
            log(f"clustered N = {n:,}")
            path, info = get_dataset(runner, "clustered", n)
            results["clustered"].append(run_dataset(runner, path, info, args))
            save()

    if not args.no_hard:
        log("small hard cases")
        results["hard"] = run_hard_cases(runner, args)
        save()

    results["machine"]["load_average_at_end"] = list(os.getloadavg())
    make_plots(results, out_dir)
    save()
    write_markdown(results, out_dir / "paper_experiment.md")
    log(f"wrote {out_dir / 'paper_experiment.md'} and {json_path}")
    return 0


if __name__ == "__main__":
    if len(sys.argv) >= 3 and sys.argv[1] == "--worker":
        worker_main(sys.argv[2])
    else:
        sys.exit(main())
