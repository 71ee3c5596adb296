"""``workbench serve``: a study's robots live in any browser, computed by the same Python model.

* :mod:`workbench.serve.world`: the scene (viser) and the per-client panels over the desktop
  workbench's Qt-free state (:mod:`workbench.gui.state`);
* :mod:`workbench.serve.gate`: the public server in front of viser (tokens, the page, every
  client message checked and rate-limited);
* :mod:`workbench.serve.messages`: what a client may send;
* :mod:`workbench.serve.commands`: the command line.

viser is imported only here (and only when serving); nothing here imports Qt.
"""
