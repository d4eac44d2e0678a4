"""The settings checks shared by the primitives', planner's and sensors' dataclasses."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pytest

from pile_task.config_checks import check_bool, check_non_negative, check_order, check_positive, check_triples


@dataclass
class _S:
    a: object = 1.0
    b: object = 2.0
    flag: object = True
    t: object = (1.0, 2.0, 3.0)


@pytest.mark.parametrize("value, ok", [(1.0, True), (3, True), (np.float32(0.5), True), (0.0, False),
                                       (-1.0, False), (float("nan"), False), (float("inf"), False),
                                       (True, False), ("1", False), (None, False)])
def test_positive(value, ok) -> None:
    s = _S(a=value)
    if ok:
        check_positive(s, ("a",))
    else:
        with pytest.raises(ValueError, match=r"expected _S\.a"):
            check_positive(s, ("a",))


def test_non_negative_takes_zero_and_refuses_below() -> None:
    check_non_negative(_S(a=0.0), ("a",))
    with pytest.raises(ValueError, match=r"expected _S\.a >= 0, got -0\.1"):
        check_non_negative(_S(a=-0.1), ("a",))


def test_bool_order_and_triples() -> None:
    check_bool(_S(), ("flag",))
    with pytest.raises(ValueError, match="a bool, got 'false'"):
        check_bool(_S(flag="false"), ("flag",))
    check_order(_S(), "a", "b")
    with pytest.raises(ValueError, match="a <= b"):
        check_order(_S(a=3.0), "a", "b")
    check_triples(_S(), ("t",))
    for bad in ((1.0, 2.0), (1.0, 0.0, 1.0), "abc", 5, (1.0, float("nan"), 1.0)):
        with pytest.raises(ValueError, match="as 3 numbers > 0"):
            check_triples(_S(t=bad), ("t",))


def test_value_checks_for_plain_arguments() -> None:
    from pile_task.config_checks import finite_number, integer_at_least

    assert finite_number("x", np.float32(0.5)) == 0.5
    assert integer_at_least("k", np.int64(3), 1) == 3
    for bad in (float("nan"), True, "1"):
        with pytest.raises(ValueError, match="expected x a finite number"):
            finite_number("x", bad)
    for bad in (0, 2.0, True, "3"):
        with pytest.raises(ValueError, match="expected k an integer >= 1"):
            integer_at_least("k", bad, 1)
