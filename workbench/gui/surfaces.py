"""Surfaces drawn in the 3D view: the workspace boundary and the parallel singularity det A = 0.

Pure numpy over the analysis package (no Qt): the view runs these in a
:class:`workbench.gui.worker.Worker` thread, so they take ``progress`` and ``cancel`` callbacks
like the analyses do.

* :func:`workspace_surface`: :func:`workbench.analysis.workspace.run_workspace` on a coarse grid
  (no boundary refinement: the mesher refines its own vertices) and the closed triangle mesh of
  :func:`workbench.analysis.geometry3d.workspace_mesh` (marching tetrahedra, vertices moved onto
  the boundary by bisection on the reachability predicate).
* :func:`singularity_surface`: the same marching tetrahedra applied to ``{det A > 0}`` on a grid
  over the robot's search box, vertices refined by bisection on the sign of ``det A``; only the
  triangles on true sign changes are kept (``|det A|`` near 0 at their vertices), so the faces
  where ``{det A > 0}`` meets the border of the real-IGM domain or of the box are dropped: what
  remains is the zero level set of ``det A`` clipped to where the IGM is real.
"""

from __future__ import annotations

import numpy as np

from workbench.analysis.workspace import check_cancel

__all__ = ["workspace_surface", "singularity_surface", "surfaces"]


def _report(progress, f, msg):
    if progress is not None:
        progress(float(f), msg)


def workspace_surface(robot, step: float = 0.02, steps: int = 6, progress=None, cancel=None):
    """Closed surface mesh of the reachable workspace on a coarse grid.

    Parameters
    ----------
    robot : ParallelRobot
    step : float
        Grid step, m.
    steps : int
        Bisection steps of the vertices (to ``step / 2^steps``).

    Returns
    -------
    vertices : ndarray, shape (V, 3)
        m, robot frame (no display offset).
    triangles : ndarray of int, shape (T, 3)
        Outward oriented.
    """
    from workbench.analysis.geometry3d import workspace_mesh
    from workbench.analysis.workspace import WorkspaceSettings, run_workspace

    def sub(f, msg):
        _report(progress, 0.8 * f, f"{robot.name}: {msg}")

    ws = run_workspace(robot, WorkspaceSettings(step=step, refine=False), progress=sub,
                       cancel=cancel)
    check_cancel(cancel)
    _report(progress, 0.85, f"{robot.name}: workspace mesh")
    if not ws.reachable.any():
        return np.zeros((0, 3)), np.zeros((0, 3), int)
    V, T = workspace_mesh(ws, robot, steps=steps)
    _report(progress, 1.0, f"{robot.name}: workspace mesh done")
    return V, T


def _det_a(robot, P, cancel=None, chunk: int = 20000):
    from workbench.analysis.singularities import singularity_functions
    out = np.empty(len(P))
    for k in range(0, len(P), chunk):
        check_cancel(cancel)
        out[k:k + chunk] = singularity_functions(robot, P[k:k + chunk])[0]
    return out


def singularity_surface(robot, box=None, n: int = 40, steps: int = 12, rel_tol: float = 0.02,
                        progress=None, cancel=None):
    """Triangles of the parallel singularity surface ``det A = 0`` where the IGM is real.

    Parameters
    ----------
    robot : ParallelRobot
    box : ndarray, shape (3, 2), optional
        Region, m; the robot's workspace search box
        (:func:`workbench.analysis.workspace.default_box`) by default.
    n : int
        Grid nodes per side.
    steps : int
        Bisection steps on the sign of ``det A`` per vertex.
    rel_tol : float
        A triangle is kept when ``|det A|`` at each vertex is below ``rel_tol`` times the
        largest ``|det A|`` on the grid (vertices on a sign change are at about
        ``2^-steps`` of a cell from the root; those on the border of the real-IGM domain or
        of the box are not near a root).

    Returns
    -------
    vertices : ndarray, shape (V, 3)
    triangles : ndarray of int, shape (T, 3)
        An open surface (not oriented consistently with anything in particular).
    """
    from workbench.analysis.geometry3d import marching_tetrahedra
    from workbench.analysis.workspace import default_box

    _report(progress, 0.0, f"{robot.name}: singularity grid")
    box = np.asarray(box, float) if box is not None else default_box(robot)
    axes = [np.linspace(lo, hi, n) for lo, hi in box]
    P = np.stack(np.meshgrid(*axes, indexing="ij"), -1).reshape(-1, 3)
    dA = _det_a(robot, P, cancel)
    fin = np.isfinite(dA)
    if not fin.any():
        return np.zeros((0, 3)), np.zeros((0, 3), int)
    scale = float(np.max(np.abs(dA[fin])))
    inside = (fin & (dA > 0)).reshape(len(axes[0]), len(axes[1]), len(axes[2]))
    _report(progress, 0.5, f"{robot.name}: singularity surface")
    check_cancel(cancel)

    def positive(X):
        with np.errstate(invalid="ignore"):
            return _det_a(robot, X) > 0          # NaN (IGM not real) counts as outside

    V, T = marching_tetrahedra(inside, axes, positive, steps)
    check_cancel(cancel)
    if not len(T):
        return V, T
    near = np.abs(_det_a(robot, V)) < rel_tol * scale      # NaN -> False
    keep = near[T].all(axis=1)
    T = T[keep]
    used = np.unique(T)
    remap = np.full(len(V), -1)
    remap[used] = np.arange(len(used))
    _report(progress, 1.0, f"{robot.name}: singularity surface done")
    return V[used], remap[T]


def surfaces(robot, which=("workspace", "singularity"), progress=None, cancel=None) -> dict:
    """The requested surfaces of one robot: ``{name: (vertices, triangles)}`` (for a worker)."""
    fns = {"workspace": workspace_surface, "singularity": singularity_surface}
    out = {}
    for k, name in enumerate(which):
        def sub(f, msg, k=k):
            _report(progress, (k + f) / len(which), msg)
        out[name] = fns[name](robot, progress=sub, cancel=cancel)
    return out
