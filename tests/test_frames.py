"""vision2htn.frames: sampling, keyframes, resizing, budget, JPEG, and clear errors."""

from __future__ import annotations

import itertools
from pathlib import Path

import cv2
import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from vision2htn.frames import (
    Frame,
    FramesError,
    budget,
    encode_jpeg,
    iter_frames,
    load_frames,
    natural_key,
    resize_longest,
    select_keyframes,
    ssim,
    structural_change,
)

W, H = 96, 64


def scene(block_x: int | None, colour: tuple[int, int, int] = (40, 80, 200)) -> np.ndarray:
    """A flat background with one block (or none) at ``block_x``."""
    img = np.full((H, W, 3), 230, np.uint8)
    if block_x is not None:
        img[30:50, block_x : block_x + 16] = colour
    return img


def write_video(path: Path, images: list[np.ndarray], fps: float = 10) -> Path:
    w = cv2.VideoWriter(str(path), cv2.VideoWriter.fourcc(*"mp4v"), fps, (W, H))
    assert w.isOpened()
    for im in images:
        w.write(im)
    w.release()
    return path


def still_motion_still(n_still: int = 8) -> list[np.ndarray]:
    """Block at 10 for n_still frames, slides to 60 over 6 frames, stays there."""
    frames = [scene(10)] * n_still
    frames += [scene(10 + round(50 * k / 6)) for k in range(1, 6)]
    frames += [scene(60)] * n_still
    return frames


# --------------------------------------------------------------------------------------------
# sources


def test_image_folder_natural_order(tmp_path: Path) -> None:
    for i in (10, 2, 1):
        cv2.imwrite(str(tmp_path / f"frame{i}.png"), np.full((H, W, 3), i * 10, np.uint8))
    (tmp_path / "notes.txt").write_text("not an image")
    frames = load_frames(tmp_path)
    assert [f.index for f in frames] == [0, 1, 2]
    assert [int(f.image[0, 0, 0]) for f in frames] == [10, 20, 100]
    assert [f.time for f in frames] == [0.0, 1.0, 2.0]
    assert all(f.source == str(tmp_path) for f in frames)
    assert frames[0].image.shape == (H, W, 3) and frames[0].image.dtype == np.uint8


def test_folder_sampling_takes_images_as_one_per_second(tmp_path: Path) -> None:
    for i in range(6):
        cv2.imwrite(str(tmp_path / f"{i}.png"), np.full((8, 8, 3), i, np.uint8))
    assert [f.index for f in load_frames(tmp_path, fps=0.5)] == [0, 2, 4]
    assert [f.index for f in load_frames(tmp_path, fps=5)] == list(range(6))


def test_natural_key() -> None:
    names = ["img10.png", "img2.png", "IMG1.png", "img2b.png"]
    assert sorted(names, key=natural_key) == ["IMG1.png", "img2.png", "img2b.png", "img10.png"]


def test_video_every_frame_and_sampling(tmp_path: Path) -> None:
    video = write_video(tmp_path / "v.mp4", [scene(x) for x in range(0, 60, 2)], fps=10)
    frames = load_frames(video)
    assert len(frames) == 30
    assert [f.index for f in frames[:3]] == [0, 1, 2]
    assert frames[5].time == pytest.approx(0.5)
    sampled = load_frames(video, fps=2)
    assert [f.index for f in sampled] == [0, 5, 10, 15, 20, 25]
    # a rate above the video's keeps every frame
    assert len(load_frames(video, fps=50)) == 30
    assert [f.index for f in iter_frames(video, fps=1)] == [0, 10, 20]


def test_single_image_and_several_sources(tmp_path: Path) -> None:
    image = tmp_path / "one.jpg"
    cv2.imwrite(str(image), scene(5))
    video = write_video(tmp_path / "v.mp4", [scene(5)] * 4)
    frames = load_frames([image, video])
    assert [(Path(f.source).name, f.index) for f in frames] == [
        ("one.jpg", 0), ("v.mp4", 0), ("v.mp4", 1), ("v.mp4", 2), ("v.mp4", 3)
    ]


def test_resize_to_longest_side(tmp_path: Path) -> None:
    video = write_video(tmp_path / "v.mp4", [scene(5)] * 3)
    frames = load_frames(video, max_side=48)
    assert {f.size for f in frames} == {(48, 32)}
    # never enlarges
    assert load_frames(video, max_side=500)[0].size == (W, H)
    assert resize_longest(np.zeros((10, 4, 3), np.uint8), 5).shape == (5, 2, 3)


def test_budget_keeps_first_and_last(tmp_path: Path) -> None:
    video = write_video(tmp_path / "v.mp4", [scene(x) for x in range(20)])
    frames = load_frames(video, max_frames=5)
    assert [f.index for f in frames] == [0, 5, 10, 14, 19]
    assert [f.index for f in load_frames(video, max_frames=1)] == [0]
    assert len(load_frames(video, max_frames=100)) == 20


@given(st.integers(min_value=1, max_value=60), st.integers(min_value=1, max_value=30))
def test_budget_property(n: int, k: int) -> None:
    frames = [Frame("s", i, float(i), np.zeros((1, 1, 3), np.uint8)) for i in range(n)]
    kept = [f.index for f in budget(frames, k)]
    assert len(kept) == min(n, k)
    assert kept == sorted(set(kept))
    assert kept[0] == 0
    if k >= 2 or n == 1:
        assert kept[-1] == n - 1
    if k < n and k >= 2:
        gaps = [b - a for a, b in itertools.pairwise(kept)]
        assert max(gaps) - min(gaps) <= 1  # evenly spaced


# --------------------------------------------------------------------------------------------
# keyframes


def test_keyframes_one_per_still_segment(tmp_path: Path) -> None:
    video = write_video(tmp_path / "v.mp4", still_motion_still())
    keys = load_frames(video, keyframes=True)
    assert len(keys) == 2
    # the middle of each still run
    assert keys[0].index == 3 or keys[0].index == 4
    assert 13 <= keys[1].index <= 20
    assert keys[0].image[40, 15].tolist() != keys[1].image[40, 15].tolist()


def test_keyframes_drop_near_duplicates_by_ssim() -> None:
    # still A, a flicker of motion, still A again: the second keyframe duplicates the first
    seq = [scene(10)] * 6 + [scene(30), scene(50), scene(30)] + [scene(10)] * 6
    frames = [Frame("s", i, i / 10, im) for i, im in enumerate(seq)]
    keys = select_keyframes(frames, rate=10)
    assert [k.index for k in keys] == [2]


def test_ssim_tells_apart_states_with_equal_histograms() -> None:
    # two states with exactly the same colours, in different places: a histogram cannot tell
    a = scene(10, (40, 80, 200))
    a[30:50, 60:76] = (200, 80, 40)
    b = scene(10, (200, 80, 40))
    b[30:50, 60:76] = (40, 80, 200)
    hist = [cv2.calcHist([x], [0, 1, 2], None, [8, 8, 8], [0, 256] * 3) for x in (a, b)]
    assert np.array_equal(hist[0], hist[1])
    assert structural_change(a, b) > 0.05
    assert ssim(a, a) == 1.0 and ssim(a, b) < 1.0
    frames = [Frame("s", i, i / 10, im) for i, im in enumerate([a] * 5 + [b] * 5)]
    assert len(select_keyframes(frames, rate=10)) == 2


def test_keyframes_ignore_short_pauses() -> None:
    # a single repeated frame inside motion is not a still segment (0.25 s at 10 fps = 3 frames)
    seq = [scene(10)] * 6 + [scene(20), scene(30), scene(30), scene(40)] + [scene(60)] * 6
    frames = [Frame("s", i, i / 10, im) for i, im in enumerate(seq)]
    assert len(select_keyframes(frames, rate=10)) == 2


def test_keyframes_on_long_still_video_stay_bounded(tmp_path: Path) -> None:
    video = write_video(tmp_path / "v.mp4", [scene(10)] * 300 + [scene(60)] * 5)
    keys = load_frames(video, keyframes=True)
    assert len(keys) == 2
    assert 140 <= keys[0].index <= 160  # the middle of the long run, found with a small buffer


# --------------------------------------------------------------------------------------------
# JPEG


def test_encode_jpeg(tmp_path: Path) -> None:
    frame = Frame("s", 0, 0.0, scene(10))
    data = encode_jpeg(frame, quality=90)
    decoded = cv2.imdecode(np.frombuffer(data, np.uint8), cv2.IMREAD_COLOR)
    assert decoded.shape == (H, W, 3)
    assert len(encode_jpeg(frame.image, quality=10)) < len(data)
    with pytest.raises(ValueError, match=r"quality"):
        encode_jpeg(frame, quality=0)


# --------------------------------------------------------------------------------------------
# errors


def test_missing_source_names_the_path(tmp_path: Path) -> None:
    missing = tmp_path / "nope.mp4"
    with pytest.raises(FramesError, match=r"no such file or folder: .*nope.mp4"):
        load_frames(missing)
    assert issubclass(FramesError, ValueError)


def test_empty_folder(tmp_path: Path) -> None:
    (tmp_path / "readme.txt").write_text("no images here")
    with pytest.raises(FramesError, match=f"folder has no images .*{tmp_path.name}"):
        load_frames(tmp_path)


def test_unreadable_image(tmp_path: Path) -> None:
    (tmp_path / "a.png").write_bytes(b"\x89PNG but not really")
    with pytest.raises(FramesError, match=r"cannot read image .*a.png"):
        load_frames(tmp_path)


def test_empty_video_file(tmp_path: Path) -> None:
    (tmp_path / "empty.mp4").write_bytes(b"")
    with pytest.raises(FramesError, match=r"video is empty .*empty.mp4"):
        load_frames(tmp_path / "empty.mp4")


def test_unreadable_video_file(tmp_path: Path) -> None:
    bad = tmp_path / "garbage.mp4"
    bad.write_bytes(np.random.default_rng(0).integers(0, 256, 5000, dtype=np.uint8).tobytes())
    with pytest.raises(FramesError, match=r"garbage.mp4"):
        load_frames(bad)


def test_text_file_is_not_a_video(tmp_path: Path) -> None:
    bad = tmp_path / "plan.txt"
    bad.write_text("(pickup a)\n")
    with pytest.raises(FramesError, match=r"plan.txt"):
        load_frames(bad)


def test_video_without_frames(tmp_path: Path) -> None:
    # a container opencv opens that holds no frame at all
    path = tmp_path / "none.mp4"
    w = cv2.VideoWriter(str(path), cv2.VideoWriter.fourcc(*"mp4v"), 10, (W, H))
    w.release()
    if not path.exists() or path.stat().st_size == 0:
        pytest.skip("this opencv writes no file for a video without frames")
    with pytest.raises(FramesError, match=r"none.mp4"):
        load_frames(path)


def test_bad_arguments(tmp_path: Path) -> None:
    with pytest.raises(ValueError, match=r"fps"):
        load_frames(tmp_path, fps=0)
    with pytest.raises(ValueError, match=r"max_frames"):
        load_frames(tmp_path, max_frames=0)
    with pytest.raises(ValueError, match=r"max_side"):
        load_frames(tmp_path, max_side=0)
    with pytest.raises(FramesError, match=r"no sources"):
        load_frames([])


def test_keyframes_with_fps_cap_the_rate(tmp_path: Path) -> None:
    # the analysis sees every frame, so a low fps cannot miss a still segment; it only caps
    # how close keyframes may be
    video = write_video(tmp_path / "v.mp4", still_motion_still())
    every = load_frames(video, keyframes=True)
    assert [f.index for f in load_frames(video, keyframes=True, fps=1)] == [f.index for f in every]
    gap = every[1].time - every[0].time
    assert gap < 2.0
    assert [f.index for f in load_frames(video, keyframes=True, fps=0.5)] == [every[0].index]
