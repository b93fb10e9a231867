"""Time windows: every frame read once, every core column owned once, bounded memory."""

from __future__ import annotations

import numpy as np
import pytest

from pipeline.stmap import PictureAccumulator, Window, WindowBuffer


@pytest.mark.parametrize("n_frames", [1, 7, 50, 137, 400])
def test_windows_cover_each_frame_once_with_context(n_frames: int) -> None:
    p = 5
    frames = (np.arange(n_frames)[:, None] * 3 + np.arange(p)[None, :]) % 251
    buf = WindowBuffer(p, core=40, margin=10)
    wins = []
    for f in frames.astype(np.uint8):
        w = buf.push(f)
        if w is not None:  # a window is a view of the buffer, valid until the next push
            wins.append(Window(w.start, w.core_start, w.core_end, w.data.copy(), w.first, w.last))
    last = buf.finish()
    if last is not None:
        wins.append(last)
    owned = np.concatenate([np.arange(w.core_start, w.core_end) for w in wins])
    np.testing.assert_array_equal(owned, np.arange(n_frames))
    for w in wins:
        np.testing.assert_array_equal(w.data, frames[w.start : w.stop].astype(np.uint8))
        assert w.start == max(0, w.core_start - 10)
        if not w.last:
            assert w.stop == w.core_end + 10
        st = w.stmap(1, 3)
        assert st.shape == (3, w.stop - w.start) and st.flags.c_contiguous
        np.testing.assert_array_equal(st[:, 0], frames[w.start, 1:4])
    assert wins[0].first and wins[-1].last
    assert buf.nbytes == (40 + 20) * p


def test_buffer_memory_does_not_grow() -> None:
    buf = WindowBuffer(100, core=30, margin=8)
    size = buf.nbytes
    for i in range(1000):
        buf.push(np.full(100, i % 256, np.uint8))
    assert buf.nbytes == size


def test_picture_accumulator_caps_width_and_strides() -> None:
    acc = PictureAccumulator(4, max_cols=50)
    total = 0
    for _ in range(13):
        block = np.tile((np.arange(total, total + 17) % 256).astype(np.uint8), (4, 1))
        acc.add(block, total)
        total += 17
    img = acc.image()
    assert img.shape[1] <= 50 and img.shape[0] == 4
    assert acc.stride > 1
    # column j is frame j * stride
    np.testing.assert_array_equal(img[0], (np.arange(img.shape[1]) * acc.stride) % 256)
    assert (img.shape[1] - 1) * acc.stride <= total - 1 < (img.shape[1] + 1) * acc.stride


def test_picture_accumulator_grows_from_its_expected_width() -> None:
    # a buffer started too narrow (a wrong frame-count estimate) grows and gives the same
    # picture as one sized for the cap from the start
    rng = np.random.default_rng(3)
    blocks = [rng.integers(0, 256, (5, int(n)), dtype=np.uint8) for n in rng.integers(1, 40, 30)]
    small, large = PictureAccumulator(5, 300, expected_cols=7), PictureAccumulator(5, 300, 300)
    total = 0
    for b in blocks:
        small.add(b, total)
        large.add(b, total)
        total += b.shape[1]
    assert small.stride == large.stride
    np.testing.assert_array_equal(small.image(), large.image())
    assert small.image().shape[1] == min(300, total) or small.stride > 1


def test_picture_accumulator_starts_at_the_stride_a_long_clip_ends_with() -> None:
    # a clip announced as 20 x the cap: the same picture as halving from stride 1 on, in a
    # buffer no wider than the picture (not max_cols columns at stride 1)
    rng = np.random.default_rng(5)
    frames = 20 * 64 + 13
    blocks, total = [], 0
    while total < frames:
        n = int(min(rng.integers(1, 90), frames - total))
        blocks.append(rng.integers(0, 256, (3, n), dtype=np.uint8))
        total += n
    known, unknown = PictureAccumulator(3, 64, expected_cols=frames), PictureAccumulator(3, 64)
    assert known.stride == 32 and known._img.shape[1] == -(-frames // 32)
    total = 0
    for b in blocks:
        known.add(b, total)
        unknown.add(b, total)
        total += b.shape[1]
    assert known.stride == unknown.stride == 32
    np.testing.assert_array_equal(known.image(), unknown.image())
    assert known._img.nbytes < unknown._img.nbytes
