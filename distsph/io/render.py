"""A PNG of one snapshot: particles in the x-z plane coloured by speed |velocity| [m/s].

The snapshot comes from ``RUN_DIR/vtk/run.pvd`` (the ``.pvtu`` read with pyvista) or,
failing that, from ``RUN_DIR/run.h5``; run.h5's where it holds a time nearer the one asked
(a run restarted with ``output.vtk = false``). Rendering uses off-screen pyvista/VTK when a
probe in a subprocess shows that VTK can render here (VTK segfaults without EGL or
OSMesa libraries, so it is never tried in-process first), else a matplotlib scatter.
``DISTSPH_RENDER=matplotlib`` (or ``vtk``) forces one path; ``auto`` is the default.

A long thin channel is drawn with a vertical exaggeration that keeps the picture at
most ``MAX_ASPECT`` times wider than high; the title says when it is used.
"""

from __future__ import annotations

import logging
import math
import os
import subprocess
import sys
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..schema import ConfigError  # exit 2 from the CLI
from .hdf5 import open_unlocked, snapshot_group
from .layout import folder_problem, make_folder, run_dir_problem
from .vtk import missing_pieces, read_pvd

logger = logging.getLogger(__name__)

MAX_ASPECT = 8.0          # widest drawn width / height
_BAR = dict(position_x=0.25, position_y=0.02, width=0.5, height=0.12)  # VTK colour bar, window fractions
WIDTH_PX = 1800           # picture width [pixels]
_PROBE = """
import pyvista
plotter = pyvista.Plotter(off_screen=True, window_size=(64, 64))
plotter.add_mesh(pyvista.Sphere())
image = plotter.screenshot(return_img=True)
assert image is not None and image.size > 0
print("render-ok", plotter.render_window.GetClassName())
"""
_EGL = {"VTK_DEFAULT_OPENGL_WINDOW": "vtkEGLRenderWindow"}
_OSMESA = {"VTK_DEFAULT_OPENGL_WINDOW": "vtkOSOpenGLRenderWindow"}
_probe_cache: dict[str, dict | None] = {}


@dataclass
class Snapshot:
    """One output time: time [s], position (n, 3) [m], velocity (n, 3) [m/s], source."""

    time: float
    position: np.ndarray
    velocity: np.ndarray
    source: str


def _nearest(times: np.ndarray, time: float | None, warn: bool = True) -> int:
    """The snapshot nearest ``time`` [s] (None: the last); a time outside the snapshots' span is warned of
    (``warn``)."""
    if len(times) == 0:
        raise ValueError("no output times")
    if time is None:
        return int(np.argmax(times))
    i = int(np.argmin(np.abs(times - time)))
    if warn:
        _warn_outside(times, time, times[i])
    return i


def _warn_outside(times: np.ndarray, time: float, drawn: float) -> None:
    """Warn where ``time`` [s] lies more than one output gap outside the snapshot ``times``."""
    gap = np.max(np.diff(np.sort(times))) if len(times) > 1 else 0.0
    if not times.min() - gap <= time <= times.max() + gap:
        logger.warning("render: time %g s lies outside the snapshots (t = %g to %g s); drawing t = %g s",
                       time, times.min(), times.max(), drawn)


def _from_pvd(run_dir: Path, time: float | None) -> tuple[Snapshot, np.ndarray]:
    """The VTK snapshot nearest ``time`` and the series' times [s] (not warned of: the caller may take
    run.h5's instead)."""
    import pyvista

    entries = read_pvd(run_dir / "vtk" / "run.pvd")
    times = np.array([t for t, _ in entries])
    chosen, name = entries[_nearest(times, time, warn=False)]
    if name.endswith(".pvtu") and (gone := missing_pieces(run_dir / "vtk" / name)):
        raise FileNotFoundError(f"vtk/{name} lacks its piece{'s' if len(gone) > 1 else ''} {', '.join(gone[:3])}"
                                + (f" and {len(gone) - 3} more" if len(gone) > 3 else ""))
    mesh = pyvista.read(run_dir / "vtk" / name)
    n = mesh.n_points
    velocity = mesh.point_data["velocity"] if n else np.zeros((0, 3))
    return Snapshot(chosen, np.asarray(mesh.points).reshape(n, 3),
                    np.asarray(velocity).reshape(n, 3), f"vtk/{name}"), times


def _from_h5(run_dir: Path, time: float | None, vtk_error: Exception | None) -> Snapshot:
    """run.h5's snapshot nearest ``time``; ``vtk_error``: why vtk/ could not be read (None: it has no series)."""
    vtk = (f"the VTK snapshots could not be read ({vtk_error!r})" if vtk_error is not None
           else "the run wrote no VTK series (vtk/run.pvd; output.vtk = false?)")
    if not (run_dir / "run.h5").is_file():
        raise ConfigError(f"render {run_dir}: no run.h5, and {vtk}")
    with open_unlocked(run_dir / "run.h5", "r") as f:
        if "snapshots/times" not in f or not f["snapshots/times"].shape[0]:
            raise ConfigError(f"render {run_dir}: no particle snapshot in run.h5 (an SGN reference, or "
                              f"output.interval = 0?), and {vtk}")
        try:
            return _h5_snapshot(f, _nearest(f["snapshots/times"][:], time), run_dir)
        except ConfigError as exc:
            raise ConfigError(f"render {run_dir}: {exc}, and {vtk}") from None


def _h5_snapshot(f, i: int, run_dir: Path) -> Snapshot:
    """Snapshot ``i`` (in the order of /snapshots/times) of ``run_dir``'s open run.h5."""
    step = int(f["snapshots/steps"][i])
    group = snapshot_group(f, step, run_dir)
    return Snapshot(float(f["snapshots/times"][i]), group["position"][()], group["velocity"][()],
                    f"run.h5:/snapshots/{step:08d}")


def _nearer_in_h5(run_dir: Path, time: float | None, vtk: Snapshot) -> tuple[Snapshot, np.ndarray] | None:
    """run.h5's snapshot and its times [s] where it is nearer ``time`` (None: the last) than the VTK
    one, else None.

    A run restarted with output.vtk = false, or whose VTK series was cut, keeps later snapshots in run.h5
    only; the VTK series alone would draw an older time."""
    if not (run_dir / "run.h5").is_file():
        return None
    with open_unlocked(run_dir / "run.h5", "r") as f:
        if "snapshots/times" not in f or not f["snapshots/times"].shape[0]:
            return None
        times = f["snapshots/times"][:]
        target = float(times.max()) if time is None else time
        i = int(np.argmin(np.abs(times - target)))
        if not abs(times[i] - target) < abs(vtk.time - target) - 1e-9:
            return None
        try:
            snap = _h5_snapshot(f, i, run_dir)
        except ConfigError as exc:  # run.h5 without its pieces: the VTK snapshot stands in
            logger.warning("render %s: run.h5's t = %g s is nearer, but %s; drawing vtk/'s t = %g s",
                           run_dir, times[i], exc, vtk.time)
            return None
        logger.info("render %s: run.h5 has t = %g s, nearer than vtk/'s last match (t = %g s)",
                    run_dir, times[i], vtk.time)
        return snap, times


def load_snapshot(run_dir: str | os.PathLike, *, time: float | None = None) -> Snapshot:
    """Return the snapshot nearest ``time`` [s] (default: the last), VTK first, then HDF5."""
    run_dir = Path(run_dir)
    if problem := run_dir_problem(run_dir, ("run.h5", "vtk/run.pvd")):
        raise ConfigError(f"render {problem}")
    if time is not None and not math.isfinite(time):
        raise ConfigError(f"render {run_dir}: --time must be a finite time [s], not {time}")
    if not (run_dir / "vtk" / "run.pvd").is_file():  # written without VTK (output.vtk = false): run.h5's
        return _from_h5(run_dir, time, None)
    try:
        snap, times = _from_pvd(run_dir, time)
    except Exception as exc:  # noqa: BLE001 - any unreadable VTK output: try run.h5
        # a vtk/run.pvd that cannot be read is damaged output the user should hear of, even where run.h5 draws
        if (run_dir / "run.h5").is_file():
            logger.warning("render %s: the VTK snapshots could not be read (%r); drawing from run.h5", run_dir, exc)
        return _from_h5(run_dir, time, exc)
    snap, times = _nearer_in_h5(run_dir, time, snap) or (snap, times)
    if time is not None:
        _warn_outside(times, time, snap.time)
    return snap


def vtk_render_env() -> dict | None:
    """Return the environment additions with which VTK renders off-screen, or None.

    Probes once per process in subprocesses (a VTK crash cannot reach this process).
    """
    if "result" not in _probe_cache:
        _probe_cache["result"] = _probe_vtk()
    return _probe_cache["result"]


def _probe_vtk() -> dict | None:
    # Without a display, asking for EGL first spares VTK's X11 attempt and its warning.
    candidates = ({}, _EGL, _OSMESA) if os.environ.get("DISPLAY") else (_EGL, _OSMESA, {})
    for extra in candidates:
        try:
            done = subprocess.run([sys.executable, "-c", _PROBE], env={**os.environ, **extra},
                                  capture_output=True, text=True, timeout=120)
        except (OSError, subprocess.TimeoutExpired) as exc:
            logger.info("VTK render probe %s failed: %r", extra, exc)
            continue
        if done.returncode == 0 and "render-ok" in done.stdout:
            logger.info("VTK renders off-screen with %s", done.stdout.split()[-1])
            return extra
        logger.info("VTK render probe %s: exit code %d", extra, done.returncode)
    return None


def _layout(position: np.ndarray) -> tuple[float, float, float, float]:
    """Return (x span [m], z span [m], vertical exaggeration, marker size [m of x]).

    The marker is the particle spacing as drawn vertically (spacing x exaggeration): a channel drawn
    at vertical scale x8 puts its particle rows 8 spacings apart on the page, and markers one spacing
    wide drew them as faint separate lines (the 10 m solitary channels); this size makes the rows touch
    up to the renderers' largest marker (8 px, 6 pt), beyond which (a 20 m channel at dx 10 mm is drawn
    at about x25) they part again. A slab one particle wide is one layer however far its y has drifted
    (float32 moved the default case's to a span of 8e-6 m by t = 0.2 s, which a test against 1e-6 of
    the length took for several layers and drew as 1 px dots).
    """
    n = max(len(position), 1)
    spans = np.ptp(position, axis=0) if len(position) else np.ones(3)
    span_x, span_y, span_z = (max(float(s), 1e-9) for s in spans)
    exaggeration = max(1.0, span_x / (MAX_ASPECT * span_z))
    spacing = np.sqrt(span_x * span_z / n)  # one y layer (2D, or a slab one particle wide)
    if _y_layers(position[:, 1] if len(position) else np.zeros(1), spacing):  # they overlap in the view
        spacing = (span_x * span_y * span_z / n) ** (1 / 3)
    return span_x, span_z, exaggeration, spacing * exaggeration


def _y_layers(y: np.ndarray, spacing: float) -> bool:
    """Whether the particles stand in several y layers: a y span over half the x-z spacing, or (two layers
    of water filling little of its x-z box, whose spacing that box overstates) a gap in y over half the span
    and a tenth of that spacing. One layer's drift (micrometres: a few particles off the rest) is neither."""
    span = float(np.ptp(y))
    if span > 0.5 * spacing:
        return True
    gaps = np.diff(np.sort(y))
    return gaps.size > 0 and float(gaps.max()) > max(0.5 * span, 0.1 * spacing)


def _title(snap: Snapshot, exaggeration: float) -> str:
    text = f"t = {snap.time:.4f} s, {len(snap.position)} particles"
    return text + (f", vertical scale x{exaggeration:.3g}" if exaggeration > 1 else "")


def _speed_range(speed: np.ndarray) -> tuple[float, float]:
    """The colour scale [m/s]: from 0 (speed is never negative; the lowest speed drew a tick of 0.000915)
    to the highest, or to 1 where nothing moves."""
    top = float(np.max(speed)) if speed.size else 0.0
    return 0.0, top if top > 0 else 1.0


def _render_vtk(snap: Snapshot, out: Path, env: dict) -> None:
    os.environ.update(env)
    import pyvista

    span_x, span_z, exaggeration, marker = _layout(snap.position)
    drawn_aspect = span_x / (span_z * exaggeration)
    height = int(WIDTH_PX / drawn_aspect) + 260  # room for the title and colour bar
    cloud = pyvista.PolyData(snap.position * np.array([1.0, 1.0, exaggeration]))
    cloud["speed [m/s]"] = speed = np.linalg.norm(snap.velocity, axis=1)
    plotter = pyvista.Plotter(off_screen=True, window_size=(WIDTH_PX, height))
    plotter.set_background("white")
    point_px = float(np.clip(marker * WIDTH_PX / span_x, 1.0, 8.0))
    plotter.add_mesh(cloud, scalars="speed [m/s]", cmap="viridis", point_size=point_px,
                     clim=_speed_range(speed),
                     scalar_bar_args=dict(title="speed [m/s]", color="black", fmt="%.3g",
                                          title_font_size=16, label_font_size=14, **_BAR))
    bar = plotter.scalar_bar  # VTK draws a horizontal bar's title over its tick labels: the title goes left of it
    bar.SetTextPositionToPrecedeScalarBar()  # the tick labels under the bar
    bar.SetTitle("")
    middle = (_BAR["position_y"] + _BAR["height"] / 2) * height  # the bar's middle, pixels from the bottom
    plotter.add_text("speed [m/s]", position=(int(_BAR["position_x"] * WIDTH_PX) - 150, int(middle) - 8),
                     font_size=10, color="black")
    plotter.add_text(_title(snap, exaggeration), position="upper_edge", font_size=12,
                     color="black")
    plotter.view_xz()
    plotter.enable_parallel_projection()
    plotter.camera.parallel_scale = 0.55 * span_z * exaggeration * height / (height - 260)
    image = plotter.screenshot(return_img=True)  # saved here: pyvista takes only a lower-case .png
    plotter.close()
    from PIL import Image

    Image.fromarray(image).save(out, format="PNG")


def _render_matplotlib(snap: Snapshot, out: Path) -> None:
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.colors import Normalize
    from matplotlib.figure import Figure

    span_x, span_z, exaggeration, marker = _layout(snap.position)
    dpi, width_in = 150, WIDTH_PX / 150
    height_in = width_in * exaggeration * span_z / span_x + 1.6
    fig = Figure(figsize=(width_in, height_in), dpi=dpi, layout="constrained")
    FigureCanvasAgg(fig)
    ax = fig.add_subplot()
    marker_pt = np.clip(marker * width_in * 72 / span_x, 0.3, 6.0)
    speed = np.linalg.norm(snap.velocity, axis=1)
    scatter = ax.scatter(snap.position[:, 0], snap.position[:, 2], c=speed, s=marker_pt**2,
                         cmap="viridis", linewidths=0, norm=Normalize(*_speed_range(speed)))
    ax.set_aspect(exaggeration)
    ax.set(xlabel="x [m]", ylabel="z [m]", title=_title(snap, exaggeration))
    fig.colorbar(scatter, ax=ax, label="speed |velocity| [m/s]", orientation="horizontal",
                 fraction=0.08, aspect=50)
    fig.savefig(out, format="png")


IMAGE_SUFFIXES = (".jpg", ".jpeg", ".tif", ".tiff", ".bmp", ".gif", ".webp", ".svg", ".pdf", ".eps", ".ps")
"""Suffixes of other picture formats, which --out refuses; any other suffix (t1.5) is part of the name."""


def _out_path(out, run_dir: Path, time: float) -> Path:
    """The PNG file to write: ``out``, with .png added unless it ends so (any case); ``render_t<time>.png``
    in ``out`` where that is a folder or ends with a slash (in ``run_dir`` without ``out``). Another
    picture format's suffix is a ConfigError (exit 2): the picture is always a PNG."""
    name = f"render_t{time:.4f}.png"
    if out is None:
        return run_dir / name
    text = os.fspath(out)
    if Path(text).is_dir() or text.endswith(("/", os.sep)):
        return Path(text) / name
    suffix = Path(text).suffix.lower()
    if suffix in IMAGE_SUFFIXES:
        raise ConfigError(f"render --out {text}: the picture is a PNG; name a .png file or a folder")
    return Path(text if suffix == ".png" else text + ".png")


def render_png(run_dir: str | os.PathLike, *, time: float | None = None,
               out: str | os.PathLike | None = None) -> Path:
    """Write a PNG of the snapshot nearest ``time`` [s] (default: the last); return its path.

    Default path: ``RUN_DIR/render_t<time>.png``. Uses pyvista off-screen when it can
    render here, else matplotlib; never needs a display.
    """
    if out is not None and (problem := folder_problem(_out_path(out, Path(run_dir), 0.0).parent)):
        raise ConfigError(f"render --out {out}: {problem}")  # before the snapshot is read
    snap = load_snapshot(run_dir, time=time)
    out = _out_path(out, Path(run_dir), snap.time)
    make_folder(out.parent, "render")
    choice = os.environ.get("DISTSPH_RENDER", "auto").lower()
    env = vtk_render_env() if choice in ("auto", "vtk") and len(snap.position) else None
    used = "matplotlib"
    if env is not None:
        try:
            _render_vtk(snap, out, env)
            used = "pyvista/VTK"
        except Exception as exc:  # noqa: BLE001 - fall back to the plain picture
            logger.warning("VTK rendering failed (%r); using matplotlib", exc)
    if used == "matplotlib":
        _render_matplotlib(snap, out)
    logger.info("render_png: %s, t = %.6g s, from %s with %s", out, snap.time, snap.source, used)
    return out
