"""Names listed in a message: the first few, quoted, and how many more."""


def quoted_names(names, most):
    """'a', 'b' and 3 more: at most `most` of names (in their order), then the count of the rest."""
    names = list(names)
    shown = ", ".join(f"'{name}'" for name in names[:most])
    return shown + (f" and {len(names) - most} more" if len(names) > most else "")
