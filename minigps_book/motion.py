"""Motion in the notebooks: small, reproducible rollout animations and contact-phase filmstrips.

Kept apart from ``minigps_worlds.draw`` (whose source the stored 2D studies hash), built on its
``draw`` and ``filmstrip``.

- ``animate(frames, ...)``: an ``Animation``, shown in a notebook as matplotlib's JavaScript
  player (``FuncAnimation.to_jshtml``): few frames, a small figure at a low dpi, PNG or JPEG
  frames, and a byte budget it refuses to exceed (a notebook must stay under 5 MB). Its HTML is a
  function of the drawn pixels only: matplotlib's random element id is replaced by a hash of the
  frames, so the same rollout drawn on the same machine gives the same bytes. Across machines the
  pixels of a rollout through contact may differ, so mark the cell ``# NBVAL_IGNORE_OUTPUT`` and
  assert the size in the cell (``anim.nbytes``).
- ``contact_phase(frames)``: the span of frame indices where the held object touches the fixture
  (the first to the last frame with a contact), or where the motion happens if it never does.
- ``contact_indices(frames, n)``: ``n`` frame indices that sample that span densely, with the
  first frame and the frame where the motion settles, never two frames that look the same.
- ``motion_indices(frames, step)``: the frames an animation shows: every ``step``-th one, every
  one in the contact phase, and none of the still tail after the motion settles.
- ``contact_filmstrip(frames, n)``: ``minigps_worlds.filmstrip`` at those indices.
- ``settle_index(frames)``: the first frame after which no object point moves more than ``tol``.

frames: a list of ``minigps_worlds.Frame`` (``rollout(...)["frames"]``, one per step of 0.05 s),
or, for ``animate``, any sequence with a ``draw_fn(item, ax)`` that draws one item.
"""
import base64
import hashlib
import re

import numpy as np

from minigps import validate

__all__ = ["Animation", "animate", "contact_filmstrip", "contact_indices", "contact_phase", "motion_indices",
           "settle_index"]

DT = 0.05          # s per step of the planar worlds (minigps_worlds.planar)
MB = 1024 * 1024


class Animation:
    """An animation's HTML (``html``: str) with its size (``nbytes``) and frame count (``n_frames``).

    Shown in a notebook as the player (``_repr_html_``); its text form says what it is, without
    a memory address.
    """

    def __init__(self, html, n_frames, frame_format):
        self.html = html
        self.n_frames = n_frames
        self.frame_format = frame_format
        self.nbytes = len(html.encode())

    def _repr_html_(self):
        return self.html

    def __repr__(self):
        return f"Animation({self.n_frames} {self.frame_format} frames, {self.nbytes / 1024:.0f} KB)"


def _deterministic_ids(html):
    """Replace matplotlib's uuid4 element id with one made from the frames' bytes."""
    ids = set(re.findall(r"_anim_img([0-9a-f]{32})", html))
    if len(ids) != 1:
        raise RuntimeError(f"expected one animation id in matplotlib's jshtml, found {len(ids)}")
    old = ids.pop()
    new = hashlib.sha256(html.replace(old, "").encode()).hexdigest()[:32]
    return html.replace(old, new)


def _frame_of(item):
    return getattr(item, "t", None)


def animate(frames, indices=None, draw_fn=None, view="zoom", size=3.0, dpi=60, interval=100,
            frame_format="png", max_bytes=1.5 * MB, title=None, mode="once", ticks=False):
    """An ``Animation`` of ``frames[i]`` for i in ``indices`` (default: every frame).

    frames: sequence of ``Frame`` (drawn with ``minigps_worlds.draw``) or of anything ``draw_fn(item,
    ax)`` draws; view: "zoom" | "scene" (for Frames); size: figure side in inches; dpi: pixels per
    inch (3 in at 60 dpi is 180 x 180 pixels); interval: ms per shown frame; frame_format: "png"
    (line drawings: smallest) or "jpeg"; max_bytes: the budget of the whole HTML, a ValueError
    beyond it (with the size, and what to lower); title: str, or a function of the item; mode:
    the player's end mode, "once" | "loop" | "reflect"; ticks: keep the axes' ticks (off by default:
    drawing them costs more than the scene).
    """
    import matplotlib.pyplot as plt
    from matplotlib.animation import FuncAnimation

    frames = list(frames)
    if len(frames) == 0:
        raise ValueError("frames must not be empty")
    if indices is None:
        indices = range(len(frames))
    indices = [int(validate.index("indices", i, len(frames))) for i in indices]
    if len(indices) == 0:
        raise ValueError("indices must not be empty")
    validate.positive("size", size)
    validate.positive("dpi", dpi)
    validate.positive("interval", interval)
    validate.positive("max_bytes", max_bytes)
    if frame_format not in ("png", "jpeg"):
        raise ValueError(f"frame_format must be 'png' or 'jpeg', got {frame_format!r}")
    if mode not in ("once", "loop", "reflect"):
        raise ValueError(f"mode must be 'once', 'loop' or 'reflect', got {mode!r}")
    if draw_fn is None:
        from minigps_worlds.draw import draw

        def draw_fn(item, ax):
            draw(item, ax, view=view)

    def label(item):
        if callable(title):
            return title(item)
        t = _frame_of(item)
        head = f"{title}: " if title else ""
        return head + (f"t = {t * DT:.2f} s" if t is not None and t >= 0 else "")

    with plt.rc_context({"savefig.dpi": dpi, "figure.dpi": dpi, "animation.frame_format": frame_format,
                         "animation.embed_limit": 4 * max_bytes / MB + 1}):
        fig, ax = plt.subplots(figsize=(size, size))

        def update(k):
            ax.clear()
            draw_fn(frames[indices[k]], ax)
            if not ticks:
                ax.set(xticks=[], yticks=[], xlabel="", ylabel="")
            ax.set_title(label(frames[indices[k]]), fontsize=9)
            return ()

        update(0)
        fig.tight_layout()
        anim = FuncAnimation(fig, update, frames=len(indices), interval=interval, blit=False, repeat=False)
        fig.canvas.draw_idle = lambda *args, **kwargs: None    # each frame is drawn once, by savefig
        html = anim.to_jshtml(default_mode=mode)
        plt.close(fig)
    out = Animation(_deterministic_ids(html), len(indices), frame_format)
    if out.nbytes > max_bytes:
        raise ValueError(f"the animation takes {out.nbytes / MB:.2f} MB, over max_bytes = {max_bytes / MB:.2f} MB: "
                         "use fewer frames (indices), a lower dpi or a smaller size")
    return out


def _points(frames):
    """(len(frames), P, 2) object points."""
    if len(frames) == 0:
        raise ValueError("frames must not be empty")
    return np.stack([np.asarray(f.points, dtype=float) for f in frames])


def settle_index(frames, tol=1e-3):
    """The first frame index from which on no object point moves more than ``tol`` m in total.

    A rollout that ends at rest repeats its last picture from there; 0 if nothing ever moves.
    """
    validate.positive("tol", tol)
    p = _points(frames)
    away = np.abs(p - p[-1]).max(axis=(1, 2)) > tol       # frames still away from the final pose
    moving = np.nonzero(away)[0]
    return int(moving[-1] + 1) if moving.size else 0


def contact_phase(frames, tol=1e-3):
    """(first, last): the frame indices of the first and last contact of the object with the fixture.

    Without any contact, the span of the motion instead: (0, settle_index(frames, tol)).
    """
    touching = np.nonzero([len(f.contacts) > 0 for f in frames])[0]
    if touching.size == 0:
        return 0, settle_index(frames, tol)
    return int(touching[0]), int(touching[-1])


def contact_indices(frames, n=8, lead=2, tol=1e-3):
    """At most ``n`` increasing frame indices, most of them in the contact phase.

    The first frame; about a quarter of the rest spread over the approach; the others spread
    evenly from ``lead`` frames before the first contact to the last contact or the frame where the
    motion settles, whichever is earlier (a peg pressed against the bottom of its slot touches it
    to the end, but the picture no longer changes), always ending at that frame. When the contact
    phase has fewer frames than its share, every one of them is taken and the approach gets the
    rest. A frame whose object points lie within ``tol`` m of the previously chosen frame's is
    dropped, so no picture repeats (fewer than ``n`` indices then).
    """
    n = validate.count("n", n, 2)
    lead = validate.count("lead", lead, 0)
    a, b = contact_phase(frames, tol)
    end = max(min(b, settle_index(frames, tol)), min(a + 1, len(frames) - 1))
    if not any(len(f.contacts) for f in frames):       # no contact: spread over the motion
        return _distinct(frames, np.linspace(0, end, n), tol)
    start = min(max(a - lead, 1), end)
    span = end - start + 1
    n_contact = min(span, max(n - 1 - max(1, (n - 1) // 4), 1))
    n_approach = min(n - 1 - n_contact, start - 1)
    approach = np.linspace(0, start, n_approach + 2)[1:-1] if n_approach > 0 else []
    contact = np.linspace(start, end, n_contact) if n_contact > 1 else [end]
    return _distinct(frames, np.concatenate([approach, contact]), tol)


def _distinct(frames, indices, tol):
    """0, then the rounded ``indices`` in order, each kept if its points moved over ``tol`` from the last kept."""
    p = _points(frames)
    chosen = [0]
    for i in np.unique(np.round(indices).astype(int)):
        if i > chosen[-1] and np.abs(p[i] - p[chosen[-1]]).max() > tol:
            chosen.append(int(i))
    return chosen


def motion_indices(frames, step=2, hold=2, tol=1e-3):
    """Frame indices for an animation: every ``step``-th frame outside the contact phase, every
    frame inside it (the motion slows down where it matters), ending ``hold`` frames after the
    motion settles instead of repeating the final picture to the end of the episode.
    """
    step = validate.count("step", step, 1)
    hold = validate.count("hold", hold, 0)
    a, b = contact_phase(frames, tol)
    last = min(settle_index(frames, tol) + hold, len(frames) - 1)
    touching = any(len(f.contacts) for f in frames)
    keep = [i for i in range(last + 1) if i % step == 0 or (touching and a <= i <= b) or i == last]
    return keep


def contact_filmstrip(frames, n=8, lead=2, tol=1e-3, **kwargs):
    """``minigps_worlds.filmstrip`` at ``contact_indices(frames, n, lead, tol)``; returns the Figure.

    kwargs go to ``filmstrip`` (view, size, title).
    """
    from minigps_worlds.draw import filmstrip

    return filmstrip(frames, indices=contact_indices(frames, n, lead, tol), dt=DT, **kwargs)
