import numpy as np
import pytest

from stormbo.storms.events import read_event


@pytest.mark.parametrize("text, start, step", [
    ("time,intensity\n0:00,0.5\n0:10,2.0\n0:20,1.0\n", 0, 10),  # H:MM, a header
    ("0:30:00,0.5\n0:45:00,2.0\n1:00:00,1.0\n", 30, 15),  # H:MM:SS, half an hour in
    ("2024-07-05 23:55,0.5\n2024-07-06 00:00,2.0\n2024-07-06 00:05,1.0\n", 0, 5),  # across midnight
    ("07/05/2024 10:00:00,0.5\n07/05/2024 11:00:00,2.0\n07/05/2024 12:00:00,1.0\n", 0, 60),
    ("120,0.5\n180,2.0\n240,1.0\n", 120, 60),  # minutes
])
def test_every_time_format_gives_the_start_the_step_and_the_intensities(tmp_path, text, start, step):
    path = tmp_path / "event.csv"
    path.write_text(text)
    got_start, values, got_step = read_event(path)
    assert (got_start, got_step) == (start, step)
    assert np.array_equal(values, [0.5, 2.0, 1.0])


@pytest.mark.parametrize("text, match", [
    ("", "no rows"),
    ("time,intensity\n", "no rows"),
    ("0,1.0\n5,1.0\n15,1.0\n", "one whole number of minutes"),  # unequal steps
    ("0,1.0\n0.5,1.0\n", "one whole number of minutes"),  # half a minute
    ("0,1.0\n5,-1.0\n", "row 2"),  # negative rain
    ("0,1.0\n5,nan\n", "row 2"),
    ("0,1.0\nsoon,2.0\n", "row 2"),
    ("0,1.0\n5\n", "row 2"),  # no intensity
    ("7,1.0\n12,1.0\n", "multiple of the step"),
    ("2024-07-05 10:00,1.0\n10:05,1.0\n", "mixes date-times"),
])
def test_a_bad_event_is_refused_naming_the_file_and_the_problem(tmp_path, text, match):
    path = tmp_path / "bad.csv"
    path.write_text(text)
    with pytest.raises(ValueError, match=match) as error:
        read_event(path)
    assert "bad.csv" in str(error.value)
