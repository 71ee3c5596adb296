"""The workspace as 3D geometry: point cloud, surface mesh, mesh volume, PLY/STL export.

The surface is extracted from the reachability grid of :func:`run_workspace` by *marching
tetrahedra*: every grid cell is split into the 6 tetrahedra of the Kuhn subdivision (conforming
between neighbours, so the mesh is closed and every edge is shared by two triangles), and each
tetrahedron with corners on both sides contributes one or two triangles whose vertices lie on its
edges. With the robot given, each vertex is moved onto the boundary by bisection on the
reachability predicate along its edge (the same refinement as the workspace volume); otherwise
it sits at the edge midpoint. The convex hull is never used: it would overestimate a non-convex
workspace.

The mesh volume (divergence theorem, outward normals) is an independent estimate of the volume;
:func:`run_geometry` cross-checks it against the voxel count and the refined volume.

open3d (imported lazily, only here) provides the geometry objects, the watertightness check and
the writers; when it is missing, plain numpy writers produce the same PLY (binary little endian)
and STL (binary) files.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

__all__ = ["marching_tetrahedra", "workspace_mesh", "workspace_point_cloud", "mesh_volume",
           "mesh_is_closed",
           "to_open3d_mesh", "to_open3d_point_cloud", "export_mesh", "export_point_cloud",
           "WorkspaceGeometry", "run_geometry"]

# the 8 corners of a cell (offsets in i, j, k) and the 6 Kuhn tetrahedra through corner 0 -> 7
_CORNERS = np.array([[i, j, k] for i in (0, 1) for j in (0, 1) for k in (0, 1)])
_CORNER_INDEX = {tuple(c): n for n, c in enumerate(_CORNERS)}


def _kuhn_tets() -> np.ndarray:
    from itertools import permutations
    tets = []
    for p in permutations(range(3)):
        v = np.zeros(3, int)
        path = [_CORNER_INDEX[tuple(v)]]
        for ax in p:
            v = v.copy()
            v[ax] = 1
            path.append(_CORNER_INDEX[tuple(v)])
        tets.append(path)
    return np.array(tets)


_TETS = _kuhn_tets()          # (6, 4) corner numbers

#: ``_STABLE_ORDER[p]``: the stable argsort of the 4 flags whose bits make ``p`` (bit t: flag
#: t), False first; rows of 4 flags are ordered by a lookup instead of a sort per row
_STABLE_ORDER = np.array([np.argsort([(p >> t) & 1 for t in range(4)], kind="stable")
                          for p in range(16)])
_BITS = np.array([1, 2, 4, 8])

#: largest dense table of edge keys (nodes x neighbour directions) :func:`_edge_ids` marks;
#: beyond it the keys are sorted instead
_DENSE_EDGE_KEYS = 1 << 25


def _stable_flag_order(flags: np.ndarray) -> np.ndarray:
    """``np.argsort(flags, axis=1, kind="stable")`` of an (M, 4) boolean array."""
    return _STABLE_ORDER[flags @ _BITS]


def _edge_ids(a: np.ndarray, b: np.ndarray, shape) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The distinct grid edges ``(a, b)`` (flat node ids of two corners of one cell), in the
    order of ``a * n_nodes + b``, and the index of each given edge among them: what
    ``np.unique(a * n_nodes + b, return_inverse=True)`` gives. ``b - a`` takes one of 14
    values (the cell's corner offsets), so an edge is a node and a direction: a table of
    ``n_nodes x 14`` flags replaces the sort (same order: the directions are numbered in
    increasing offset)."""
    n = int(np.prod(shape))
    strides = np.array([shape[1] * shape[2], shape[2], 1])
    corner = _CORNERS @ strides
    offs = np.unique((corner[:, None] - corner[None, :]).ravel())
    offs = offs[offs != 0]
    k = len(offs)
    d = b - a
    code = np.searchsorted(offs, d)
    if n * k > _DENSE_EDGE_KEYS:
        uk, inv = np.unique(a.astype(np.int64) * n + b, return_inverse=True)
        return uk // n, uk % n, inv.ravel()
    dense = a.astype(np.int64) * k + code
    mark = np.zeros(n * k, bool)
    mark[dense] = True
    used = np.flatnonzero(mark)                  # increasing: the order of the sort
    rank = np.empty(n * k, np.int64)             # read only where marked
    rank[used] = np.arange(len(used))
    a_id = used // k
    return a_id, a_id + offs[used % k], rank[dense]


def _open3d():
    try:
        import open3d as o3d  # noqa: F401
        return o3d
    except Exception:          # pragma: no cover - open3d missing or its libraries missing
        return None


def marching_tetrahedra(inside: np.ndarray, axes, predicate=None, steps: int = 10,
                        values: np.ndarray | None = None, level: float = 0.5):
    """Closed triangle mesh of the boundary of ``{inside}`` on a grid.

    Parameters
    ----------
    inside : ndarray of bool, shape (nx, ny, nz)
    axes : list of 3 ndarray
        Node coordinates.
    predicate : callable, optional
        ``f(P (M, 3)) -> bool (M,)``; when given, vertices are refined by bisection.
    steps : int
        Bisection steps.
    values : ndarray, shape (nx, ny, nz), optional
        A scalar field with ``inside = values > level``: vertices by linear interpolation
        (used for drawing a smoothed surface), when no predicate is given.
    level : float

    Returns
    -------
    vertices : ndarray, shape (V, 3)
    triangles : ndarray of int, shape (T, 3)
        Counter-clockwise seen from outside (normals point out of the set).
    """
    F = np.pad(inside, 1, constant_values=False)        # closes the surface at the grid faces
    ax = []
    for a in axes:
        h = a[1] - a[0] if len(a) > 1 else 1.0
        ax.append(np.concatenate([[a[0] - h], a, [a[-1] + h]]))
    shape = np.array(F.shape)
    # cells with mixed corners: between 1 and 7 of their 8 corners inside
    count = np.zeros(tuple(shape - 1), np.uint8)
    for i, j, k in _CORNERS:
        count += F[i:shape[0] - 1 + i, j:shape[1] - 1 + j, k:shape[2] - 1 + k]
    mixed = (count > 0) & (count < 8)
    cells = np.argwhere(mixed)                           # (C, 3)
    if not len(cells):
        return np.zeros((0, 3)), np.zeros((0, 3), int)
    # flat node ids of each cell's corners, and their flags
    lin = (np.ravel_multi_index(cells.T, F.shape)[:, None]
           + _CORNERS @ np.array([F.shape[1] * F.shape[2], F.shape[2], 1]))   # (C, 8)
    val = F.ravel()[lin]                                 # (C, 8)
    tv = lin[:, _TETS].reshape(-1, 4)                    # (C*6, 4) node ids
    ti = val[:, _TETS].reshape(-1, 4)                    # inside flags
    n_in = ti.sum(1)
    keep = (n_in > 0) & (n_in < 4)
    tv, ti, n_in = tv[keep], ti[keep], n_in[keep]

    def pos(ids):
        i, j, k = np.unravel_index(ids, F.shape)
        return np.stack([ax[0][i], ax[1][j], ax[2][k]], -1)

    tris_edges = []       # each triangle as 3 edges (a_in, b_out)
    # one inside (or one outside) corner: 1 triangle; two inside: 2 triangles
    for cnt in (1, 3):
        m = n_in == cnt
        if not m.any():
            continue
        v, f = tv[m], ti[m]
        lone_flag = (cnt == 1)
        order = _stable_flag_order(f != lone_flag)                  # lone corner first
        vs = np.take_along_axis(v, order, 1)
        a = vs[:, :1]
        others = vs[:, 1:]
        if cnt == 1:
            e = np.stack([np.concatenate([a, others[:, [t]]], 1) for t in range(3)], 1)
        else:   # lone corner outside: edges (other inside, lone outside)
            e = np.stack([np.concatenate([others[:, [t]], a], 1) for t in range(3)], 1)
        tris_edges.append(e)                              # (M, 3 edges, 2)
    m = n_in == 2
    if m.any():
        v, f = tv[m], ti[m]
        order = _stable_flag_order(~f)                    # inside corners first
        vs = np.take_along_axis(v, order, 1)
        i0, i1, o0, o1 = vs[:, 0], vs[:, 1], vs[:, 2], vs[:, 3]
        e00 = np.stack([i0, o0], 1)
        e01 = np.stack([i0, o1], 1)
        e11 = np.stack([i1, o1], 1)
        e10 = np.stack([i1, o0], 1)
        tris_edges.append(np.stack([e00, e01, e11], 1))
        tris_edges.append(np.stack([e00, e11, e10], 1))
    E = np.concatenate(tris_edges)                        # (T, 3, 2) (inside id, outside id)
    a_id, b_id, inv = _edge_ids(E[..., 0].ravel(), E[..., 1].ravel(), F.shape)
    Pa, Pb = pos(a_id), pos(b_id)
    if predicate is not None:
        lo, hi = Pa.copy(), Pb.copy()                     # lo inside, hi outside
        for _ in range(steps):
            mid = 0.5 * (lo + hi)
            g = predicate(mid)
            lo = np.where(g[:, None], mid, lo)
            hi = np.where(g[:, None], hi, mid)
        V = 0.5 * (lo + hi)
    elif values is not None:
        Fv = np.pad(values, 1, constant_values=-np.inf).ravel()
        fa, fb = Fv[a_id], Fv[b_id]
        with np.errstate(invalid="ignore", divide="ignore"):
            t = np.clip(np.where(np.isfinite(fb), (fa - level) / (fa - fb), 1.0), 0.0, 1.0)
        V = Pa + t[:, None] * (Pb - Pa)
    else:
        V = 0.5 * (Pa + Pb)
    # the grid box closes a clipped workspace: vertices towards the padding stay on its faces
    lo_box = np.array([a[0] for a in axes])
    hi_box = np.array([a[-1] for a in axes])
    V = np.clip(V, lo_box, hi_box)
    T = inv.reshape(-1, 3).copy()
    # orient outward: the normal must point from the inside corner to the outside one
    n = np.cross(V[T[:, 1]] - V[T[:, 0]], V[T[:, 2]] - V[T[:, 0]])
    out_dir = Pb[inv.reshape(-1, 3)[:, 0]] - Pa[inv.reshape(-1, 3)[:, 0]]
    flip = np.einsum("ij,ij->i", n, out_dir) < 0
    T[flip] = T[flip][:, [0, 2, 1]]
    # drop degenerate triangles (two vertices merged)
    good = (T[:, 0] != T[:, 1]) & (T[:, 1] != T[:, 2]) & (T[:, 0] != T[:, 2])
    return V, T[good]


def mesh_is_closed(triangles: np.ndarray) -> bool:
    """Whether a triangle mesh is closed and consistently oriented: every directed edge occurs
    exactly once and so does its reverse (each edge shared by two triangles, opposite senses)."""
    T = np.asarray(triangles, np.int64)
    if not len(T):
        return False
    e = np.concatenate([T[:, [0, 1]], T[:, [1, 2]], T[:, [2, 0]]])
    n = int(T.max()) + 1
    fwd = e[:, 0] * n + e[:, 1]
    rev = e[:, 1] * n + e[:, 0]
    uf, cf = np.unique(fwd, return_counts=True)
    if np.any(cf != 1):
        return False
    return bool(np.all(np.isin(rev, uf)))


def mesh_volume(vertices: np.ndarray, triangles: np.ndarray) -> float:
    """Enclosed volume of a closed, outward-oriented triangle mesh (divergence theorem), m^3."""
    if not len(triangles):
        return 0.0
    a, b, c = (vertices[triangles[:, k]] for k in range(3))
    return float(np.einsum("ij,ij->i", a, np.cross(b, c)).sum() / 6.0)


def workspace_mesh(ws, robot=None, steps: int = 10):
    """Surface mesh of a :class:`WorkspaceResult`; vertices refined when ``robot`` is given.

    Returns
    -------
    vertices : ndarray, shape (V, 3)
    triangles : ndarray of int, shape (T, 3)
    """
    pred = None
    if robot is not None:
        from workbench.analysis.workspace import WorkspaceSettings, reachable_predicate
        st = ws.settings or {}
        s = WorkspaceSettings(min_inverse_condition=st.get("min_inverse_condition"))
        pred = reachable_predicate(robot, s)
    return marching_tetrahedra(ws.reachable, ws.axes, pred, steps)


def workspace_point_cloud(ws, which: str = "reachable") -> np.ndarray:
    """Points of the workspace: ``"reachable"`` grid nodes, ``"boundary"`` refined boundary
    points, or ``"psi"`` nodes within the psi bounds. Shape (N, 3)."""
    if which == "boundary":
        return np.asarray(ws.boundary_points)
    mask = ws.psi_ok if which == "psi" else ws.reachable
    idx = np.nonzero(mask)
    return np.stack([ws.axes[d][idx[d]] for d in range(3)], -1)


def to_open3d_point_cloud(points: np.ndarray, colour=None):
    """``open3d.geometry.PointCloud`` of points (N, 3)."""
    o3d = _open3d()
    if o3d is None:
        raise ImportError("open3d is not available")
    pc = o3d.geometry.PointCloud(o3d.utility.Vector3dVector(np.asarray(points, float)))
    if colour is not None:
        pc.paint_uniform_color(np.asarray(colour, float))
    return pc


def to_open3d_mesh(vertices: np.ndarray, triangles: np.ndarray):
    """``open3d.geometry.TriangleMesh`` with triangle and vertex normals."""
    o3d = _open3d()
    if o3d is None:
        raise ImportError("open3d is not available")
    mesh = o3d.geometry.TriangleMesh(o3d.utility.Vector3dVector(np.asarray(vertices, float)),
                                     o3d.utility.Vector3iVector(np.asarray(triangles, np.int32)))
    mesh.compute_triangle_normals()
    mesh.compute_vertex_normals()
    return mesh


def _normals(V, T):
    n = np.cross(V[T[:, 1]] - V[T[:, 0]], V[T[:, 2]] - V[T[:, 0]])
    ln = np.linalg.norm(n, axis=1)
    return n / np.where(ln > 0, ln, 1.0)[:, None]


def _write_stl(path: Path, V, T) -> None:
    n = _normals(V, T).astype("<f4")
    rec = np.zeros(len(T), dtype=[("n", "<f4", 3), ("v", "<f4", (3, 3)), ("attr", "<u2")])
    rec["n"] = n
    rec["v"] = V[T].astype("<f4")
    with open(path, "wb") as fh:
        fh.write(b"workbench workspace mesh".ljust(80, b" "))
        fh.write(np.uint32(len(T)).tobytes())
        fh.write(rec.tobytes())


def _write_ply(path: Path, V, T=None) -> None:
    head = ["ply", "format binary_little_endian 1.0", f"element vertex {len(V)}",
            "property double x", "property double y", "property double z"]
    if T is not None:
        head += [f"element face {len(T)}", "property list uchar int vertex_indices"]
    head.append("end_header")
    with open(path, "wb") as fh:
        fh.write(("\n".join(head) + "\n").encode("ascii"))
        fh.write(np.asarray(V, "<f8").tobytes())
        if T is not None:
            rec = np.zeros(len(T), dtype=[("n", "u1"), ("i", "<i4", 3)])
            rec["n"] = 3
            rec["i"] = T
            fh.write(rec.tobytes())


def export_mesh(path, vertices: np.ndarray, triangles: np.ndarray, use_open3d: bool = True) -> Path:
    """Write a mesh to ``.ply`` or ``.stl`` (by the suffix). Returns the path."""
    path = Path(path)
    suffix = path.suffix.lower()
    if suffix not in (".ply", ".stl"):
        raise ValueError(f"{path}: expected a .ply or .stl file name")
    o3d = _open3d() if use_open3d else None
    if o3d is not None:
        mesh = to_open3d_mesh(vertices, triangles)
        ok = o3d.io.write_triangle_mesh(str(path), mesh, write_ascii=False)
        if ok:
            return path
    if suffix == ".stl":
        _write_stl(path, vertices, triangles)
    else:
        _write_ply(path, vertices, triangles)
    return path


def export_point_cloud(path, points: np.ndarray, use_open3d: bool = True) -> Path:
    """Write a point cloud to ``.ply``. Returns the path."""
    path = Path(path)
    o3d = _open3d() if use_open3d else None
    if o3d is not None and o3d.io.write_point_cloud(str(path), to_open3d_point_cloud(points)):
        return path
    _write_ply(path, points)
    return path


@dataclass
class WorkspaceGeometry:
    """Mesh and point cloud of a workspace with the volume cross-check.

    Attributes
    ----------
    vertices : ndarray, shape (V, 3)
    triangles : ndarray of int, shape (T, 3)
    points : ndarray, shape (N, 3)
        Reachable grid nodes.
    mesh_volume, voxel_volume, refined_volume : float
        m^3.
    watertight : bool
        Closed and consistently oriented (:func:`mesh_is_closed`).
    """

    vertices: np.ndarray
    triangles: np.ndarray
    points: np.ndarray
    mesh_volume: float
    voxel_volume: float
    refined_volume: float
    watertight: bool | None = None
    files: dict = field(default_factory=dict)

    def scalars(self) -> dict:
        rel = (self.mesh_volume / self.refined_volume - 1.0) if self.refined_volume else float("nan")
        relv = (self.mesh_volume / self.voxel_volume - 1.0) if self.voxel_volume else float("nan")
        from workbench.analysis.workspace import json_plain as _plain

        return _plain({"mesh_volume": float(self.mesh_volume), "voxel_volume": float(self.voxel_volume),
                "refined_volume": float(self.refined_volume),
                "mesh_vs_refined": float(rel), "mesh_vs_voxels": float(relv),
                "vertices": int(len(self.vertices)), "triangles": int(len(self.triangles)),
                "watertight": self.watertight, "files": {k: str(v) for k, v in self.files.items()}})

    def arrays(self) -> dict:
        return {"vertices": self.vertices, "triangles": self.triangles, "points": self.points}

    @classmethod
    def from_saved(cls, scalars: dict, arrays: dict) -> "WorkspaceGeometry":
        return cls(vertices=np.asarray(arrays["vertices"], float).reshape(-1, 3),
                   triangles=np.asarray(arrays["triangles"], int).reshape(-1, 3),
                   points=np.asarray(arrays["points"], float).reshape(-1, 3),
                   mesh_volume=scalars["mesh_volume"], voxel_volume=scalars["voxel_volume"],
                   refined_volume=scalars["refined_volume"], watertight=scalars.get("watertight"),
                   files=dict(scalars.get("files", {})))


def run_geometry(ws, robot=None, out_dir=None, name: str = "workspace",
                 steps: int = 10) -> WorkspaceGeometry:
    """Mesh, point cloud and volume cross-check of a workspace; optionally export the files.

    Parameters
    ----------
    ws : WorkspaceResult
    robot : ParallelRobot, optional
        Refine the mesh vertices onto the boundary.
    out_dir : path, optional
        Write ``{name}.ply`` (mesh), ``{name}.stl`` and ``{name}_points.ply`` there.

    Returns
    -------
    WorkspaceGeometry
    """
    V, T = workspace_mesh(ws, robot, steps)
    pts = workspace_point_cloud(ws)
    # closed and consistently oriented (open3d's is_watertight adds an O(T^2)-slow
    # self-intersection test that flags the slivers next to grid nodes: not used)
    watertight = mesh_is_closed(T)
    files = {}
    if out_dir is not None:
        out = Path(out_dir)
        out.mkdir(parents=True, exist_ok=True)
        files["mesh_ply"] = export_mesh(out / f"{name}.ply", V, T)
        files["mesh_stl"] = export_mesh(out / f"{name}.stl", V, T)
        files["points_ply"] = export_point_cloud(out / f"{name}_points.ply", pts)
    return WorkspaceGeometry(vertices=V, triangles=T, points=pts, mesh_volume=mesh_volume(V, T),
                             voxel_volume=ws.volume_voxels, refined_volume=ws.volume,
                             watertight=watertight, files=files)


# --- declarations (workbench.analysis.contract) -------------------------------------------
def declare_geometry(result: WorkspaceGeometry, settings=None):
    """Scalars of a :class:`WorkspaceGeometry` (its mesh goes to PLY/STL files, not arrays)."""
    from workbench.analysis.contract import Declared, Scalar

    return Declared(scalars=(
        Scalar("mesh_volume", "m^3", "volume of the surface mesh (divergence theorem)"),
        Scalar("voxel_volume", "m^3", "volume from the voxel count"),
        Scalar("refined_volume", "m^3", "refined volume (workspace analysis)"),
        Scalar("mesh_vs_voxels", "1", "mesh / voxel volume − 1"),
        Scalar("mesh_vs_refined", "1", "mesh / refined volume − 1"),
        Scalar("vertices", "1", "mesh vertices"),
        Scalar("triangles", "1", "mesh triangles"),
    ))
