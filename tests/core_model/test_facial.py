"""read_facial / write_facial: BEAT blendshape JSON."""

from __future__ import annotations

import json

import numpy as np
import pytest

from core_model.formats import FacialFrames, FormatError, read_facial, write_facial


def beat_json(n_frames: int = 4, names=("jawOpen", "browInnerUp", "eyeBlinkLeft")) -> dict:
    rng = np.random.default_rng(0)
    return {
        "names": list(names),
        "frames": [
            {"weights": rng.uniform(0, 1, len(names)).tolist(), "time": i / 60}
            for i in range(n_frames)
        ],
    }


def write(tmp_path, doc, indent=None, name="take.json"):
    path = tmp_path / name
    path.write_text(doc if isinstance(doc, str) else json.dumps(doc, indent=indent))
    return path


def test_reads_names_weights_and_times(tmp_path):
    doc = beat_json()
    facial = read_facial(write(tmp_path, doc, indent=2))
    assert facial.names == ["jawOpen", "browInnerUp", "eyeBlinkLeft"]
    assert facial.weights.dtype == np.float32 and facial.weights.shape == (4, 3)
    np.testing.assert_allclose(facial.weights, [f["weights"] for f in doc["frames"]], rtol=1e-6)
    np.testing.assert_allclose(facial.times, [0, 1 / 60, 2 / 60, 3 / 60])
    assert facial.fps == pytest.approx(60.0)
    assert facial.duration == pytest.approx(4 / 60)
    assert facial.n_frames == 4


def test_names_come_from_the_file_in_any_number(tmp_path):
    names = [f"shape{i}" for i in range(51)]
    facial = read_facial(write(tmp_path, beat_json(2, names)))
    assert facial.names == names and facial.weights.shape == (2, 51)


def test_integer_weights_and_times_and_no_frames(tmp_path):
    facial = read_facial(write(tmp_path, {"names": ["a"], "frames": [{"weights": [1], "time": 0}]}))
    assert facial.weights.tolist() == [[1.0]] and facial.fps == 0.0 and facial.duration == 0.0
    empty = read_facial(write(tmp_path, {"names": ["a", "b"], "frames": []}, name="e.json"))
    assert empty.weights.shape == (0, 2) and empty.duration == 0.0


def test_round_trip_is_exact(tmp_path):
    rng = np.random.default_rng(2)
    facial = FacialFrames(
        ["a", "b", "c"], rng.uniform(0, 1, (30, 3)).astype(np.float32), np.arange(30) / 60
    )
    write_facial(facial, tmp_path / "out.json")
    again = read_facial(tmp_path / "out.json")
    assert again.names == facial.names
    np.testing.assert_array_equal(again.weights, facial.weights)
    np.testing.assert_array_equal(again.times, facial.times)
    doc = json.loads((tmp_path / "out.json").read_text())
    assert set(doc) == {"names", "frames"} and set(doc["frames"][0]) == {"weights", "time"}


def test_invalid_json_reports_its_line(tmp_path):
    text = '{\n  "names": ["a"],\n  "frames": [\n    {"weights": [0.1,], "time": 0}\n  ]\n}\n'
    with pytest.raises(FormatError) as err:
        read_facial(write(tmp_path, text))
    assert err.value.line == 4 and "invalid JSON" in err.value.reason


@pytest.mark.parametrize(
    ("doc", "reason"),
    [
        ([1, 2], "expected a JSON object with 'names' and 'frames'"),
        ({"names": ["a"]}, "expected a JSON object with 'names' and 'frames'"),
        ({"names": "a", "frames": []}, "'names' must be a list of strings"),
        ({"names": ["a", 1], "frames": []}, "'names' must be a list of strings"),
        ({"names": ["a", "a"], "frames": []}, "lists a blendshape twice"),
        ({"names": ["a"], "frames": {}}, "'frames' must be a list"),
        ({"names": ["a"], "frames": [{"weights": [0.1]}]}, "frame 0: expected an object"),
        (
            {
                "names": ["a", "b"],
                "frames": [{"weights": [1, 2], "time": 0}, {"weights": [1], "time": 1}],
            },
            "frame 1: 1 weights, expected 2",
        ),
        (
            {"names": ["a"], "frames": [{"weights": ["x"], "time": 0}]},
            "weights must be finite numbers",
        ),
        (
            {"names": ["a"], "frames": [{"weights": [True], "time": 0}]},
            "weights must be finite numbers",
        ),
        (
            {"names": ["a"], "frames": [{"weights": [0], "time": "0"}]},
            "time must be a finite number",
        ),
        (
            {"names": ["a"], "frames": [{"weights": [0], "time": 1}, {"weights": [0], "time": 1}]},
            "frame 1: time 1 does not increase",
        ),
        (
            {"names": ["a"], "frames": [{"weights": [0], "time": 2}, {"weights": [0], "time": 1}]},
            "frame 1: time 1 does not increase",
        ),
    ],
)
def test_bad_structure(tmp_path, doc, reason):
    with pytest.raises(FormatError) as err:
        read_facial(write(tmp_path, doc))
    assert reason in err.value.reason


@pytest.mark.parametrize(
    ("text", "reason"),
    [
        # Each raised something other than FormatError (found by the fuzz tests).
        ('{"names": ["a"], "frames": [{"weights": [1' + "0" * 5000 + '], "time": 0}]}', "JSON"),
        ('{"names": ["a"], "frames": [{"weights": [1' + "0" * 400 + '], "time": 0}]}', "finite"),
        ('{"names": ["a"], "frames": [{"weights": [0], "time": 1' + "0" * 400 + "}]}", "finite"),
        ("[" * 100_000 + "]" * 100_000, "nested too deeply"),
    ],
)
def test_out_of_range_json_is_a_format_error(tmp_path, text, reason):
    with pytest.raises(FormatError, match=reason):
        read_facial(write(tmp_path, text))


def test_nan_weights_are_rejected(tmp_path):
    with pytest.raises(FormatError, match="finite"):
        read_facial(write(tmp_path, '{"names": ["a"], "frames": [{"weights": [NaN], "time": 0}]}'))


def test_empty_and_non_utf8_files(tmp_path):
    with pytest.raises(FormatError, match="empty file"):
        read_facial(write(tmp_path, ""))
    path = tmp_path / "bin.json"
    path.write_bytes(b'{"names": ["\xff"]}')
    with pytest.raises(FormatError) as err:
        read_facial(path)
    assert err.value.line == 1 and "not UTF-8" in err.value.reason
