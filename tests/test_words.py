"""The two-sided verdict words (harness.analysis.words) on hand-made intervals: zero first, then the paper's value."""

import math

from harness.analysis import words


def test_a_difference_is_read_zero_first_then_against_the_papers_value_on_both_sides():
    paper = 0.19
    assert words.difference_word(-0.11, 0.15, paper) == words.NO_DIFFERENCE  # contains 0 (and not the paper's value)
    assert words.difference_word(-0.05, 0.30, paper) == words.NO_DIFFERENCE  # contains both: zero is checked first
    assert words.difference_word(0.10, 0.30, paper) == words.CONSISTENT
    assert words.difference_word(0.31, 0.87, paper) == words.LARGER  # three times the paper's is not "reproduced"
    assert words.difference_word(0.06, 0.15, paper) == words.SMALLER
    assert words.difference_word(-0.87, -0.37, paper) == words.OPPOSITE
    assert words.difference_word(math.nan, 0.2, paper) == words.NOT_TESTABLE


def test_a_difference_without_a_paper_value_says_only_which_way():
    assert words.difference_word(0.1, 0.3) == "better" and words.difference_word(-0.3, -0.1) == "worse"
    assert words.difference_word(-0.3, 0.1) == words.NO_DIFFERENCE


def test_a_level_is_consistent_only_with_the_papers_value_inside():
    assert words.level_word(0.84, 1.0, 0.96) == words.CONSISTENT
    assert words.level_word(0.97, 0.99, 0.96) == words.HIGHER and words.level_word(0.07, 0.55, 0.96) == words.LOWER
    assert words.level_word(0.0129, 0.0142, 0.0145, distance=True) == words.CLOSER
    assert words.level_word(0.028, 0.049, 0.0145, distance=True) == words.FARTHER


def test_a_null_claim_and_an_ordering():
    assert words.null_word(-0.1, 0.2) == words.NULL_HOLDS and words.null_word(0.01, 0.2) == words.NULL_FAILS
    assert words.ordering_word([(0.6, 0.9), (0.55, 0.8)]) == words.ORDER_AS
    assert words.ordering_word([(0.6, 0.9), (0.3, 0.8)]) == words.ORDER_UNRESOLVED
    assert words.ordering_word([(0.6, 0.9), (0.1, 0.4)]) == words.ORDER_UNLIKE
    assert words.ordering_word([]) == words.NOT_TESTABLE


def test_the_named_interval_is_the_wider_of_the_two_and_ignores_an_undefined_one():
    assert words.named_interval(-0.108, 0.116, -0.114, 0.146) == (-0.114, 0.146)
    assert words.named_interval(0.57, 0.85, math.nan, math.nan) == (0.57, 0.85)
    assert all(math.isnan(v) for v in words.named_interval(math.nan, math.nan))
