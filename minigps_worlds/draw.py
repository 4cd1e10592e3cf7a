"""Drawing the planar worlds with matplotlib, from live envs or recorded ``Frame`` s.

- ``draw(item, ax=None, view="zoom")``: one frame; item is a ``Frame``, an env (its current
  state), or a state vector x together with ``env=`` (drawn from forward kinematics of x's joint
  angles, with the env's current fixture).
- ``filmstrip(frames, n=6)``: a row of frames from a recorded rollout (``rollout(...)["frames"]``).
- ``animate(frames)``: a ``matplotlib.animation.FuncAnimation`` (optional; heavy in notebooks).

Colours: fixture grey, arm links dark blue, held object orange, object points coloured dots,
their nominal targets crosses of the same colour, the real (perturbed) targets rings; contact
points small red dots. World units are metres; axes are labelled in cm.
"""
import numpy as np

from minigps import validate

from .arm import rot
from .planar import Frame, InsertionEnv, Poly

POINT_COLORS = ("tab:green", "tab:purple", "tab:cyan")


def _frame_of(item, env=None):
    if isinstance(item, Frame):
        return item
    if isinstance(item, InsertionEnv):
        return item.frame()
    if env is None:
        raise TypeError("draw(x) needs env= to interpret a state vector (or pass a Frame or an env)")
    x = validate.array("x", item, (env.dX,))
    q = x[env.index["q"]]
    origins, theta = env.arm.frames(q)
    pts = env.arm.points(q, env.scene.points_local)
    return Frame(scene=env.scene, t=-1, origins=origins, theta=theta,
                 fixture_origin=env.target_actual.copy(), nominal_origin=env.target_nominal.copy(),
                 points=pts, targets_nominal=env.p_star, targets_actual=env.p_star_actual,
                 contacts=np.zeros((0, 2)))


def _patch(shape, R, o, **kw):
    from matplotlib.patches import Circle as MCircle, Polygon

    if isinstance(shape, Poly):
        return Polygon(o + shape.vertices @ R.T, closed=True, **kw)
    return MCircle(o + R @ shape.centre, shape.radius, **kw)


def draw(item, ax=None, view="zoom", env=None, title=None, legend=False):
    """Draw one frame of a world on ``ax`` (a new figure if None); returns ax.

    item: ``Frame`` | env | state x (dX,) with env=; view: "zoom" (the insertion region, 14 x 17 cm
    around the target) or "scene" (the whole arm).
    """
    import matplotlib.pyplot as plt

    f = _frame_of(item, env)
    sc = f.scene
    if ax is None:
        _, ax = plt.subplots(figsize=(4, 4))
    I = np.eye(2)
    for s in sc.fixture_shapes:
        ax.add_patch(_patch(s, I, f.fixture_origin, facecolor="0.75", edgecolor="0.35", lw=0.8, zorder=1))
    if np.any(f.fixture_origin != f.nominal_origin):  # the nominal fixture, as a ghost outline
        for s in sc.fixture_shapes:
            ax.add_patch(_patch(s, I, f.nominal_origin, fill=False, edgecolor="0.55", lw=0.6, ls=":", zorder=1))
    o = f.origins
    ax.plot(o[:, 0], o[:, 1], "-", color="midnightblue", lw=4, solid_capstyle="round", zorder=3)
    ax.plot(o[:-1, 0], o[:-1, 1], "o", color="white", mec="midnightblue", ms=5, zorder=4)
    ax.plot(*o[0], "s", color="midnightblue", ms=9, zorder=4)
    R = rot(f.theta[-1])
    for s in sc.object_shapes:
        ax.add_patch(_patch(s, R, o[-2], facecolor="tab:orange", edgecolor="saddlebrown", lw=0.8, zorder=5))
    for i, (p, pn, pa) in enumerate(zip(f.points, f.targets_nominal, f.targets_actual)):
        c = POINT_COLORS[i % len(POINT_COLORS)]
        ax.plot(*pn, "x", color=c, ms=7, mew=1.5, zorder=6, label="nominal target" if i == 0 else None)
        if np.any(pa != pn):
            ax.plot(*pa, "o", mfc="none", mec=c, ms=7, zorder=6, label="real target" if i == 0 else None)
        ax.plot(*p, "o", color=c, ms=4, zorder=7, label="object point" if i == 0 else None)
    if len(f.contacts):
        ax.plot(f.contacts[:, 0], f.contacts[:, 1], ".", color="red", ms=4, zorder=8)
    ax.set_aspect("equal")
    if view == "zoom":
        c = f.nominal_origin
        ax.set_xlim(c[0] - 0.07, c[0] + 0.07)
        ax.set_ylim(c[1] - 0.02, c[1] + 0.15)
    elif view == "scene":
        pts = np.vstack([o, f.points, f.fixture_origin[None]])
        lo, hi = pts.min(0) - 0.08, pts.max(0) + 0.08
        ax.set_xlim(lo[0], hi[0])
        ax.set_ylim(lo[1], hi[1])
    else:
        raise ValueError(f"view must be 'zoom' or 'scene', got {view!r}")
    from matplotlib.ticker import FuncFormatter

    cm = FuncFormatter(lambda v, _: f"{round(100 * v, 2):g}")  # ticks in cm, 37.5 shown as 37.5
    ax.xaxis.set_major_formatter(cm)
    ax.yaxis.set_major_formatter(cm)
    ax.set_xlabel("x (cm)")
    ax.set_ylabel("y (cm)")
    if title is not None:
        ax.set_title(title)
    if legend:
        ax.legend(loc="upper right", fontsize=7)
    return ax


def filmstrip(frames, n=6, indices=None, view="zoom", dt=0.05, size=2.2, title=None):
    """A row of ``n`` frames (evenly spaced, first and last included) of a recorded rollout.

    frames: list of ``Frame`` (e.g. ``rollout(...)["frames"]``); indices: explicit frame indices
    instead of n; dt: s per frame, for the panel titles. Returns the matplotlib Figure.
    """
    import matplotlib.pyplot as plt

    if len(frames) == 0:
        raise ValueError("frames must not be empty")
    if indices is None:
        indices = np.unique(np.linspace(0, len(frames) - 1, validate.count("n", n, 1)).round().astype(int))
    elif not all(isinstance(i, (int, np.integer)) and -len(frames) <= i < len(frames) for i in indices):
        raise ValueError(f"indices must be ints indexing the {len(frames)} frames, got {indices!r}")
    fig, axes = plt.subplots(1, len(indices), figsize=(size * len(indices), size * 1.1), squeeze=False)
    for ax, i in zip(axes[0], indices):
        draw(frames[i], ax, view=view, title=f"t = {frames[i].t * dt:.2f} s")
        ax.set_xticks([])
        ax.set_yticks([])
        ax.set_xlabel("")
        ax.set_ylabel("")
    if title is not None:
        fig.suptitle(title)
    fig.tight_layout()
    return fig


def animate(frames, view="zoom", interval=50, size=4.0):
    """A ``FuncAnimation`` of the frames (``interval`` ms per frame); e.g. ``.to_jshtml()``."""
    import matplotlib.pyplot as plt
    from matplotlib.animation import FuncAnimation

    fig, ax = plt.subplots(figsize=(size, size))

    def update(i):
        ax.clear()
        draw(frames[i], ax, view=view, title=f"step {frames[i].t}")
        return ()

    anim = FuncAnimation(fig, update, frames=len(frames), interval=interval, blit=False)
    plt.close(fig)
    return anim
