import numpy as np
import pytest

from stormbo.validation import choice, integer, is_integer, number, seed_list


def test_integer_takes_python_and_numpy_integers_in_range_and_names_what_it_refuses():
    assert integer(3, "q") == 3 and type(integer(np.int64(3), "q")) is int
    assert integer(None, "mc_samples", none=True) is None and integer(0, "seed", low=0) == 0
    assert not is_integer(True) and not is_integer(2.0)
    for value, kwargs, message in [
        (0, {}, "q must be a positive integer, got 0"),
        (True, {}, "q must be a positive integer, got True"),
        (2.0, {}, "q must be a positive integer, got 2.0"),
        (-1, {"low": 0}, "q must be a non-negative integer, got -1"),
        (1, {"low": 2}, "q must be an integer >= 2, got 1"),
        (7, {"low": 2, "high": 5}, r"q must be an integer in \[2, 5\], got 7"),
        (7, {"low": 2, "high": 5, "bounds": "[2, budget=5]"}, r"q must be an integer in \[2, budget=5\], got 7"),
        (None, {}, "q must be a positive integer, got None"),
    ]:
        with pytest.raises(ValueError, match=message):
            integer(value, "q", **kwargs)


def test_number_takes_finite_reals_in_the_interval_open_or_closed():
    assert number(0.9, "alpha", 0.0, 1.0, closed=False) == 0.9 and number(1, "alpha", 0.0, 1.0) == 1.0
    assert number(None, "tol", none=True) is None and type(number(np.float32(0.5), "x")) is float
    for value, args, kwargs, message in [
        (0.0, (0.0, 1.0), {"closed": False}, r"alpha must be a number in \(0, 1\), got 0.0"),
        (1.5, (0.0, 1.0), {}, r"alpha must be a number in \[0, 1\], got 1.5"),
        (0.0, (0.0,), {"closed": False}, "alpha must be a number > 0, got 0.0"),
        (-1.0, (0.0,), {}, "alpha must be a number >= 0, got -1.0"),
        (2.0, (None, 1.0), {"closed": False}, "alpha must be a number < 1, got 2.0"),
        (float("nan"), (), {}, "alpha must be a finite number, got nan"),
        (True, (0.0, 1.0), {}, r"alpha must be a number in \[0, 1\], got True"),
        ("0.5", (0.0, 1.0), {}, r"alpha must be a number in \[0, 1\], got '0.5'"),
    ]:
        with pytest.raises(ValueError, match=message):
            number(value, "alpha", *args, **kwargs)


def test_choice_names_the_options():
    assert choice("cvar", "risk", ("cvar", "var")) == "cvar" and choice("gp", "model", {"gp": 1}) == "gp"
    with pytest.raises(ValueError, match="risk must be one of cvar, var, got 'cvar9'"):
        choice("cvar9", "risk", ("cvar", "var"))
    with pytest.raises(ValueError, match=r"model must be one of gp, got \['gp'\]"):  # unhashable: refused, not a TypeError
        choice(["gp"], "model", {"gp": 1})


def test_seed_list_reads_ranges_and_lists_and_refuses_anything_else():
    """"a-b" is a to b inclusive, "a,b" the list, both mixed; each seed once, in the order named."""
    assert seed_list("0-2") == [0, 1, 2] and seed_list("0-9") == list(range(10))
    assert seed_list("0,3") == [0, 3] and seed_list("5") == [5] and seed_list("4-4") == [4]
    assert seed_list("7,0-2, 10") == [7, 0, 1, 2, 10]
    for bad in ["", "a", "1-", "-1", "1-2-3", "1,,2", "1.5", "3-1", " - "]:
        with pytest.raises(ValueError, match="--seeds must be seeds a and ranges a-b"):
            seed_list(bad)
    with pytest.raises(ValueError, match="--seeds names a seed twice: '0-2,1'"):
        seed_list("0-2,1")
