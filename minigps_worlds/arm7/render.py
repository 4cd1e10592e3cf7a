"""Offscreen pictures of the arm: one frame, a filmstrip, an animation (MuJoCo's renderer).

Headless Linux uses EGL (``MUJOCO_GL=egl``, set by this package before MuJoCo is imported when
there is no display); with a display the default backend works. Every function opens one
``mujoco.Renderer`` and closes it before returning (an unclosed one prints an error at exit,
which would land in a notebook's stderr). States are drawn with the env's current fixture pose
(that of its last ``reset``), so draw a rollout before starting the next one.

Views: ``"closeup"`` (the fixture and the object, ~35 cm across) and ``"scene"`` (the whole arm).
"""
import numpy as np

from . import _gl  # noqa: F401
import mujoco

VIEWS = {"closeup": dict(distance=0.26, azimuth=145.0, elevation=-22.0, up=0.05),
         "scene": dict(distance=1.75, azimuth=150.0, elevation=-22.0, up=0.25)}


def _camera(env, view):
    if view not in VIEWS:
        raise ValueError(f"view must be one of {sorted(VIEWS)}, got {view!r}")
    v = VIEWS[view]
    cam = mujoco.MjvCamera()
    pos = env.data.mocap_pos[0]
    if view == "scene":
        cam.lookat[:] = (0.5 * pos[0], 0.5 * pos[1], pos[2] + v["up"])
    else:
        cam.lookat[:] = (pos[0], pos[1], pos[2] + v["up"])
    cam.distance, cam.azimuth, cam.elevation = v["distance"], v["azimuth"], v["elevation"]
    return cam


def images(env, X, view="closeup", width=320, height=240):
    """Render states X (n, dX) (or one x (dX,)) of ``env``'s current episode: (n, height, width, 3) uint8."""
    X = np.atleast_2d(np.asarray(X, dtype=float))
    if X.shape[1] != env.dX:
        raise ValueError(f"X must have {env.dX} columns (env.dX), got shape {X.shape}")
    data = mujoco.MjData(env.model)
    data.mocap_pos[:], data.mocap_quat[:] = env.data.mocap_pos, env.data.mocap_quat
    data.qpos[:] = env.data.qpos  # free or sprung fixture bodies as they are now (hidden from x)
    cam = _camera(env, view)
    out = np.empty((len(X), height, width, 3), np.uint8)
    renderer = mujoco.Renderer(env.model, height, width)
    try:
        for i, x in enumerate(X):
            data.qpos[env.kin.qadr] = x[env.index["q"]]
            mujoco.mj_forward(env.model, data)
            renderer.update_scene(data, camera=cam)
            out[i] = renderer.render()
    finally:
        renderer.close()
    return out


def frame(env, x=None, view="closeup", width=320, height=240):
    """One picture (height, width, 3) uint8 of state x (dX,) (default: the env's state now)."""
    return images(env, env.state() if x is None else x, view, width, height)[0]


def filmstrip(env, X, n=6, view="closeup", width=240, height=180, ax=None, title=None):
    """n evenly spaced frames of a recorded rollout X (T, dX) side by side; returns the axes."""
    import matplotlib.pyplot as plt

    X = np.asarray(X, dtype=float)
    ts = np.linspace(0, len(X) - 1, n).round().astype(int)
    imgs = images(env, X[ts], view, width, height)
    if ax is None:
        _, ax = plt.subplots(1, n, figsize=(2.0 * n, 1.6))
    ax = np.atleast_1d(ax)
    for a, img, t in zip(ax, imgs, ts):
        a.imshow(img)
        a.set_title(f"t = {t * env.dt:.1f} s", fontsize=8)
        a.axis("off")
    if title:
        ax[0].figure.suptitle(title, fontsize=9)
    return ax


def animate(env, X, every=4, view="closeup", width=240, height=180, interval=None):
    """A matplotlib FuncAnimation of X (T, dX), every ``every``-th state (show it with .to_jshtml())."""
    import matplotlib.pyplot as plt
    from matplotlib.animation import FuncAnimation

    X = np.asarray(X, dtype=float)[::every]
    imgs = images(env, X, view, width, height)
    fig, ax = plt.subplots(figsize=(width / 80, height / 80), dpi=80)
    ax.axis("off")
    fig.subplots_adjust(0, 0, 1, 1)
    im = ax.imshow(imgs[0])

    def show(i):
        im.set_data(imgs[i])
        return (im,)

    anim = FuncAnimation(fig, show, frames=len(imgs), interval=interval or 1000 * env.dt * every, blit=True)
    plt.close(fig)
    return anim
