"""The architecture diagram of the user guide, drawn by matplotlib as SVG at build time.

Three loops share the controller, plant and reference contracts: the plain-Python
``simulate`` loop (the reference implementation), the compiled kernels it hands over
to when both sides have one, and the real-time runner with its backends.
"""

from pathlib import Path

from matplotlib.figure import Figure
from matplotlib.patches import FancyBboxPatch

BLUE, GREEN, ORANGE, GREY = "#dbe9f6", "#dcefdc", "#fbe5cc", "#eeeeee"


def _box(ax, x, y, w, h, title, body="", color=GREY):
    ax.add_patch(
        FancyBboxPatch(
            (x, y), w, h, boxstyle="round,pad=0.4,rounding_size=1.2", fc=color, ec="#444444", lw=1
        )
    )
    ax.text(x + w / 2, y + h - 2.2, title, ha="center", va="top", fontsize=10.5, weight="bold")
    if body:
        ax.text(x + w / 2, y + h - 5.6, body, ha="center", va="top", fontsize=8.5, linespacing=1.35)


def _arrow(ax, start, end, label="", offset=(0.0, 0.0)):
    ax.annotate(
        "", xy=end, xytext=start, arrowprops={"arrowstyle": "-|>", "color": "#333333", "lw": 1.2}
    )
    if label:
        middle = ((start[0] + end[0]) / 2 + offset[0], (start[1] + end[1]) / 2 + offset[1])
        ax.text(*middle, label, ha="center", va="center", fontsize=8, style="italic")


def draw() -> Figure:
    """The diagram as a matplotlib figure (100 x 64 drawing units)."""
    fig = Figure(figsize=(10.5, 6.7))
    ax = fig.add_axes((0, 0, 1, 1))
    ax.set_xlim(0, 100)
    ax.set_ylim(0, 64)
    ax.axis("off")
    _box(
        ax,
        2,
        52,
        96,
        10,
        "The contracts every loop relies on",
        "controller:  u = step(y, r)  ·  reset()          plant:  dt  ·  reset(seed) -> y(0)  ·  "
        "step(u) -> y(k+1)\nreference:  r(t)  ·  window(k, dt, N) = y*(k+1..k+N)",
        BLUE,
    )
    _box(
        ax,
        2,
        32,
        28,
        14,
        "simulate(compiled=False)",
        "plain-Python loop\nthe readable reference\nany object of the contracts",
        GREEN,
    )
    _box(
        ax,
        36,
        32,
        28,
        14,
        "modelfree.kernels",
        "numba twins, one registration\nper class; simulate (default),\nbatch_simulate, fast",
        GREEN,
    )
    _box(
        ax,
        70,
        32,
        28,
        14,
        "realtime.run_loop",
        "fixed rate, absolute deadlines\ncompiled cycle or Python engine\n"
        "safe output on every exit",
        ORANGE,
    )
    for x in (16, 50, 84):
        _arrow(ax, (x, 51.4), (x, 46.6))
    _arrow(ax, (30.4, 39), (35.6, 39), "hands over,\nsame numbers", offset=(0, 3.8))
    _arrow(ax, (64.4, 39), (69.6, 39), "compiled\ncycle", offset=(0, 3.8))
    _box(
        ax,
        2,
        16,
        62,
        10,
        "Response",
        "t, r, y, u, phi, reset_fired  ·  engine: which loop ran and why  ·  to_pandas(), plot()",
        GREEN,
    )
    _arrow(ax, (16, 31.4), (16, 26.6))
    _arrow(ax, (50, 31.4), (50, 26.6))
    _box(ax, 2, 2, 28, 9, "studies", "sweep · tune · robustness\nlocal cores or Dask", GREY)
    _box(ax, 36, 2, 28, 9, "experiments", "cao2025 · wang2024\nreport.md, figures, tables", GREY)
    _arrow(ax, (16, 15.4), (16, 11.6))
    _arrow(ax, (50, 15.4), (50, 11.6))
    for i, (name, where) in enumerate(
        (("SimBackend", "in-process"), ("UDPBackend", "serve-plant"), ("DAQBackend", "NI-DAQmx"))
    ):
        x = 70.4 + i * 9.8
        _box(ax, x, 16, 7.6, 10, name.removesuffix("Backend"), f"Backend\n{where}", ORANGE)
    _arrow(ax, (84, 31.4), (84, 26.6), "read / write / hold", offset=(8.5, 0))
    ax.text(84, 14.2, "EmulatedPlant behind Sim and UDP", ha="center", fontsize=8, style="italic")
    _box(
        ax, 70, 2, 28, 9, "RunResult and log", "HDF5 · CSV · Parquet\nread_log -> DataFrame", ORANGE
    )
    _arrow(ax, (84, 13.0), (84, 11.6))
    return fig


def write(path: Path) -> None:
    """Save the diagram as SVG at ``path``."""
    draw().savefig(path, format="svg", metadata={"Date": None})
