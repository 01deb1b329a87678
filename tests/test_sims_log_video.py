"""Run logs (typed Parquet, CSV on request, ``api.load``) and videos (MP4 H.264, GIF)."""

from __future__ import annotations

from pathlib import Path

import imageio_ffmpeg
import numpy as np
import pyarrow as pa
import pytest
from PIL import Image

import sims
from sims.log import load
from sims.video import root_body
from workbench import api
from workbench.errors import ScenarioError, WorkbenchError


@pytest.fixture(scope="module")
def run_dirs(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Path]:
    root = tmp_path_factory.mktemp("logs")
    for fmt in ("parquet", "csv"):
        api.run("skidsteer-circle", controller="C3", duration=1.2, out=root / fmt,
                log_format=fmt)
    return {fmt: root / fmt for fmt in ("parquet", "csv")}


def test_parquet_log_has_typed_columns_and_loads_with_the_summary(run_dirs) -> None:
    log, summary = api.load(run_dirs["parquet"])
    assert log.num_rows == 100  # 1.2 s at 12 ms
    schema = log.schema
    assert schema.field("qp_found").type == pa.bool_()
    assert schema.field("fallback").type == pa.bool_()
    assert schema.field("iterations").type == pa.int64()
    assert pa.types.is_dictionary(schema.field("qp_status").type)
    assert schema.field("pose[2]").type == pa.float64()  # vectors split as name[j]
    assert set(log.column("qp_status").to_pylist()) == {"solved"}
    assert summary["scenario"] == "skidsteer-circle" and summary["controller"] == "C3"
    assert summary["key_metrics"][0] == "rms_error_x"
    assert summary["metrics"]["simulated_time"] == pytest.approx(1.2)


def test_csv_log_holds_the_same_numbers_and_is_larger(run_dirs) -> None:
    pq_cols = load(run_dirs["parquet"] / "log.parquet")
    csv_cols = load(run_dirs["csv"] / "log.csv")
    assert list(pq_cols) == list(csv_cols)
    for key in ("t", "pose[0]", "error[2]", "ctrl[3]", "primal_residual"):
        np.testing.assert_array_equal(pq_cols[key], csv_cols[key])
    table, _ = api.load(run_dirs["csv"])
    assert table.num_rows == 100
    pq_size = (run_dirs["parquet"] / "log.parquet").stat().st_size
    assert pq_size < (run_dirs["csv"] / "log.csv").stat().st_size


def test_load_and_run_refuse_what_is_not_there(tmp_path: Path) -> None:
    with pytest.raises(WorkbenchError, match="holds no summary.json"):
        api.load(tmp_path)
    with pytest.raises(ScenarioError, match="unknown log format 'xml'; valid: parquet, csv"):
        api.run("skidsteer-circle", duration=0.1, out=tmp_path, log_format="xml")
    with pytest.raises(ScenarioError, match="unknown video format 'avi'; valid: mp4, gif"):
        api.run("skidsteer-circle", duration=0.1, out=tmp_path, video="avi")


def _frame(path: Path, index: int) -> np.ndarray:
    gen = imageio_ffmpeg.read_frames(str(path))
    meta = next(gen)
    for i, raw in enumerate(gen):
        if i == index:
            w, h = meta["size"]
            return np.frombuffer(raw, dtype=np.uint8).reshape(h, w, 3)
    raise AssertionError(f"{path} has no frame {index}")


def test_mp4_is_h264_720p_30fps_in_simulated_time_with_a_caption(tmp_path: Path) -> None:
    api.run("skidsteer-circle", controller="C3", duration=1.0, out=tmp_path, video=True)
    path = tmp_path / "video.mp4"
    meta = next(imageio_ffmpeg.read_frames(str(path)))
    assert meta["codec"].startswith("h264") and meta["size"] == (1280, 720)
    assert meta["fps"] == 30.0
    frames, seconds = imageio_ffmpeg.count_frames_and_secs(str(path))
    assert frames == 30 and seconds == pytest.approx(1.0, abs=0.05)
    last = _frame(path, 29).astype(float)
    caption = last[10:70, 10:300].mean(axis=2)
    assert (caption < 60).mean() > 0.5 and (caption > 200).mean() > 0.02  # white on dark
    floor = last[650:, :].mean(axis=2)  # near the camera: light and dark checker tiles
    dark, light = np.percentile(floor, [10, 90])
    assert light - dark > 40, (dark, light)
    Image.fromarray(last.astype(np.uint8)).save(tmp_path / "frame.png")


def test_gif_option_and_the_tracked_body() -> None:
    sc = sims.scenario_class("quadruped-stand")(duration=0.0)
    physics = sc.build_physics(np.random.default_rng(0))
    assert root_body(physics.model) == 1  # the trunk, the heaviest child of the world


def test_gif_is_written_on_request(tmp_path: Path) -> None:
    api.run("skidsteer-circle", controller="C3", duration=0.5, out=tmp_path, video="gif")
    gif = Image.open(tmp_path / "video.gif")
    assert gif.size == (640, 360) and gif.n_frames == 8  # 15 frames per simulated second
