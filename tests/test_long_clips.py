"""A long clip's pose in chunks (issue 22): the plan, stitching, the cache, worker processes,
Dask tasks.

The pose tests run on a generated clip of 150 frames (three repeated strokes) split into three
chunks, against the one-process run of the same clip.
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from conftest import run_cli
from tennis_coach import pipeline
from tennis_coach.kinematics import clean
from tennis_coach.pipeline import PoseOptions, extract_skeleton, release_chunks
from tennis_coach.pose.chunks import Chunk, ChunkCache, ChunkOptions, RawPose, plan_chunks, stitch
from tennis_coach.segment import SegmentConfig, strokes_in
from tennis_coach.synth import StrokeParams, render_stroke, write_clip
from tennis_coach.video import probe

pytest.importorskip("mediapipe")
CHUNK_FRAMES, OVERLAP_FRAMES = 50, 15  # 150 frames: 3 chunks, boundaries at 50 and 100
SETTLE_FRAMES = 5  # frames after a boundary where the later chunk's tracking may still differ


def chunked(tmp_path, workers: int, keep_cache: bool = True) -> PoseOptions:
    return replace(PoseOptions(), chunks=ChunkOptions(
        chunk_frames=CHUNK_FRAMES, overlap_frames=OVERLAP_FRAMES, chunk_multiple=1,
        workers=workers, keep_cache=keep_cache, cache_dir=tmp_path / "cache"))


@pytest.fixture(scope="module")
def clip(tmp_path_factory):
    rendered = render_stroke(StrokeParams(duration_s=5.0, period_s=2.0))
    return write_clip(rendered, tmp_path_factory.mktemp("long") / "rally")["video"]


@pytest.fixture(scope="module")
def one_process(clip):
    return extract_skeleton(clip, PoseOptions())


@pytest.fixture(scope="module")
def in_chunks(clip, tmp_path_factory):
    heard = []
    pipeline.FRAME_LISTENERS.append(lambda done, total: heard.append((done, total)))
    try:
        options = chunked(tmp_path_factory.mktemp("chunks"), workers=1)
        return extract_skeleton(clip, options), options, heard
    finally:
        pipeline.FRAME_LISTENERS.pop()


def test_the_stitched_skeleton_equals_the_one_process_skeleton_away_from_the_overlaps(
        one_process, in_chunks):
    run, options, _ = in_chunks
    a, b = one_process.skeleton, run.skeleton
    assert b.n_frames == a.n_frames == 150 and (b.frame_index == a.frame_index).all()
    assert np.array_equal(b.time_s, a.time_s)  # no frame duplicated or dropped
    first = slice(0, CHUNK_FRAMES)  # the first chunk is the one-process run's start, exactly
    assert np.array_equal(b.points[first], a.points[first], equal_nan=True)
    away = np.ones(a.n_frames, bool)
    for boundary in (50, 100):
        away[boundary:boundary + SETTLE_FRAMES] = False
    distance = np.linalg.norm(b.xy[away] - a.xy[away], axis=-1)
    torso_px = a.torso_length()
    assert np.nanmedian(distance) < 0.02 * torso_px
    assert np.nanpercentile(distance, 95) < 0.1 * torso_px


def test_a_stroke_across_a_chunk_boundary_is_found_once(one_process, in_chunks):
    config = SegmentConfig()
    alone = strokes_in(clean(one_process.skeleton)[0], config)
    stitched = strokes_in(clean(in_chunks[0].skeleton)[0], config)
    assert any(s.start < boundary < s.end for s in alone for boundary in (50, 100))
    assert len(stitched) == len(alone) >= 2
    for s, t in zip(stitched, alone):
        assert abs(s.contact - t.contact) <= 1


def test_one_progress_count_over_the_whole_clip(in_chunks):
    heard = in_chunks[2]
    assert heard[-1] == (150, 150)  # the clip's frames, not counting the warm-ups
    assert [done for done, _ in heard] == sorted(done for done, _ in heard)


def test_worker_processes_give_the_skeleton_of_one_process(clip, in_chunks, tmp_path):
    three = extract_skeleton(clip, chunked(tmp_path, workers=3))  # the same 3 chunks
    assert np.array_equal(three.skeleton.points, in_chunks[0].skeleton.points, equal_nan=True)


def test_chunks_as_tasks_on_a_dask_cluster_give_the_skeleton_of_worker_processes(
        clip, in_chunks, tmp_path):
    from dask.distributed import Client, LocalCluster

    from tennis_coach.pose.chunked import CHUNK_TOPIC

    heard = []
    pipeline.FRAME_LISTENERS.append(lambda done, total: heard.append((done, total)))
    try:
        with LocalCluster(n_workers=2, threads_per_worker=1, processes=False,
                          dashboard_address=":0") as cluster, Client(cluster) as client:
            options = chunked(tmp_path, workers=1)
            options = replace(options, chunks=replace(options.chunks,
                                                      scheduler=cluster.scheduler_address))
            run = extract_skeleton(clip, options)
            reported = {message["index"] for _, message in client.get_events(CHUNK_TOPIC)}
    finally:
        pipeline.FRAME_LISTENERS.pop()
    assert np.array_equal(run.skeleton.points, in_chunks[0].skeleton.points, equal_nan=True)
    assert reported == {0, 1, 2}  # every chunk ran on the cluster's workers
    assert heard[-1] == (150, 150) and [d for d, _ in heard] == sorted(d for d, _ in heard)
    cache = ChunkCache(options.chunks.cache_root(), clip, options)
    assert all(cache.has(chunk) for chunk in pipeline.chunk_plan(probe(clip), options)[0])


def test_a_clip_a_cluster_worker_cannot_read_says_so(clip, tmp_path):
    from dask.distributed import LocalCluster

    from tennis_coach.errors import InputError
    from tennis_coach.pose.chunked import run_chunks

    def unreadable(path, *rest):
        raise InputError(path, "file not found")

    options = chunked(tmp_path, workers=1)
    with LocalCluster(n_workers=1, threads_per_worker=1, processes=False,
                      dashboard_address=":0") as cluster:
        options = replace(options, chunks=replace(options.chunks,
                                                  scheduler=cluster.scheduler_address))
        chunks = pipeline.chunk_plan(probe(clip), options)[0]
        with pytest.raises(InputError) as raised:
            run_chunks(clip, probe(clip), options, chunks, 1, unreadable)
    assert str(raised.value) == (f"{clip}: file not found (as read by a worker of the cluster "
                                 f"at {cluster.scheduler_address})")


def test_no_scheduler_at_the_address_is_one_line_naming_the_option(clip, tmp_path,
                                                                    monkeypatch):
    from tennis_coach.pose import chunked as chunked_module

    monkeypatch.setattr(chunked_module, "CONNECT_TIMEOUT_S", 0.5)
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path / "cache"))
    config = tmp_path / "chunks.toml"
    config.write_text(f"[chunks]\nchunk_frames = {CHUNK_FRAMES}\noverlap_frames = "
                      f"{OVERLAP_FRAMES}\nchunk_multiple = 1\n")
    for address, why in (("tcp://127.0.0.1:1", "Timed out"), ("nowhere", "port")):
        result = run_cli("analyze", str(clip), "-o", str(tmp_path), "--config", str(config),
                         "--scheduler", address, "--quiet")
        assert result.returncode == 2, result.stderr
        line, = result.stderr.splitlines()
        assert line.startswith(f"tennis-coach: error: --scheduler: no Dask scheduler at "
                               f"'{address}'") and why in line


def test_a_killed_run_computes_only_the_missing_chunks(clip, in_chunks, tmp_path, monkeypatch):
    _, options, _ = in_chunks
    cache = ChunkCache(options.chunks.cache_root(), clip, options)
    chunks = pipeline.chunk_plan(probe(clip), options)[0]
    assert len(chunks) == 3 and all(cache.has(chunk) for chunk in chunks)
    resumed = replace(options, chunks=replace(options.chunks, cache_dir=tmp_path))
    resumed_cache = ChunkCache(tmp_path, clip, resumed)
    resumed_cache.open()
    for chunk in chunks[:2]:  # what a run killed during the last chunk leaves
        resumed_cache.save(chunk, cache.load(chunk))
    stale = resumed_cache.folder / ".2-1-3.npz.tmp.999999999.abcd1234.npz"
    stale.write_bytes(b"half written by a killed run")
    computed = []
    read = pipeline.read_raw_pose
    monkeypatch.setattr(pipeline, "read_raw_pose",
                        lambda path, info, o, *rest: computed.append(o.start_frame)
                        or read(path, info, o, *rest))
    run = extract_skeleton(clip, resumed)
    assert computed == [chunks[2].read_from] and not stale.exists()
    assert np.array_equal(run.skeleton.points, in_chunks[0].skeleton.points, equal_nan=True)
    release_chunks(clip, replace(resumed, chunks=replace(resumed.chunks, keep_cache=False)))
    assert not resumed_cache.folder.exists()


def test_a_short_clip_runs_once_as_before_with_nothing_cached(clip, one_process, tmp_path,
                                                              monkeypatch):
    options = replace(chunked(tmp_path, workers=2), end_frame=CHUNK_FRAMES)
    calls = []
    read = pipeline.read_raw_pose
    monkeypatch.setattr(pipeline, "read_raw_pose",
                        lambda path, info, o, *rest: calls.append(o) or read(path, info, o, *rest))
    run = extract_skeleton(clip, options)
    assert calls == [options]
    assert np.array_equal(run.skeleton.points, one_process.skeleton.points[:CHUNK_FRAMES],
                          equal_nan=True)
    assert not (tmp_path / "cache").exists()


def test_the_plan_covers_the_range_in_equal_chunks_whatever_the_workers():
    options = ChunkOptions(chunk_frames=900, overlap_frames=45)  # chunk_multiple 4
    assert plan_chunks(0, 900, options) == [Chunk(0, 0, 0, 900)]
    chunks = plan_chunks(10, 3892, options)
    assert len(chunks) == 8  # 3882 frames: 5 chunks of at most 900, then a multiple of 4
    assert [c.start for c in chunks[1:]] == [c.end for c in chunks[:-1]]
    assert chunks[0].start == 10 and chunks[-1].end == 3892 and chunks[-1].last
    assert {c.end - c.start for c in chunks} <= {485, 486}
    assert all(c.warmup_frames == 45 for c in chunks[1:]) and chunks[0].warmup_frames == 0


def raw(times_s: np.ndarray, first_frame: int) -> RawPose:
    n = len(times_s)
    marks = np.repeat(times_s[:, None, None], 33, axis=1).repeat(3, axis=2)
    return RawPose(marks, marks.copy(), times_s, first_frame + np.arange(n),
                   np.zeros((n, 4)), np.ones(n, bool), np.zeros(0), 1.0)


def test_stitching_by_time_neither_repeats_nor_drops_a_frame_when_a_seek_lands_off():
    times_s = np.arange(100) / 30
    chunks = [Chunk(0, 0, 0, 50), Chunk(1, 40, 50, 100, last=True)]
    # the first chunk's seek landed one frame late, so its 50 frames end at frame 50;
    # the second's landed two frames late (numbered from 40, it starts at frame 42)
    parts = [raw(times_s[1:51], 0), raw(times_s[42:], 40)]
    joined = stitch(parts, chunks)
    assert np.array_equal(joined.times_s, times_s[1:])
    assert np.array_equal(joined.frame_index, np.arange(99))
    early = [raw(times_s[0:45], 0), raw(times_s[40:], 40)]  # the first ended early
    assert np.array_equal(stitch(early, chunks).times_s, times_s)
    with pytest.raises(ValueError, match="begins after the end"):
        stitch([raw(times_s[:40], 0), raw(times_s[45:], 40)], chunks)


def test_workers_must_be_at_least_one():
    from tennis_coach.errors import InputError

    with pytest.raises(InputError, match="--workers: must be at least 1, got 0"):
        PoseOptions.from_config(None, workers=0)
