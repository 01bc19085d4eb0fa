"""The one "is this a usable number" check (autopilot/validation.py) that sim and missions share."""

import math
from fractions import Fraction

import numpy as np
import pytest

from autopilot.validation import is_finite_number, is_number, is_positive_number


@pytest.mark.parametrize(("value", "number", "positive"), [
    (1, True, True), (2.5, True, True), (0, True, False), (-1.0, True, False), (math.inf, True, False),
    (math.nan, True, False), (True, False, False), (False, False, False), ("3", False, False),
    (None, False, False),
])
def test_the_one_finite_positive_check_refuses_bools(value, number, positive):
    assert is_number(value) is number and is_positive_number(value) is positive


@pytest.mark.parametrize(("value", "number", "finite", "positive"), [
    (3, True, True, True), (-2.5, True, True, False), (0.0, True, True, False),
    (-math.inf, True, False, False), (math.nan, True, False, False),
    (np.float64(0.5), True, True, True), (np.int64(7), True, True, True), (np.float32(-1), True, True, False),
    (np.float64(np.nan), True, False, False), (Fraction(1, 3), True, True, True),
    (10**400, True, False, False),  # an int no float holds is not a finite number
    (True, False, False, False), (np.bool_(True), False, False, False), (1 + 0j, False, False, False),
    ("1", False, False, False), (b"1", False, False, False), ([1.0], False, False, False),
    (np.array(1.0), False, False, False), (None, False, False, False),
])
def test_numbers_are_reals_but_not_bools(value, number, finite, positive):
    assert is_number(value) is number
    assert is_finite_number(value) is finite
    assert is_positive_number(value) is positive
