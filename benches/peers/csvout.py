"""CSV output of the peers: whole or not at all (a temporary beside the target, then a
rename), so an interrupted or failing run leaves no half-written table to compare."""
import os
import sys
import tempfile


def check_csv_path(path):
    """A message naming `path` if a CSV cannot be written there, else None (checked
    before a run of minutes, not after)."""
    folder = os.path.dirname(os.path.abspath(path))
    if os.path.isdir(path):
        return f"--csv {path}: is a folder, want a file name"
    if not os.path.isdir(folder):
        return f"--csv {path}: no folder {folder}"
    if not os.access(folder, os.W_OK):
        return f"--csv {path}: folder {folder} is not writable"
    return None


def write_csv(path, header, rows):
    """Write `header` and the lines of `rows` (already formatted) to `path` atomically;
    exits naming the file if that fails (a full disk, say), leaving no temporary."""
    folder = os.path.dirname(os.path.abspath(path))
    tmp = None
    try:
        fd, tmp = tempfile.mkstemp(prefix=f".{os.path.basename(path)}.", suffix=".tmp", dir=folder)
        with os.fdopen(fd, "w") as f:
            f.write(header + "\n")
            for r in rows:
                f.write(r + "\n")
            f.flush()
            os.fsync(f.fileno())
        os.replace(tmp, path)
    except BaseException as e:
        # Interrupted or failed: no temporary left behind, the old file (if any) untouched.
        if tmp is not None and os.path.exists(tmp):
            os.unlink(tmp)
        if isinstance(e, OSError):
            sys.exit(f"writing {path}: {e}; nothing written")
        raise
