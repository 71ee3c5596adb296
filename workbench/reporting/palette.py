"""The robots' colours, one per robot in study order, shared by every figure of the report,
the interactive figures, the tables and the desktop workbench (a module without plotting code:
the parts that only need the colours do not import it).

The first colours are matplotlib's tab10 in its order without its red and its cyan (red stays
free for warnings and failed checks, cyan for the desktop's way out of a singularity): blue,
orange, green, purple, brown, pink, grey, olive. Beyond those, for any number of robots, each
next colour is the one farthest in CIELAB (the smallest colour difference ΔE*ab to every colour
before it and to the reserved ones as large as it can be: the greedy step of Glasbey et al.,
"Colour displays for categorical images", 2007) among the sRGB colours of a 26-level grid
that read on white: lightness 35-70 and chroma 30-75, as saturated as tab10's.
"""

from __future__ import annotations

from functools import lru_cache

import numpy as np

#: the first robot colours (tab10 without red and cyan)
ROBOT_COLOURS = ("#1f77b4", "#ff7f0e", "#2ca02c", "#9467bd", "#8c564b", "#e377c2", "#7f7f7f",
                 "#bcbd22")

#: colours that mean something else: the report's failed-check red and tab10's red, the
#: desktop's limit red, near-limit magenta and way-out cyan; robots keep away from them
RESERVED = ("#b3261e", "#d62728", "#e61a1a", "#d900d9", "#00a6b3")

#: the extension's candidates: lightness and chroma bounds (CIELAB, D65)
LIGHTNESS = (35.0, 70.0)
CHROMA = (30.0, 75.0)


def hex_rgb(colour: str) -> tuple[float, float, float]:
    """``"#rrggbb"`` as sRGB in [0, 1]."""
    c = colour.lstrip("#")
    return tuple(int(c[k:k + 2], 16) / 255.0 for k in (0, 2, 4))


def rgb_hex(rgb) -> str:
    """sRGB in [0, 1] as ``"#rrggbb"``."""
    return "#" + "".join(f"{int(round(255 * min(1.0, max(0.0, float(v))))):02x}" for v in rgb)


def srgb_to_lab(rgb) -> np.ndarray:
    """CIELAB (D65 white) of sRGB colours.

    Parameters
    ----------
    rgb : array-like, shape (..., 3)
        sRGB components in [0, 1].

    Returns
    -------
    lab : ndarray, shape (..., 3)
        L* in [0, 100], a*, b*.
    """
    c = np.asarray(rgb, dtype=float)
    lin = np.where(c <= 0.04045, c / 12.92, ((c + 0.055) / 1.055) ** 2.4)
    M = np.array([[0.4124564, 0.3575761, 0.1804375],
                  [0.2126729, 0.7151522, 0.0721750],
                  [0.0193339, 0.1191920, 0.9503041]])
    xyz = lin @ M.T / np.array([0.95047, 1.0, 1.08883])
    d = 6.0 / 29.0
    f = np.where(xyz > d ** 3, np.cbrt(xyz), xyz / (3 * d * d) + 4.0 / 29.0)
    return np.stack([116.0 * f[..., 1] - 16.0, 500.0 * (f[..., 0] - f[..., 1]),
                     200.0 * (f[..., 1] - f[..., 2])], axis=-1)


def delta_e(c1: str, c2: str) -> float:
    """CIE76 colour difference ΔE*ab of two ``"#rrggbb"`` colours."""
    return float(np.linalg.norm(srgb_to_lab(hex_rgb(c1)) - srgb_to_lab(hex_rgb(c2))))


@lru_cache(maxsize=None)
def _candidates():
    g = np.linspace(0.0, 1.0, 26)
    rgb = np.stack(np.meshgrid(g, g, g, indexing="ij"), axis=-1).reshape(-1, 3)
    lab = srgb_to_lab(rgb)
    chroma = np.hypot(lab[:, 1], lab[:, 2])
    keep = ((lab[:, 0] >= LIGHTNESS[0]) & (lab[:, 0] <= LIGHTNESS[1])
            & (chroma >= CHROMA[0]) & (chroma <= CHROMA[1]))
    return rgb[keep], lab[keep]


_EXTENDED: list[str] = []


def robot_colours(n: int) -> tuple[str, ...]:
    """The colours of the first ``n`` robots of a study (``"#rrggbb"``), all different."""
    n = int(n)
    if n <= len(ROBOT_COLOURS):
        return ROBOT_COLOURS[:max(n, 0)]
    if len(ROBOT_COLOURS) + len(_EXTENDED) < n:
        rgb, lab = _candidates()
        fixed = srgb_to_lab([hex_rgb(c) for c in ROBOT_COLOURS + RESERVED + tuple(_EXTENDED)])
        d = np.min(np.linalg.norm(lab[:, None, :] - fixed[None, :, :], axis=-1), axis=1)
        while len(ROBOT_COLOURS) + len(_EXTENDED) < n:
            i = int(np.argmax(d))
            _EXTENDED.append(rgb_hex(rgb[i]))
            d = np.minimum(d, np.linalg.norm(lab - lab[i], axis=1))
    return ROBOT_COLOURS + tuple(_EXTENDED[:n - len(ROBOT_COLOURS)])


def robot_colour(index: int) -> str:
    """The colour of the robot at position ``index`` of the study (any index)."""
    return robot_colours(int(index) + 1)[int(index)]
