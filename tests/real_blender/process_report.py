"""What a finished Blender process said, for an assertion's message."""


def report(proc, tail=4000):
    """Its exit status and the last tail characters of its stdout and stderr (None: all of them)."""
    cut = slice(-tail, None) if tail else slice(None)
    return f"rc={proc.returncode}\n--- stdout ---\n{proc.stdout[cut]}\n--- stderr ---\n{proc.stderr[cut]}"
