from curved_glass_reflections.core.listing import quoted_names


def test_quoted_names_shows_the_first_few_and_counts_the_rest():
    assert quoted_names([], 3) == ""
    assert quoted_names(["A"], 3) == "'A'"
    assert quoted_names(["A", "B", "C"], 3) == "'A', 'B', 'C'"
    assert quoted_names(iter("ABCDE"), 3) == "'A', 'B', 'C' and 2 more"
