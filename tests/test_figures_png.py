"""The analysis figures' PNGs (distsph/analysis/figures.py): 256 colours, close to matplotlib's own, smaller."""

from io import BytesIO

import numpy as np
import pytest

from distsph.analysis import figures

Image = pytest.importorskip("PIL.Image")


def test_a_figure_is_written_with_256_colours_close_to_matplotlibs(tmp_path):
    fig, ax = figures._axes(6.0, 4.0)
    x = np.linspace(0.0, 10.0, 300)
    ax.pcolormesh(x, x[:200], np.sin(x[None, :] - x[:200, None]), cmap="RdBu_r")  # a Fig. 6-like field
    ax.plot(x, 0.5 * x, "k:")
    name = figures._save(fig, tmp_path / "f.png")
    buf = BytesIO()
    fig.savefig(buf, dpi=figures.DPI, format="png")
    with Image.open(tmp_path / name) as im:
        assert im.mode == "P" and len(im.getcolors(1 << 16)) <= 256
        got = np.asarray(im.convert("RGB"), dtype=int)
    with Image.open(BytesIO(buf.getvalue())) as ref_im:
        ref = np.asarray(ref_im.convert("RGB"), dtype=int)
    assert got.shape == ref.shape
    assert np.abs(got - ref).mean() < 0.5  # per channel, of 255
    assert (tmp_path / name).stat().st_size < 0.6 * len(buf.getvalue())
