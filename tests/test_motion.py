"""minigps_book.motion: the animation's frames, size budget and reproducibility; the contact-phase indices."""
import base64
import io
import re
from dataclasses import replace

import numpy as np
import pytest

pytest.importorskip("pymunk")
import matplotlib  # noqa: E402

matplotlib.use("Agg")

from minigps_book import motion  # noqa: E402
from minigps_worlds import KinematicBaseline, PegInSlot, RingOnPost, rollout  # noqa: E402


@pytest.fixture(scope="module")
def frames():
    env = PegInSlot()
    return rollout(env, KinematicBaseline(env, 0), 0, np.random.default_rng(0))["frames"]


def synthetic(n=60, touch=(20, 30), settle=35):
    """Frames whose object points move 1 cm per step until ``settle``, then rest; contacts in ``touch``."""
    env = RingOnPost()
    env.reset(0, np.random.default_rng(0))
    base = env.frame()
    out = []
    for t in range(n):
        shift = np.array([0.0, -0.01 * min(t, settle)])
        contacts = base.points[:1] if touch[0] <= t <= touch[1] else np.zeros((0, 2))
        out.append(replace(base, t=t, points=base.points + shift, contacts=contacts))
    return out


def embedded_images(html):
    """The frames the player embeds, decoded with PIL (an independent reader of the bytes)."""
    from PIL import Image

    blobs = re.findall(r'frames\[\d+\] = "data:image/(\w+);base64,([^"]*)"', html)
    return [(kind, Image.open(io.BytesIO(base64.b64decode(data.replace("\\\n", ""))))) for kind, data in blobs]


def test_animation_embeds_the_chosen_frames_at_the_chosen_pixel_size(frames):
    anim = motion.animate(frames, indices=[0, 10, 20, 37], size=2.0, dpi=50)
    images = embedded_images(anim.html)
    assert anim.n_frames == 4 and len(images) == 4
    assert all(kind == "png" and im.size == (100, 100) for kind, im in images)
    pixels = [np.asarray(im.convert("L"), dtype=float) for _, im in images]
    assert all(np.abs(a - b).max() > 0 for a, b in zip(pixels, pixels[1:]))     # the arm moved between them
    assert anim.nbytes == len(anim.html.encode()) and "0x" not in repr(anim)
    assert anim._repr_html_() == anim.html


def test_animation_is_reproducible_and_its_id_follows_the_content(frames):
    a = motion.animate(frames, indices=[0, 30])
    b = motion.animate(frames, indices=[0, 30])
    c = motion.animate(frames, indices=[0, 31])
    assert a.html == b.html
    ids = [set(re.findall(r"_anim_img([0-9a-f]+)", x.html)) for x in (a, c)]
    assert all(len(i) == 1 for i in ids) and ids[0] != ids[1]


def test_jpeg_frames_and_the_byte_budget(frames):
    anim = motion.animate(frames, indices=[0, 20], frame_format="jpeg")
    assert [kind for kind, _ in embedded_images(anim.html)] == ["jpeg", "jpeg"]
    with pytest.raises(ValueError, match="max_bytes"):
        motion.animate(frames, indices=[0, 20], max_bytes=10_000)


def test_custom_drawing_function():
    drawn = []

    def draw_fn(item, ax):
        drawn.append(item)
        ax.plot([0, item], [0, 1])

    anim = motion.animate([1.0, 2.0, 3.0], draw_fn=draw_fn, title=lambda v: f"v = {v}")
    assert anim.n_frames == 3 and {1.0, 2.0, 3.0} <= set(drawn)


@pytest.mark.parametrize("kwargs, name", [(dict(indices=[60]), "indices"), (dict(indices=[]), "indices"),
                                          (dict(dpi=0), "dpi"), (dict(frame_format="gif"), "frame_format"),
                                          (dict(mode="bounce"), "mode"), (dict(max_bytes=-1), "max_bytes")])
def test_bad_arguments_are_named(frames, kwargs, name):
    with pytest.raises(ValueError, match=name):
        motion.animate(frames, **kwargs)
    with pytest.raises(ValueError, match="frames"):
        motion.animate([])


def test_settle_and_contact_phase_of_a_known_motion():
    fr = synthetic(touch=(20, 30), settle=35)
    assert motion.settle_index(fr) == 35
    assert motion.contact_phase(fr) == (20, 30)
    assert motion.contact_phase(synthetic(touch=(99, 99), settle=35)) == (0, 35)   # no contact: the motion


@pytest.mark.parametrize("n", [2, 4, 8, 12])
def test_contact_indices_sample_the_contact_phase_densely(n):
    fr = synthetic(touch=(20, 30), settle=35)
    idx = motion.contact_indices(fr, n, lead=2)
    assert idx[0] == 0 and idx[-1] == 30 and len(idx) <= n
    assert all(a < b for a, b in zip(idx, idx[1:]))
    inside = [i for i in idx if 18 <= i <= 30]
    if n >= 8:    # most of the pictures in the 13 frames of the contact phase, few in the 18 of the approach
        assert len(inside) >= (n - 1) // 2 and len(idx) - len(inside) <= 1 + (n - 1) // 4


def test_contact_indices_never_repeat_a_still_picture():
    fr = synthetic(touch=(20, 59), settle=25)      # touching to the end, still after step 25
    idx = motion.contact_indices(fr, 10)
    assert idx[-1] == 25
    p = np.stack([fr[i].points for i in idx])
    assert np.abs(np.diff(p, axis=0)).max(axis=(1, 2)).min() > 1e-3


def test_contact_indices_of_a_real_insertion(frames):
    a, b = motion.contact_phase(frames)
    idx = motion.contact_indices(frames, 8)
    assert 0 < a <= b and idx[0] == 0 and idx[-1] <= b
    assert sum(a - 2 <= i for i in idx) >= 4


def test_motion_indices_keep_every_contact_frame_and_drop_the_still_tail():
    fr = synthetic(touch=(21, 30), settle=35)
    idx = motion.motion_indices(fr, step=3, hold=2)
    assert set(range(21, 31)) <= set(idx) and idx[-1] == 37 and {0, 3, 18} <= set(idx)
    assert 19 not in idx and all(i <= 37 for i in idx)


def test_contact_filmstrip_draws_one_panel_per_index(frames):
    import matplotlib.pyplot as plt

    fig = motion.contact_filmstrip(frames, n=6)
    assert len(fig.axes) == len(motion.contact_indices(frames, 6))
    plt.close(fig)
