"""Real RGB-D folders (eval.rgbd): bad camera parameters are refused with the file named."""

from __future__ import annotations

import json

import cv2
import numpy as np
import pytest

from eval.rgbd import load_frames


def _folder(tmp_path, params: str):
    (tmp_path / "camera_params.json").write_text(params)
    cv2.imwrite(str(tmp_path / "a-depth.png"), np.full((8, 8), 900, np.uint16))
    cv2.imwrite(str(tmp_path / "a-color.png"), np.zeros((8, 8, 3), np.uint8))
    return tmp_path


GOOD = {"fx": 525.0, "fy": 525.0, "x_offset": 4.0, "y_offset": 4.0}


def test_a_good_folder_loads(tmp_path):
    (name, depth, rgb, K), = load_frames(_folder(tmp_path, json.dumps(GOOD)))
    assert name == "a" and depth.dtype == np.float32 and depth[0, 0] == pytest.approx(0.9)
    assert K.dtype == np.float64 and K[0, 0] == 525.0 and K[1, 2] == 4.0 and rgb.shape == (8, 8, 3)


@pytest.mark.parametrize("params, match", [
    ("{not json", "corrupt camera parameters"),
    ("[1, 2]", "expected an object with fx"),
    (json.dumps({**GOOD, "fx": "600"}), "expected finite numbers"),
    (json.dumps({**GOOD, "fy": None}), "expected finite numbers"),
    (json.dumps({k: v for k, v in GOOD.items() if k != "y_offset"}), r"missing \['y_offset'\]"),
    (json.dumps({**GOOD, "fx": 0.0}), "positive focal lengths"),
])
def test_bad_camera_parameters_are_refused(tmp_path, params, match):
    with pytest.raises(ValueError, match=match) as e:
        load_frames(_folder(tmp_path, params))
    assert "camera_params.json" in str(e.value)


def test_a_frame_of_another_size_than_the_intrinsics_is_refused(tmp_path):
    """A resized copy of a 640 x 480 frame kept its intrinsics and gave a wrong cloud."""
    folder = _folder(tmp_path, json.dumps({**GOOD, "img_width": 16, "img_height": 16}))
    with pytest.raises(ValueError, match="expected a 16 x 16 frame .* got 8 x 8"):
        load_frames(folder)
    (tmp_path / "camera_params.json").write_text(json.dumps({**GOOD, "img_width": 8, "img_height": 8}))
    assert len(load_frames(folder)) == 1
