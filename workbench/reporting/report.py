"""Render a study's saved results (results.json + arrays.npz) as report.html and report.pdf.

The report reads nothing but the results directory, so ``workbench report DIR`` gives the same
bytes as the run that wrote it: no clock, no random ids, matplotlib SVG with a fixed hash salt
and no date. Every user string (study title, author, robot names) goes through jinja2's
autoescaping; undefined template variables are errors (``StrictUndefined``).

Sections (each only when the study asked for it in ``study.report.sections`` and the analyses
behind it ran): summary, robots, kinematics, workspace, conditioning, trajectory, dynamics,
verification, claims, provenance.
"""

from __future__ import annotations

import json
import math
import os
import re
import sys
import time
from pathlib import Path
from typing import Any, Iterable, Mapping

import numpy as np

from workbench.fileio import file_mode, write_atomic

#: Folder of the jinja2 templates.
TEMPLATE_DIR = Path(__file__).resolve().parents[2] / "reports" / "templates"

#: Every section, in report order: key -> title.
SECTIONS = {
    "summary": "Summary",
    "robots": "Robot descriptions",
    "kinematics": "Kinematic and dynamic models",
    "workspace": "Workspace",
    "conditioning": "Conditioning and singularities",
    "trajectory": "Trajectory",
    "dynamics": "Driving forces",
    "verification": "Verification",
    "claims": "The paper's claims and our numbers",
    "provenance": "Provenance",
}

#: Analyses (results.json ``robots[i].analyses`` keys) a section needs; empty: always possible.
SECTION_ANALYSES = {
    "workspace": ("workspace",),
    "conditioning": ("maps",),
    "trajectory": ("trajectory",),
    "dynamics": ("dynamics",),
    "verification": ("pinocchio", "pybullet"),
}


#: The newest results.json schema the report reads.
RESULTS_SCHEMA_VERSION = 1


class ReportPaths(dict):
    """``{format: Path}`` of what was written, plus ``messages`` (what was skipped and why)."""

    def __init__(self, *a, **kw):
        super().__init__(*a, **kw)
        self.messages: list[str] = []
        self.timings: dict[str, float] = {}


# --- loading -----------------------------------------------------------------------------
def load_results(results_dir: str | os.PathLike) -> tuple[dict, dict]:
    """Read ``results.json`` and ``arrays.npz`` of a results directory.

    Returns
    -------
    results : dict
        The parsed results.json.
    arrays : dict
        ``arrays[robot_key][analysis][name] -> ndarray`` from the ``"{robot}/{analysis}/{name}"``
        keys of arrays.npz (empty when the file is absent).
    """
    from workbench.errors import InputError

    d = Path(results_dir)
    src = str(d / "results.json")
    try:
        results = json.loads((d / "results.json").read_text(encoding="utf-8"))
    except FileNotFoundError:
        raise InputError("no results.json here (expected a study results folder)",
                         source=str(d)) from None
    except (json.JSONDecodeError, UnicodeDecodeError) as exc:
        raise InputError(f"not valid JSON ({exc})", source=src) from None
    if not isinstance(results, dict):
        raise InputError("expected a JSON object", source=src)
    version = results.get("schema_version")
    if not isinstance(version, int) or version > RESULTS_SCHEMA_VERSION:
        raise InputError(f"schema_version {version!r} is not one this version reads (<= "
                         f"{RESULTS_SCHEMA_VERSION}): written by a newer workbench?",
                         source=src, key="schema_version")
    arrays: dict = {}
    npz = d / "arrays.npz"
    if npz.exists():
        with np.load(npz, allow_pickle=False) as z:
            for key in sorted(z.files):
                parts = key.split("/")
                if len(parts) < 3:
                    arrays.setdefault("_", {}).setdefault("_", {})[key] = z[key]
                    continue
                rk, an, name = parts[0], parts[1], "/".join(parts[2:])
                arrays.setdefault(rk, {}).setdefault(an, {})[name] = z[key]
    return results, arrays


# --- number formatting (the tests use the same function to look numbers up) ---------------
def fmt(v: Any, digits: int = 4) -> str:
    """Format a number for the report: ``digits`` significant figures, '-' for None/NaN."""
    if v is None:
        return "–"
    if isinstance(v, bool):
        return "yes" if v else "no"
    if isinstance(v, (int, np.integer)):
        return str(int(v))
    if isinstance(v, (float, np.floating)):
        f = float(v)
        if math.isnan(f):
            return "–"
        if math.isinf(f):
            return "∞" if f > 0 else "−∞"
        if f == 0.0:
            return "0"
        a = abs(f)
        if 1e-3 <= a < 1e5:
            s = f"{f:.{digits}g}"
        else:
            s = f"{f:.{digits - 1}e}"
            m, e = s.split("e")
            s = f"{m}e{int(e)}"
        return s
    if isinstance(v, (list, tuple)):
        return ", ".join(fmt(x, digits) for x in v)
    return str(v)


_UNIT_SUFFIX = [
    ("_m3", "m³"), ("_m2", "m²"), ("_mm", "mm"), ("_m_s2", "m/s²"), ("_m_s", "m/s"), ("_m", "m"),
    ("_kg", "kg"), ("_n", "N"), ("_w", "W"), ("_j", "J"), ("_s", "s"), ("_deg", "°"),
    ("_rad", "rad"), ("_pct", "%"), ("_percent", "%"), ("_hz", "Hz"), ("_nm", "N m"),
    ("_qdd", "m/s²"), ("_qd", "m/s"),  # prismatic actuators
]
_UNIT_WORDS = [
    (r"volume", "m³"), (r"energy", "J"), (r"power", "W"), (r"force|^f_?q|_f$|^f\d", "N"),
    (r"mass", "kg"), (r"cube|side|length|radius|stroke|distance|displacement|residual_m|"
                      r"centre|center|bounding_box|^box$|range|travel|^min$|^max$|^net$", "m"), (r"duration|time|^t_", "s"), (r"velocity|speed", "m/s"),
    (r"acceleration|accel", "m/s²"),
]


def guess_unit(key: str) -> str:
    """Unit of a scalar from its key (``*_m3`` m³, ``*_N`` N, ..., else by name), '' if unknown."""
    k = key.lower()
    for suf, u in _UNIT_SUFFIX:
        if k.endswith(suf):
            return u
    if re.search(r"(^|_)(kappa|condition|ratio|fraction|count|number|passed|rel|index|n|"
                 r"samples|points|shape|monotonic|coupled)(_|$)", k):
        return ""
    for pat, u in _UNIT_WORDS:
        if re.search(pat, k):
            return u
    return ""


def better_direction(key: str) -> int:
    """+1 when a larger value is better, -1 when smaller is better, 0 when it is no ranking."""
    k = key.lower()
    if re.search(r"singular|error|residual|deviation|kappa|condition|force|power|energy|"
                 r"peak|rms|max_abs|torque|mass|effort|time|duration", k):
        if re.search(r"min_?sv|isotrop|dexter|manipulab|inverse_condition|1_over", k):
            return +1
        return -1
    if re.search(r"volume|cube|side|reach|isotrop|dexter|manipulab|coverage|fraction_reach|"
                 r"gci|fraction_psi|distance_min", k):
        return +1
    return 0


class Components(list):
    """Numbers of one quantity per actuator or axis (``q1, q2, q3``, ``x, y, z``): one row."""

    def __init__(self, values, names):
        super().__init__(values)
        self.names = list(names)


_COMPONENT = re.compile(r"q\d|[xyz]|lambda\d+|F_q\d|[abc]")


def flatten(d: Any, prefix: str = "") -> dict[str, Any]:
    """Flatten nested scalars to ``{"a.b.c": leaf}``; lists of numbers stay leaves.

    ``{"value": v, "unit": u}`` dicts become one leaf ``(v, u)``.
    """
    out: dict[str, Any] = {}
    if isinstance(d, Mapping):
        if "value" in d and set(d) <= {"value", "unit", "doc", "description"}:
            out[prefix] = (d["value"], d.get("unit", ""))
            return out
        if (prefix and len(d) >= 2 and all(_COMPONENT.fullmatch(str(k)) for k in d)
                and all(_is_number(v) for v in d.values())):
            out[prefix] = Components(list(d.values()), list(d))
            return out
        for k, v in d.items():
            out.update(flatten(v, f"{prefix}.{k}" if prefix else str(k)))
    elif isinstance(d, (list, tuple)) and d and all(isinstance(x, Mapping) for x in d):
        for i, v in enumerate(d):
            if "axis" in v and "value" in v and _is_number(v["value"]):
                # a slice of a map: name it by its plane, e.g. "slice z = 0 m"
                # (U+2024 looks like a full stop but does not split the key path)
                lab = f"slice {v['axis']} = {fmt(v['value']).replace('.', chr(0x2024))} m"
                v = {k: x for k, x in v.items()
                     if k not in ("axis", "value", "key", "u_axis", "v_axis")}
                parent = prefix.rsplit(".", 1)[0] if prefix.split(".")[-1] == "slices" else prefix
                out.update(flatten(v, f"{parent}.{lab}" if parent and parent != "slices"
                                   else lab))
            else:
                out.update(flatten(v, f"{prefix}[{i}]"))
    else:
        out[prefix] = d
    return out


def _is_number(v) -> bool:
    return isinstance(v, (int, float)) and not isinstance(v, bool)


def _is_numeric_leaf(v) -> bool:
    if isinstance(v, tuple) and len(v) == 2:
        v = v[0]
    if _is_number(v):
        return True
    return isinstance(v, list) and 0 < len(v) <= 9 and all(_is_number(x) for x in v)


def _label(key: str) -> str:
    """Readable label of a flattened key: underscores to spaces, unit suffix dropped."""
    last = key
    for suf, _u in _UNIT_SUFFIX:
        if last.lower().endswith(suf) and suf not in ("_qd", "_qdd"):
            last = last[: -len(suf)]
            break
    last = re.sub(r"(?<![A-Za-z])qdd(?![A-Za-z])", "q̈", last)
    last = re.sub(r"(?<![A-Za-z])qd(?![A-Za-z])", "q̇", last)
    return last.replace("_", " ").replace(".", " · ")


# --- the view model ------------------------------------------------------------------------
def _robot_views(results: dict) -> list[dict]:
    from workbench.reporting.figures_common import robot_colour

    views = []
    for i, r in enumerate(results.get("robots", [])):
        key = str(r.get("key", f"robot{i}"))
        desc = r.get("description") or {}
        views.append({
            "index": i, "key": key, "name": str(r.get("name") or desc.get("name") or key),
            # the same name for matplotlib: "$" would start mathtext
            "plot_name": str(r.get("name") or desc.get("name") or key).replace("$", r"\$"),
            "kind": str(r.get("kind") or desc.get("kind") or ""),
            "colour": robot_colour(key, i, r.get("kind")),
            "description": desc, "analyses": r.get("analyses") or {},
        })
    return views


#: Scalars that describe the run rather than the robot: left out of the comparison tables.
_SKIP_KEY = re.compile(r"(^|\.)(settings|timing|robot|law|chunk|nq|build_seconds)(\.|$)|"
                       r"seconds|per_second|samples_ok|wall")


def _unit_of_path(key: str) -> str:
    for part in reversed(key.split(".")):
        part = re.sub(r"\[\d+\]$", "", part)
        if re.fullmatch(r"q\d|x|y|z|lambda\d+|min|max|[abc]", part):
            continue
        return guess_unit(part)
    return ""


def comparison_rows(robots: list[dict], analysis: str) -> list[dict]:
    """Side-by-side rows of one analysis's numeric scalars for every robot.

    Returns
    -------
    list of dict
        ``{"key", "label", "unit", "values": [str per robot], "raw": [value per robot],
        "best": index of the better robot or None}``.
    """
    flats = [flatten(r["analyses"].get(analysis) or {}) for r in robots]
    keys: list[str] = []
    for f in flats:
        for k, v in f.items():
            if _is_numeric_leaf(v) and k not in keys and not _SKIP_KEY.search(k):
                keys.append(k)
    rows = []
    for k in keys:
        raw, unit = [], _unit_of_path(k)
        for f in flats:
            v = f.get(k)
            if isinstance(v, tuple):
                v, unit = v[0], v[1] or unit
            raw.append(v)
        best = None
        direction = better_direction(k)
        names = next((v.names for v in raw if isinstance(v, Components)), None)
        # one number per robot to rank: the largest component (peak over the actuators)
        nums = [v if _is_number(v) else (max(abs(x) for x in v) if isinstance(v, list)
                                         and v else None) for v in raw]
        if direction and len(robots) > 1 and all(n is not None for n in nums):
            vals = [abs(n) for n in nums] if re.search(r"force|power|torque", k.lower()) else nums
            if len(set(vals)) > 1:
                best = int(np.argmax(vals) if direction > 0 else np.argmin(vals))
        label = _label(k) + (f" ({', '.join(names)})" if names else "")
        rows.append({"key": k, "label": label, "unit": unit,
                     "values": [fmt(v) for v in raw], "raw": raw, "best": best})
    return rows


#: Section tables show the numbers that matter; results.json keeps every value.
#: analysis -> (regular expression of the flattened keys to keep, or None: all, of those to drop)
_TABLE_FILTER = {
    # per-slice statistics are in the figures; the global figures stay
    "maps": (None, r"^slice "),
    # the start-up window has its own table; checks are in the checks table
    "pybullet": (r"^(peak_force_per_actuator|feedforward\.(pd_share|tracking_error|"
                 r"orientation_drift|loop_residual)|tracking\.(tracking_error|loop_residual))$",
                 r"^checks\["),
    "pinocchio": (None, r"^checks\[|^(samples|gravity)$"),
}

#: Readable labels and units of scalars whose key alone says too little: key -> (label, unit).
_LABELS = {
    "maps": {
        "gci_mean": ("GCI (mean 1/κ over the workspace)", "–"),
        "gci_min": ("min 1/κ over the workspace", "–"),
        "fraction_psi": ("fraction of the workspace within the ψ bounds", "–"),
        "distance_min_in_workspace": ("min distance to a singularity in the workspace", "m"),
        "singular_points": ("singular points found on the 3D grid", ""),
        "transmission_max": ("max per-actuator transmission |∂q_i/∂P| (q1, q2, q3)", "–"),
        "transmission_mean": ("mean per-actuator transmission |∂q_i/∂P| (q1, q2, q3)", "–"),
        "psi_range": ("range of the transmission factors ψ (min ψ_min, max ψ_max)", "–"),
    },
    "pybullet": {
        "peak_force_per_actuator": ("peak closed-form force (q1, q2, q3)", "N"),
        "feedforward.pd_share": ("feed-forward run: PD correction / peak force", "–"),
        "feedforward.tracking_error": ("feed-forward run: max platform position error", "m"),
        "feedforward.orientation_drift": ("feed-forward run: max platform orientation drift",
                                          "rad"),
        "feedforward.loop_residual": ("feed-forward run: max loop-closure residual", "m"),
        "tracking.tracking_error": ("tracking run: max platform position error", "m"),
        "tracking.loop_residual": ("tracking run: max loop-closure residual", "m"),
    },
    "geometry": {
        "mesh_volume": ("volume of the surface mesh (divergence theorem)", "m³"),
        "voxel_volume": ("volume from the voxel count", "m³"),
        "refined_volume": ("refined volume (workspace analysis)", "m³"),
        "mesh_vs_voxels": ("mesh / voxel volume − 1", "–"),
        "mesh_vs_refined": ("mesh / refined volume − 1", "–"),
        "vertices": ("mesh vertices", ""),
        "triangles": ("mesh triangles", ""),
    },
}


def section_rows(robots: list[dict], analysis: str) -> list[dict]:
    """:func:`comparison_rows` trimmed and relabelled for a section table."""
    rows = comparison_rows(robots, analysis)
    keep, drop = _TABLE_FILTER.get(analysis, (None, None))
    if drop:
        rows = [r for r in rows if not re.search(drop, r["key"])]
    if keep and any(re.search(keep, r["key"]) for r in rows):
        rows = [r for r in rows if re.search(keep, r["key"])]
    labels = _LABELS.get(analysis, {})
    for r in rows:
        if r["key"] in labels:
            r["label"], r["unit"] = labels[r["key"]]
    no_rank = _NO_RANK.get(analysis)
    for r in rows:
        if no_rank is not None and re.search(no_rank, r["key"]):
            r["best"] = None    # a cross-check or a description, not a ranking
    return rows


#: Rows of a section table that rank nothing (no ◀ mark): analysis -> key pattern.
_NO_RANK = {
    "geometry": r".",
    "workspace": r"spread|centre|bounding_box|^grid\.|side_grid",
    "pinocchio": r"peak_force|constraint_rows",
    "pybullet": r"peak_force",
}


def startup_rows(robots: list[dict]) -> list[dict]:
    """PyBullet tracking run: force error against the closed form inside the start-up window
    and after it (``pybullet.tracking.inside_startup`` / ``after_startup``), one row each."""
    rows = []
    for r in robots:
        tr = (r["analyses"].get("pybullet") or {}).get("tracking") or {}
        win = tr.get("startup_window")
        for part, label in (("inside_startup", "start-up window"),
                            ("after_startup", "after start-up")):
            e = tr.get(part)
            if not isinstance(e, Mapping):
                continue
            when = label
            end = (r["analyses"].get("pybullet") or {}).get("simulated_time")
            if win is not None:
                w = float(win) * 1e3
                when = (f"{label}, 0–{w:g} ms" if part == "inside_startup" else
                        f"{label}, {w:g}–{float(end) * 1e3:g} ms" if end is not None else
                        f"{label}, from {w:g} ms")
            rows.append({"robot": r["name"], "colour": r["colour"], "window": when,
                         "rms": fmt(e.get("rms")), "max": fmt(e.get("max")),
                         "rms_fraction": fmt(e.get("rms_fraction")),
                         "max_fraction": fmt(e.get("max_fraction"))})
    return rows


def geometry_files(robots: list[dict]) -> list[dict]:
    """Mesh files written next to results.json, per robot."""
    out = []
    for r in robots:
        files = (r["analyses"].get("geometry") or {}).get("files") or {}
        if files:
            out.append({"robot": r["name"], "colour": r["colour"],
                        "files": [str(v) for _k, v in sorted(files.items())]})
    return out


def _headline(rows: list[dict], patterns: Iterable[str], limit: int = 9) -> list[dict]:
    """Rows matching the patterns (every match, in pattern order), at most ``limit``."""
    out = []
    for pat in patterns:
        for r in rows:
            if re.search(pat, r["key"].lower()) and r not in out:
                out.append(r)
    return out[:limit]


#: Which scalars make the summary, per analysis (regular expressions on the flattened key).
_SUMMARY_PATTERNS = {
    "workspace": (r"^volume(_m3)?$", r"cube(\.side|_side)(_m)?$"),
    "maps": (r"^gci_mean$", r"^fraction_psi$", r"^distance_min", r"kappa.*(max|mean)"),
    "trajectory": (r"max_abs_qd$",),
    "dynamics": (r"^peak_force", r"^rms_force", r"^energy_abs|^energy_j$"),
    "pinocchio": (),
    "pybullet": (),
}

_ANALYSIS_TITLES = {"workspace": "Workspace", "maps": "Conditioning", "trajectory": "Trajectory",
                    "dynamics": "Driving forces", "pinocchio": "Pinocchio check",
                    "pybullet": "PyBullet check"}


def _requested_sections(results: dict, robots: list[dict]) -> list[str]:
    study = results.get("study") or {}
    rep = study.get("report") or {}
    asked = rep.get("sections")
    if not asked:
        asked = list(SECTIONS)
    analyses_cfg = study.get("analyses") or {}
    out = []
    for s in SECTIONS:
        if s not in asked:
            continue
        need = SECTION_ANALYSES.get(s)
        if need:
            enabled = []
            for a in need:
                cfg = analyses_cfg.get(a)
                if isinstance(cfg, Mapping) and cfg.get("enabled") is False:
                    continue
                if any(r["analyses"].get(a) for r in robots):
                    enabled.append(a)
            if s == "verification" and (results.get("verification") or {}).get("checks"):
                enabled.append("checks")
            if not enabled:
                continue
        if s == "claims" and not results.get("comparison") and not _paper_claims_from_scalars(
                robots):
            continue
        out.append(s)
    return out


def _cell(v, names: Mapping | None = None) -> str:
    if isinstance(v, str):
        return (names or {}).get(v, v)
    if isinstance(v, Components):
        return fmt(list(v))
    if isinstance(v, (Mapping, list)) and not (isinstance(v, list)
                                               and all(_is_number(e) for e in v)):
        return json.dumps(v, sort_keys=True)
    return fmt(v)


def _records_table(obj: Mapping, names: Mapping | None = None) -> dict | None:
    """``{row: {col: scalar}}`` (same columns in every row) as one table, else None."""
    if len(obj) < 2 or not all(isinstance(v, Mapping) and v for v in obj.values()):
        return None
    flats = {k: flatten(v) for k, v in obj.items()}
    cols = list(next(iter(flats.values())))
    if len(cols) > 16 or any(list(f) != cols for f in flats.values()):
        return None
    if any(isinstance(x, Mapping) for f in flats.values() for x in f.values()):
        return None
    names = names or {}
    col_labels = [" · ".join(names.get(p, _label(p)) for p in c.split(".")) for c in cols]
    row_labels = [names.get(str(k), _label(str(k))) for k in flats]
    if len(cols) > 7 and len(flats) <= 7:  # wide: transpose (quantities down, records across)
        rows = [[lab] + [_cell(f[c], names) for f in flats.values()]
                for lab, c in zip(col_labels, cols)]
        return {"title": "", "cols": [""] + row_labels, "rows": rows, "numeric_from": 1}
    rows = [[lab] + [_cell(f[c], names) for c in cols]
            for lab, f in zip(row_labels, flats.values())]
    return {"title": "", "cols": [""] + col_labels, "rows": rows}


def _json_table(obj: Any, names: Mapping | None = None) -> list[dict]:
    """Generic rendering of JSON: a list of {"cols", "rows"} tables (strings)."""
    tables = []
    names = names or {}
    if isinstance(obj, Mapping):
        rec = _records_table(obj, names)
        if rec is not None:
            return [rec]
        simple = {k: v for k, v in obj.items() if not isinstance(v, (Mapping, list))
                  or (isinstance(v, list) and not any(isinstance(x, Mapping) for x in v))}
        if simple:
            tables.append({"title": "", "cols": ["quantity", "value"],
                           "rows": [[_label(k), fmt(v) if not isinstance(v, str) else v]
                                    for k, v in simple.items()]})
        for k, v in obj.items():
            if k in simple:
                continue
            for t in _json_table(v, names):
                head = names.get(str(k), _label(str(k)))
                t["title"] = f"{head}{' · ' + t['title'] if t['title'] else ''}"
                tables.append(t)
    elif isinstance(obj, list) and obj and all(isinstance(x, Mapping) for x in obj):
        cols: list[str] = []
        for x in obj:
            for k in x:
                if k not in cols:
                    cols.append(k)
        rows = []
        for x in obj:
            row = []
            for c in cols:
                v = x.get(c)
                row.append(v if isinstance(v, str) else fmt(v) if not isinstance(v, (Mapping, list))
                           or isinstance(v, list) and all(_is_number(e) for e in v)
                           else json.dumps(v, sort_keys=True))
            rows.append(row)
        tables.append({"title": "", "cols": [_label(c) for c in cols], "rows": rows,
                       "raw_cols": cols})
    return tables


def _paper_claims_from_scalars(robots: list[dict]) -> list[dict]:
    """The paper's two simulation claims checked against the saved scalars.

    Used when results.json has no ``comparison`` (the comparison analysis did not run).
    """
    rows = []
    by_kind = {r["kind"]: r for r in robots}
    ortho = next((r for k, r in by_kind.items() if k.startswith("orthoglide")), None)
    prrr = next((r for k, r in by_kind.items() if k.startswith("1prrr")), None)
    # claim 1: coupled motions need larger actuator motions (paper Fig. 10-12)
    parts, verdicts = [], []
    for r in robots:
        tr = r["analyses"].get("trajectory") or {}
        at, pt = tr.get("actuator_travel"), tr.get("platform_travel")
        if not (isinstance(at, Mapping) and isinstance(pt, Mapping)):
            continue
        ratios = []
        for i, (qa, ax) in enumerate((("q1", "x"), ("q2", "y"), ("q3", "z"))):
            if at.get(qa) is not None and pt.get(ax):
                ratios.append((qa, float(at[qa]) / float(pt[ax])))
        if not ratios:
            continue
        parts.append(f"{r['name']}: actuator/platform travel "
                     + ", ".join(f"{q} {fmt(x)}" for q, x in ratios))
        decoupled = {"q1"} if r["kind"].startswith("1prrr") else set()
        coupled_ok = all(x > 1.0 + 1e-6 for q, x in ratios if q not in decoupled)
        decoupled_ok = all(abs(x - 1.0) < 1e-6 for q, x in ratios if q in decoupled)
        verdicts.append(coupled_ok and decoupled_ok)
    if parts:
        rows.append({"id": "coupling", "claim": "For the same platform displacement, the coupled "
                     "motions (all three of the Orthoglide, q2 and q3 of the 1PRRR+2PRPaR) need "
                     "larger actuator displacements; q1 of the 1PRRR+2PRPaR follows x exactly "
                     "(Fig. 10–12).", "ours": "; ".join(parts),
                     "verdict": all(verdicts) if verdicts else None})
    # claim 2: equal total mass, the 1PRRR+2PRPaR needs larger forces (Fig. 13-15)
    if ortho is not None and prrr is not None:
        fo = (ortho["analyses"].get("dynamics") or {}).get("peak_force")
        fp = (prrr["analyses"].get("dynamics") or {}).get("peak_force")
        if isinstance(fo, Mapping) and isinstance(fp, Mapping):
            common = [q for q in ("q1", "q2", "q3") if q in fo and q in fp]
            mo = (ortho["analyses"].get("dynamics") or {}).get("total_moving_mass")
            mp = (prrr["analyses"].get("dynamics") or {}).get("total_moving_mass")
            ours = (f"peak |F| {prrr['name']} / {ortho['name']}: "
                    + ", ".join(f"{q} {fmt(fp[q])} / {fmt(fo[q])} N" for q in common))
            if mo is not None and mp is not None:
                ours += f"; moving masses {fmt(mp)} / {fmt(mo)} kg"
            rows.append({"id": "forces", "claim": "With the same total moving mass, the driving "
                         "forces of the 1PRRR+2PRPaR are larger than those of the Orthoglide "
                         "(Fig. 13–15).", "ours": ours,
                         "verdict": bool(all(abs(fp[q]) >= abs(fo[q]) for q in common))
                         if common else None})
    return rows


def _claims(results: dict, robots: list[dict]) -> dict:
    comp = results.get("comparison") or {}
    if not comp:
        rows = _paper_claims_from_scalars(robots)
        return {"rows": rows, "tables": [], "derived": True}
    claims, claims_key = None, None
    for k in ("claims", "paper_claims", "paper"):
        if isinstance(comp.get(k), list):
            claims = comp[k]
            break
        if isinstance(comp.get(k), Mapping) and all(isinstance(v, Mapping)
                                                    for v in comp[k].values()):
            claims = [dict(v, id=v.get("id", ck)) for ck, v in comp[k].items()]
            claims_key = k
            break
    rows = []
    if claims:
        for c in claims:
            if not isinstance(c, Mapping):
                continue
            text = c.get("claim") or c.get("text") or c.get("paper") or c.get("statement") or ""
            ours = (c.get("ours") or c.get("finding") or c.get("result") or c.get("our_numbers")
                    or c.get("explanation"))
            if isinstance(ours, (Mapping, list)):
                ours = "; ".join(f"{_label(k)} = {fmt(v)}" for k, v in flatten(ours).items())
            verdict = c.get("agrees", c.get("holds", c.get("supported", c.get("verdict"))))
            rows.append({"id": str(c.get("id", c.get("key", ""))), "claim": str(text),
                         "ours": "" if ours is None else (ours if isinstance(ours, str)
                                                          else fmt(ours)),
                         "verdict": verdict})
    names = {str(r["key"]): r["name"] for r in robots}
    keys = [str(r["key"]) for r in robots]
    tables = []
    table = comp.get("table")
    if isinstance(table, list) and table and all(isinstance(t, Mapping) and
                                                 isinstance(t.get("values"), Mapping)
                                                 for t in table):
        trs = []
        for t in table:
            vals = t["values"]
            trs.append([str(t.get("label") or _label(str(t.get("quantity", "")))),
                        str(t.get("actuator", "")), str(t.get("unit", ""))]
                       + [fmt(vals.get(k)) for k in keys]
                       + [names.get(str(t.get("larger")), str(t.get("larger", ""))),
                          fmt(t.get("ratio"))])
        tables.append({"title": "Driving forces, power and energy per actuator",
                       "cols": ["quantity", "actuator", "unit"] + [names[k] for k in keys]
                       + ["needs more", "ratio"], "rows": trs, "numeric_from": 3})
    skip = {"table", "robots", "names", claims_key}
    rest = {k: v for k, v in comp.items()
            if k not in skip and (claims is None or comp.get(k) is not claims)}
    for t in _json_table(rest, names):
        t["title"] = t["title"] or "Comparison"
        tables.append(t)
    return {"rows": rows, "tables": tables, "derived": False}


def _verification(results: dict) -> dict:
    ver = results.get("verification") or {}
    names = {str(r.get("key")): str(r.get("name") or r.get("key"))
             for r in results.get("robots", [])}
    checks = []
    for c in ver.get("checks") or []:
        checks.append({
            "robot": names.get(str(c.get("robot", "")), str(c.get("robot", ""))), "check": str(c.get("check", "")),
            "value": fmt(c.get("value")), "tolerance": fmt(c.get("tolerance")),
            "passed": bool(c.get("passed")),
        })
    return {"passed": ver.get("passed"), "checks": checks,
            "n_failed": sum(1 for c in checks if not c["passed"])}


def _robot_description(rv: dict) -> dict:
    d = rv["description"]
    geometry = [{"name": k, "value": fmt(v), "unit": "m" if k.startswith(("l", "platform",
                                                                      "parallelogram", "y0",
                                                                      "z0")) else ""}
                for k, v in (d.get("geometry") or {}).items()]
    strokes = [{"name": k, "min": fmt(v[0]), "max": fmt(v[1])}
               for k, v in (d.get("actuators") or {}).items()]
    limits = [{"name": k, "min": fmt(v[0]), "max": fmt(v[1])}
              for k, v in (d.get("joint_limits") or {}).items()]
    bodies = [{"name": k, "mass": fmt(b.get("mass")),
               "com": fmt(b.get("com")), "inertia": fmt(b.get("inertia"), 3)}
              for k, b in (d.get("bodies") or {}).items()]
    total = sum(float(b.get("mass", 0.0)) for b in (d.get("bodies") or {}).values())
    return {"geometry": geometry, "strokes": strokes, "limits": limits, "bodies": bodies,
            "total_mass": fmt(total), "total_mass_raw": total,
            "text": str(d.get("description", ""))}


def build_context(results: dict, arrays: dict) -> dict:
    """Everything the template shows, as plain strings and lists (figures as SVG strings)."""
    from markupsafe import Markup

    from workbench.reporting import figures_report as figs

    robots = _robot_views(results)
    study = results.get("study") or {}
    sections = _requested_sections(results, robots)
    analyses = [a for a in ("workspace", "maps", "trajectory", "dynamics", "pinocchio",
                            "pybullet") if any(r["analyses"].get(a) for r in robots)]
    full = {a: comparison_rows(robots, a) for a in analyses}
    tables = {a: section_rows(robots, a) for a in analyses}
    tables["geometry"] = section_rows(robots, "geometry")
    summary = []
    for a in analyses:
        for row in _headline(full[a], _SUMMARY_PATTERNS.get(a, ())):
            label, unit = _LABELS.get(a, {}).get(row["key"], (row["label"], row["unit"]))
            summary.append(dict(row, analysis=_ANALYSIS_TITLES.get(a, a), label=label,
                                unit=unit))
    # who is better at what
    wins: dict[int, dict[str, list[str]]] = {r["index"]: {} for r in robots}
    for row in summary:
        if row["best"] is not None:
            lab = re.sub(r" \(.*\)$", "", row["label"])
            wins[row["best"]].setdefault(row["analysis"].lower(), []).append(lab)
    for r in robots:
        r["view"] = _robot_description(r)
        r["wins"] = [f"{a} ({', '.join(labs)})" for a, labs in wins.get(r["index"], {}).items()]

    fig: dict[str, list] = {}
    warnings: list[str] = []

    def add(section, fn, *a):
        try:
            items = fn(*a) or []
        except Exception as exc:  # a figure must never take the report down
            warnings.append(f"{section}: figure skipped ({type(exc).__name__}: {exc})")
            items = []
        for it in items:
            it["svg"] = Markup(it["svg"]) if it.get("svg") else None
        fig.setdefault(section, []).extend(items)

    if "robots" in sections:
        add("robots", figs.robot_pictures, robots, arrays)
    if "workspace" in sections:
        add("workspace", figs.workspace_figures, robots, arrays)
    if "conditioning" in sections:
        add("conditioning", figs.conditioning_figures, robots, arrays)
    if "trajectory" in sections:
        add("trajectory", figs.trajectory_figures, robots, arrays)
    if "dynamics" in sections:
        add("dynamics", figs.force_figures, robots, arrays)
    if "verification" in sections:
        add("verification", figs.verification_figures, robots, arrays)

    force_stats = figs.force_statistics(robots, arrays) if "dynamics" in sections else []
    prov = results.get("provenance") or {}
    rep = study.get("report") or {}
    title = str(rep.get("title") or study.get("title") or study.get("name")
                or "Comparison of parallel robots")
    author = str(rep.get("author") or study.get("author") or "")
    toc = [{"id": s, "title": SECTIONS[s], "number": i + 1} for i, s in enumerate(sections)]
    return {
        "title": title, "author": author,
        "description": str(study.get("description") or ""),
        "date": str(prov.get("date") or prov.get("created") or ""),
        "robots": robots, "sections": sections, "toc": toc,
        "number": {s: i + 1 for i, s in enumerate(sections)},
        "tables": tables, "analysis_titles": _ANALYSIS_TITLES, "summary": summary,
        "figures": fig, "force_stats": force_stats,
        "startup": startup_rows(robots), "mesh_files": geometry_files(robots),
        "verification": _verification(results), "claims": _claims(results, robots),
        "provenance": _json_table(prov),
        "study_lines": study_lines(study),
        "warnings": warnings,
        "css": Markup((TEMPLATE_DIR / "report.css").read_text(encoding="utf-8")),
    }


def study_lines(study: Mapping, prefix: str = "") -> list[str]:
    """The study as ``key.path = value`` lines (values in JSON), every field."""
    out = []
    for k, v in study.items():
        key = f"{prefix}.{k}" if prefix else str(k)
        if isinstance(v, Mapping) and v:
            out.extend(study_lines(v, key))
        elif isinstance(v, list) and v and all(isinstance(x, Mapping) for x in v):
            for i, x in enumerate(v):
                out.extend(study_lines(x, f"{key}[{i}]"))
        else:
            out.append(f"{key} = {json.dumps(v, ensure_ascii=False)}")
    return out


def _environment():
    from jinja2 import Environment, FileSystemLoader, StrictUndefined

    env = Environment(loader=FileSystemLoader(str(TEMPLATE_DIR)), autoescape=True,
                      undefined=StrictUndefined, trim_blocks=True, lstrip_blocks=True,
                      keep_trailing_newline=True)
    env.filters["fmt"] = fmt
    env.filters["nums"] = _nums_filter
    return env


def _nums_filter(value) -> "Markup":
    """Wrap each number of a ``"a, b, c"`` cell in a no-break span (lines break at commas only)."""
    from markupsafe import Markup, escape

    parts = str(value).split(", ")
    return Markup(", ").join(Markup('<span class="n">') + escape(p) + Markup("</span>")
                             for p in parts)


def render_html(results: dict, arrays: dict, interactive: bool = False) -> str:
    """The report as one self-contained HTML string (deterministic for the same input).

    ``interactive``: add the plotly figures of :mod:`workbench.reporting.interactive`
    (screen only; the printed page keeps the static figures).
    """
    ctx = build_context(results, arrays)
    # --- interactive figures (workbench.reporting.interactive) ---
    if interactive:
        from workbench.reporting import interactive as _interactive
        ctx["interactive"] = _interactive.context(results, arrays)
    # ---
    return _environment().get_template("report.html.j2").render(**ctx)


def render_report(results_dir: str | os.PathLike, formats: Iterable[str] = ("html", "pdf"),
                  *, pdf_timeout: float = 120.0, interactive: bool = False) -> ReportPaths:
    """Write ``report.html`` (and ``report.pdf``) into a results directory.

    Reads only ``results.json`` and ``arrays.npz`` from ``results_dir``. The HTML is always
    written when a PDF is asked for (the PDF is printed from it).

    Parameters
    ----------
    results_dir : path
    formats : iterable of {"html", "pdf"}
    pdf_timeout : float
        Seconds allowed to the QtWebEngine child process.
    interactive : bool
        Add the interactive (plotly) figures to the HTML; the PDF prints the static ones.

    Returns
    -------
    ReportPaths
        ``{"html": Path, "pdf": Path}`` for what was written; ``.messages`` says what was not
        and why (e.g. "PDF not written: PySide6.QtWebEngineCore is not installed").
    """
    formats = [f.strip().lower() for f in formats if f.strip()]
    bad = [f for f in formats if f not in ("html", "pdf")]
    if bad:
        from workbench.errors import InputError
        raise InputError(f"unknown report format {bad[0]!r} (expected html, pdf)",
                         source=str(results_dir), key="format")
    d = Path(results_dir)
    out = ReportPaths()
    t0 = time.perf_counter()
    results, arrays = load_results(d)
    html = render_html(results, arrays, interactive=interactive)
    html_path = d / "report.html"
    write_atomic(html_path, html)
    out["html"] = html_path
    out.timings["html"] = time.perf_counter() - t0
    if "pdf" in formats:
        from workbench.reporting.pdf import PdfUnavailable, html_to_pdf

        t1 = time.perf_counter()
        try:
            out["pdf"] = html_to_pdf(html_path, d / "report.pdf", timeout=pdf_timeout,
                                     notes=out.messages)
            os.chmod(out["pdf"], file_mode())
            out.timings["pdf"] = time.perf_counter() - t1
        except PdfUnavailable as exc:
            out.messages.append(f"PDF not written: {exc}; the HTML report is {html_path}")
    return out


def main(argv=None) -> int:  # pragma: no cover - convenience: python -m workbench.reporting.report
    paths = render_report(argv[0] if argv else sys.argv[1])
    for m in paths.messages:
        print(m, file=sys.stderr)
    print(paths.get("pdf", paths["html"]))
    return 0
