"""Desktop workbench (the only package that imports PySide6 and pyqtgraph).

Modules, model first:

* :mod:`workbench.gui.state`: Qt-free manipulation state (shared platform pose, clamping by
  bisection to the last reachable pose, pose status, picking math, drawing geometry);
* :mod:`workbench.gui.study_model`: Qt-free glue to :mod:`workbench.studies` (load, validate,
  save, build the robots);
* :mod:`workbench.gui.surfaces`: Qt-free meshes for the 3D view (workspace boundary, the
  parallel singularity surface det A = 0), computed in a worker thread;
* :mod:`workbench.gui.view3d`: the pyqtgraph.opengl view (or a label saying why 3D is off);
* :mod:`workbench.gui.panels`, :mod:`workbench.gui.study_panel`, :mod:`workbench.gui.plots`:
  status, jogging, log, the editable study tree, maps and trajectory tabs;
* :mod:`workbench.gui.worker`: QThread running ``fn(progress=, cancel=)``;
* :mod:`workbench.gui.app`: the main window and the ``workbench-gui`` launcher;
  :mod:`workbench.gui.commands`: ``workbench gui``; :mod:`workbench.gui.screenshots`.

Importing this package does not import Qt.
"""
