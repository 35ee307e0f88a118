"""Behaviour of ``sa_agents.situation.validation`` that its mutation run found unpinned.

``as_vector`` / ``as_matrix``: an integer input comes out float64, and the shape and
non-finite messages name the argument. ``check_metadata`` (which guards loading a saved
library on another platform): the exact mismatch message, the two skip rules (``want`` is
None; the key is missing from the saved metadata), that a skip does not end the loop, and that
a tuple and a list with the same items compare equal (JSON turns tuples into lists).
Mutant numbers refer to ``x_<function>__mutmut_N``.
"""

from __future__ import annotations

import re

import numpy as np
import pytest

from sa_agents.situation.validation import as_matrix, as_vector, check_metadata


def _raises(message: str):
    """``pytest.raises(ValueError)`` matching the whole ``message`` exactly."""
    return pytest.raises(ValueError, match="^" + re.escape(message) + "$")


def _mismatch(key: str, have: object, want: object) -> str:
    return (
        f"the saved library was learned with {key}={have!r}, this env has {want!r}: "
        "a library does not transfer across platforms"
    )


# --- as_vector --------------------------------------------------------------------------------


@pytest.mark.parametrize("x", [[1, 2, 3], np.array([1, 2, 3], dtype=np.int32), [True, False]])
def test_as_vector_casts_integers_to_float64(x):
    """Integer and bool input come out float64 (mutants 3, 5)."""
    v = as_vector(x, "v")
    assert v.dtype == np.float64
    np.testing.assert_array_equal(v, np.asarray(x, dtype=np.float64))


def test_as_vector_shape_message_names_the_argument():
    """Mutant 8."""
    with _raises("obs must be a 1-D vector, got shape (2, 2)"):
        as_vector(np.zeros((2, 2)), "obs")


def test_as_vector_length_and_finite_messages():
    with _raises("obs must have length 4, got 3"):
        as_vector(np.zeros(3), "obs", dim=4)
    with _raises("obs has non-finite entries (NaN or inf)"):
        as_vector([0.0, np.nan], "obs")


# --- as_matrix --------------------------------------------------------------------------------


@pytest.mark.parametrize("x", [[[1, 2], [3, 4]], np.arange(6, dtype=np.int64).reshape(3, 2)])
def test_as_matrix_casts_integers_to_float64(x):
    """Integer input comes out float64 (mutants 3, 5)."""
    m = as_matrix(x, 2, "X")
    assert m.dtype == np.float64
    np.testing.assert_array_equal(m, np.asarray(x, dtype=np.float64))


def test_as_matrix_shape_message_names_the_argument():
    """Mutant 8."""
    with _raises("Y must be 2-D, got shape (3,)"):
        as_matrix(np.zeros(3), None, "Y")


def test_as_matrix_columns_message():
    with _raises("Y must have 3 columns, got shape (2, 2)"):
        as_matrix(np.zeros((2, 2)), 3, "Y")


@pytest.mark.parametrize("bad", [np.nan, np.inf, -np.inf])
def test_as_matrix_non_finite_message_names_the_argument(bad):
    """Mutant 17."""
    with _raises("Y has non-finite entries (NaN or inf)"):
        as_matrix([[0.0, bad]], None, "Y")


# --- check_metadata ---------------------------------------------------------------------------


def test_check_metadata_mismatch_message_is_exact():
    """The full message with both values (mutants 2, 3, 5, 9, 10, 11, 12)."""
    with _raises(_mismatch("platform", "cartpole", "pendulum")):
        check_metadata({"platform": "cartpole"}, {"platform": "pendulum"})


def test_check_metadata_mismatch_message_pins_the_literal_text():
    message = (
        "the saved library was learned with featurizer_dim=26, this env has 30: "
        "a library does not transfer across platforms"
    )
    with _raises(message):
        check_metadata({"featurizer_dim": 26}, {"featurizer_dim": 30})


def test_check_metadata_matching_values_pass():
    """Equal values raise nothing (mutants 5, 9)."""
    check_metadata(
        {"platform": "cartpole", "featurizer_dim": 26},
        {"platform": "cartpole", "featurizer_dim": 26},
    )


def test_check_metadata_want_none_is_skipped_even_when_saved_differs():
    """``want is None`` skips a key that the saved metadata has (mutant 1)."""
    check_metadata({"platform": "cartpole"}, {"platform": None})


def test_check_metadata_key_missing_from_saved_is_skipped():
    """A wanted key the file lacks is skipped, no KeyError (mutant 1)."""
    check_metadata({}, {"platform": "pendulum"})
    check_metadata({"other": 1}, {"state_layout": (3, 4)})


def test_check_metadata_checks_the_present_key_with_a_value():
    """A key present on both sides with a value is compared (mutants 2, 3)."""
    with _raises(_mismatch("featurizer_dim", 26, 30)):
        check_metadata({"featurizer_dim": 26}, {"featurizer_dim": 30})


def test_check_metadata_skip_does_not_stop_the_later_keys():
    """After a ``None`` key and a missing key the next key is still checked (mutant 4)."""
    saved = {"platform": "cartpole", "featurizer_dim": 26}
    expected = {"platform": None, "state_layout": (4,), "featurizer_dim": 30}
    with _raises(_mismatch("featurizer_dim", 26, 30)):
        check_metadata(saved, expected)


def test_check_metadata_names_the_first_mismatch():
    saved = {"a": 1, "b": 2}
    with _raises(_mismatch("a", 1, 0)):
        check_metadata(saved, {"a": 0, "b": 0})


@pytest.mark.parametrize(
    "have, want",
    [([4, 2], (4, 2)), ((4, 2), [4, 2]), ([4, 2], [4, 2]), ((4, 2), (4, 2)), ([], ())],
)
def test_check_metadata_tuple_and_list_with_same_items_match(have, want):
    """A tuple and a list (JSON turns tuples into lists) compare by items (mutants 6, 7, 8)."""
    check_metadata({"state_layout": have}, {"state_layout": want})


def test_check_metadata_sequence_mismatch_reports_lists():
    """Both sides are shown as lists after the conversion (mutants 6, 7, 8)."""
    with _raises(_mismatch("state_layout", [4, 2], [4, 3])):
        check_metadata({"state_layout": (4, 2)}, {"state_layout": (4, 3)})


@pytest.mark.parametrize(
    "have, want, shown_have, shown_want",
    [
        (3, (3,), 3, [3]),  # a scalar never equals a one-item sequence (was a TypeError)
        ("ab", ("a", "b"), "ab", ["a", "b"]),  # a string is not split into characters
        ([3], 3, [3], 3),
    ],
)
def test_check_metadata_a_scalar_and_a_sequence_are_a_mismatch(have, want, shown_have, shown_want):
    with _raises(_mismatch("state_layout", shown_have, shown_want)):
        check_metadata({"state_layout": have}, {"state_layout": want})


def test_check_metadata_compares_arrays_by_items():
    """A saved file gives arrays back: equal items match, others name both sides as lists
    (an array ``want`` once raised numpy's "truth value is ambiguous" instead)."""
    check_metadata({"s": np.array([4, 2])}, {"s": (4, 2)})
    check_metadata({"s": [4, 2]}, {"s": np.array([4, 2])})
    with _raises(_mismatch("s", [4, 2], [4, 3])):
        check_metadata({"s": np.array([4, 2])}, {"s": np.array([4, 3])})
