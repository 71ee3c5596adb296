"""The report's SVG plotting layer against matplotlib (ticks, colour tables, colour mapping),
scipy (the drawing's smoothing) and a PNG decoder; escaping and determinism of its output."""

from __future__ import annotations

import xml.etree.ElementTree as ET

import numpy as np
import pytest

from workbench.reporting import svgplot

SVG = "{http://www.w3.org/2000/svg}"


def test_ticks_are_matplotlibs_autolocator():
    from matplotlib.ticker import MaxNLocator

    rng = np.random.default_rng(3)
    for _ in range(400):
        a = rng.uniform(-1, 1) * 10.0 ** rng.integers(-11, 4)
        span = abs(a) * rng.uniform(0.01, 5) + 10.0 ** rng.integers(-11, 4) * rng.random()
        lo, hi = a, a + span
        nbins = int(rng.integers(1, 10))
        ref = MaxNLocator(nbins, steps=[1, 2, 2.5, 5, 10]).tick_values(lo, hi)
        ref = ref[(ref >= lo - 1e-10 * span) & (ref <= hi + 1e-10 * span)]
        got = svgplot.ticks(lo, hi, nbins)
        np.testing.assert_allclose(got, ref, rtol=1e-9, atol=1e-9 * span, err_msg=f"{lo} {hi}")


def test_tick_labels():
    assert svgplot.tick_labels(np.array([0.0, 2.5, 5.0, 7.5]))[0] == ["0.0", "2.5", "5.0", "7.5"]
    assert svgplot.tick_labels(np.array([-0.2, 0.0, 0.2]))[0] == ["\u22120.2", "0.0", "0.2"]
    labels, mult = svgplot.tick_labels(np.array([-2e-10, 0.0, 2e-10, 4e-10]))
    assert labels == ["\u22122", "0", "2", "4"] and mult == "\u00d710\u207b\u00b9\u2070"
    assert svgplot.tick_labels(np.array([100.0, 200.0]))[0] == ["100", "200"]


@pytest.mark.parametrize("name", ["viridis", "magma", "magma_r"])
def test_colour_tables_and_mapping_are_matplotlibs(name):
    import matplotlib
    from matplotlib.colors import Normalize

    cmap = matplotlib.colormaps[name]
    ref = (np.array([cmap(i)[:3] for i in range(256)]) * 255).astype(np.uint8)
    from workbench.reporting.colormaps import TABLES

    np.testing.assert_array_equal(TABLES[name], ref)
    v = np.random.default_rng(0).uniform(-0.5, 2.5, 2000)
    v[::97] = np.nan
    got = svgplot.colour_map(v, 0.2, 1.7, name)
    want = cmap(Normalize(0.2, 1.7)(np.ma.masked_invalid(v)), bytes=True)
    ok = np.isfinite(v)
    # exact on any CPU: the index is matplotlib's (v - vmin) / span * 256, floored, in the same
    # exactly rounded operations
    np.testing.assert_array_equal(got[ok], want[ok])
    assert (got[~ok] == 0).all()                                 # NaN: transparent


def _read_png(data: bytes):
    """An independent PNG reader, from the PNG specification and zlib alone (no imaging
    library): 8-bit RGB or RGBA, not interlaced, the five filter types. Returns the image
    (H, W, 3|4) uint8 and the set of filter types its rows used."""
    import struct
    import zlib

    assert data[:8] == b"\x89PNG\r\n\x1a\n"
    pos, idat, head = 8, b"", None
    while pos < len(data):
        n, kind = struct.unpack(">I4s", data[pos:pos + 8])
        body = data[pos + 8:pos + 8 + n]
        assert struct.unpack(">I", data[pos + 8 + n:pos + 12 + n])[0] == zlib.crc32(kind + body)
        if kind == b"IHDR":
            head = struct.unpack(">IIBBBBB", body)
        elif kind == b"IDAT":
            idat += body
        pos += 12 + n
    w, h, depth, ctype, _, _, interlace = head
    assert depth == 8 and ctype in (2, 6) and interlace == 0
    ch = 3 if ctype == 2 else 4
    raw, stride = zlib.decompress(idat), w * ch
    assert len(raw) == h * (stride + 1)
    prev, rows, filters = [0] * stride, [], set()
    for y in range(h):
        f, line = raw[y * (stride + 1)], raw[y * (stride + 1) + 1:(y + 1) * (stride + 1)]
        filters.add(f)
        cur = [0] * stride
        for x in range(stride):
            a = cur[x - ch] if x >= ch else 0
            b = prev[x]
            c = prev[x - ch] if x >= ch else 0
            if f == 0:
                pred = 0
            elif f == 1:
                pred = a
            elif f == 2:
                pred = b
            elif f == 3:
                pred = (a + b) // 2
            else:                                        # Paeth
                p = a + b - c
                pa, pb, pc = abs(p - a), abs(p - b), abs(p - c)
                pred = a if pa <= pb and pa <= pc else b if pb <= pc else c
            cur[x] = (line[x] + pred) & 0xFF
        rows.append(cur)
        prev = cur
    return np.array(rows, np.uint8).reshape(h, w, ch), filters


def test_png_decodes_to_the_image():
    """Pillow's PNG of an image, read by the specification's own unfiltering: the same pixels
    (random images, and a smooth one with a transparent disc, as the heat maps are)."""
    rng = np.random.default_rng(1)
    y, x = np.mgrid[:40, :56]
    smooth = np.stack([x * 4, y * 6, (x + y) * 2, np.where((x - 28) ** 2 + (y - 20) ** 2 < 300,
                                                            255, 0)], -1).astype(np.uint8)
    seen = set()
    for img in [rng.integers(0, 256, shape, dtype=np.uint8)
                for shape in ((7, 13, 4), (40, 3, 3), (1, 1, 4))] + [smooth, smooth[..., :3]]:
        back, filters = _read_png(svgplot.png_bytes(img))
        np.testing.assert_array_equal(back, img)
        seen |= filters
    assert len(seen) >= 2, seen                     # the reader's unfiltering was exercised
    with pytest.raises(ValueError):
        svgplot.png_bytes(np.zeros((3, 3, 2), np.uint8))


def test_drawing_smoothing_is_ndimages_gaussian_filter():
    from scipy import ndimage

    from workbench.reporting.figures_workspace import gaussian_smooth

    F = np.random.default_rng(2).random((17, 23, 11)) > 0.45
    np.testing.assert_allclose(gaussian_smooth(F), ndimage.gaussian_filter(
        F.astype(float), 0.7, mode="constant"), rtol=0, atol=1e-14)


def _figure(title):
    fig = svgplot.Figure(5.0, 3.0)
    (ax, ax2), = fig.grid(1, 2)
    t = np.linspace(0, 1, 50)
    ax.plot(t, np.sin(6 * t), color="#1f77b4", label=title)
    ax.scatter([0.5], [0.0], color="k", size=3, label="a point")
    ax.set_title(title, color="#ff7f0e")
    ax.legend()
    ax2.heat(np.arange(4.0), np.arange(3.0), np.arange(12.0).reshape(3, 4), 0, 11)
    ax2.contour(np.arange(4.0), np.arange(3.0), np.arange(12.0).reshape(3, 4), 5.5)
    fig.colorbar(0, 11, "viridis", title)
    fig.suptitle(title)
    return fig


def test_user_strings_are_escaped_and_ids_prefixed():
    evil = 'R<script>alert("x")</script> & co'
    a, b = _figure(evil).svg("fig-a"), _figure(evil).svg("fig-b")
    assert "<script" not in a and "&lt;script&gt;" in a
    root = ET.fromstring(a)
    texts = ["".join(t.itertext()) for t in root.iter(f"{SVG}text")]
    assert texts.count(evil) == 4                    # title, legend, colour bar, suptitle
    ids_a = {el.get("id") for el in root.iter() if el.get("id")}
    ids_b = {el.get("id") for el in ET.fromstring(b).iter() if el.get("id")}
    assert ids_a and all(i.startswith("fig-a-") for i in ids_a) and not ids_a & ids_b
    assert _figure(evil).svg("fig-a") == a           # the same figure, the same bytes


def test_equal_aspect_and_limits():
    fig = svgplot.Figure(6.0, 3.0)
    (ax,), = fig.grid(1, 1)
    ax.plot([0, 2], [0, 1])
    ax.set_xlim(0, 2)
    ax.set_ylim(0, 1)
    ax.set_aspect_equal()
    boxes, _, _ = fig._layout()
    (x0, y0, w, h), _, _ = boxes[ax]
    assert w == pytest.approx(2 * h, rel=1e-12)
    # 5 % margins around lines, none around images
    fig = svgplot.Figure(6.0, 3.0)
    (ax, ax2), = fig.grid(1, 2)
    ax.plot([1, 3], [10, 20])
    ax2.image(np.zeros((2, 2, 4), np.uint8), (0, 1, 0, 1))
    assert ax.limits() == (pytest.approx((0.9, 3.1)), pytest.approx((9.5, 20.5)))
    assert ax2.limits() == ((0.0, 1.0), (0.0, 1.0))


def test_surface_image_keeps_the_nearest_triangle_and_its_area():
    from workbench.reporting.view3d import surface_image

    xy = np.array([[2.0, 2.0], [30.0, 4.0], [6.0, 28.0], [0.0, 0.0], [32.0, 0.0], [0.0, 32.0]])
    depth = np.array([1.0, 1.0, 1.0, 5.0, 5.0, 5.0])             # the first triangle is nearer
    red, blue = (1.0, 0.0, 0.0), (0.0, 0.0, 1.0)
    for order in ([0, 1], [1, 0]):
        tris = np.array([[0, 1, 2], [3, 4, 5]])[order]
        cols = np.array([red, blue])[order]
        img = surface_image(xy, depth, tris, cols, 32, 32, opacity=1.0)
        assert tuple(img[10, 10]) == (255, 0, 0, 255)           # inside both: the near one
        assert tuple(img[2, 26]) == (0, 0, 255, 255)            # only the far one
        assert tuple(img[31, 31]) == (0, 0, 0, 0)               # neither
    # coverage of one triangle = its area (to the pixels along its edges), times the opacity
    img = surface_image(xy[:3], depth[:3], np.array([[0, 1, 2]]), np.array([red]), 32, 32,
                        opacity=0.5)
    area = 0.5 * abs((28.0 * 26.0) - (2.0 * 4.0))
    perimeter = sum(np.hypot(*(xy[(k + 1) % 3] - xy[k])) for k in range(3))
    cover = img[..., 3].sum() / (255 * 0.5)
    assert abs(cover - area) <= perimeter
    with pytest.raises(ValueError):
        surface_image(xy, depth, np.array([[0, 1, 2]]), np.array([red]), 0, 10)


def test_simplified_lines_stay_within_their_tolerance():
    rng = np.random.default_rng(4)
    t = np.linspace(0, 1, 601)
    for y in (200 * np.sin(7 * t), 50 * t ** 5, rng.normal(0, 1, 601).cumsum()):
        x = 400 * t
        idx = svgplot.simplify(x, y, 0.1)
        assert idx[0] == 0 and idx[-1] == 600 and len(idx) < 601
        # every point within 0.1 of the kept polyline's segment over it
        seg = np.searchsorted(idx, np.arange(601), side="right") - 1
        seg = np.minimum(seg, len(idx) - 2)
        a, b = idx[seg], idx[seg + 1]
        dx, dy = x[b] - x[a], y[b] - y[a]
        d = np.abs((x - x[a]) * dy - (y - y[a]) * dx) / np.hypot(dx, dy)
        assert d.max() <= 0.1 + 1e-9
    # NaN breaks a line in two
    d = svgplot._polyline(np.array([0.0, 1.0, np.nan, 3.0, 4.0]), np.zeros(5))
    assert d.count("M") == 2


def test_markers_one_path_each_kind():
    fig = svgplot.Figure(4.0, 3.0)
    (ax,), = fig.grid(1, 1)
    for k, marker in enumerate(svgplot._MARKERS):
        ax.scatter([0.0, 1.0, 2.0], [k, k, k], color="#123456", size=4.0, marker=marker,
                   label=marker)
    ax.legend()
    root = ET.fromstring(fig.svg("m"))
    paths = [p.get("d") for p in root.iter(f"{SVG}path") if p.get("stroke") == "#123456"
             or p.get("fill") == "#123456"]
    # per kind: the panel's path of three markers, then the legend's key of one
    counts = sorted(d.count("M") for d in paths)
    assert counts == sorted([3, 1, 3, 1, 6, 2, 3, 1]), counts
    with pytest.raises(ValueError, match="unknown marker"):
        ax.scatter([0], [0], marker="+")


def test_no_margin_past_an_image_edge():
    """As matplotlib: a rectangle drawn inside an image adds no margin; a line beyond it does."""
    fig = svgplot.Figure(6.0, 3.0)
    (ax, ax2), = fig.grid(1, 2)
    for a in (ax, ax2):
        a.image(np.zeros((2, 2, 4), np.uint8), (0, 10, 0, 10))
    ax.rect(2, 2, 5, 5)
    ax2.plot([5, 12], [5, 5])
    assert ax.limits() == ((0.0, 10.0), (0.0, 10.0))
    assert ax2.limits() == (pytest.approx((0.0, 12.6)), (0.0, 10.0))


def test_heat_map_needs_a_uniform_grid():
    fig = svgplot.Figure(3.0, 3.0)
    (ax,), = fig.grid(1, 1)
    with pytest.raises(ValueError, match="uniform grid"):
        ax.heat(np.array([0.0, 1.0, 3.0]), np.arange(2.0), np.zeros((2, 3)), 0, 1)
    ax.heat(np.arange(3.0), np.arange(2.0), np.zeros((2, 3)), 0, 1)
    assert ax.limits() == ((-0.5, 2.5), (-0.5, 1.5))          # cells centred on the nodes
