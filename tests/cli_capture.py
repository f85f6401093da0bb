"""Helpers the hostile-input tests share: run a command's ``main`` in this process and capture
what it says, check that it failed with one line, and build a small grid store."""

from __future__ import annotations

import contextlib
import io
import json


def call_main(main, argv, stop_at: type[BaseException] | None = None):
    """``(exit status, stderr)`` of an in-process CLI ``main(argv)``; ``("work", "")`` when it
    raised ``stop_at`` (a test's marker that the command got past its checks to real work)."""
    err = io.StringIO()
    with contextlib.redirect_stderr(err), contextlib.redirect_stdout(io.StringIO()):
        try:
            rc = main(argv)
        except SystemExit as e:
            rc = e.code
        except BaseException as e:
            if stop_at is not None and isinstance(e, stop_at):
                return "work", ""
            raise
    return rc, err.getvalue()


def assert_one_line(rc, err, *words):
    """Exit status 2 and one line on stderr (no traceback) that contains each of ``words``."""
    assert rc == 2, (rc, err)
    assert err.count("\n") == 1 and "Traceback" not in err, err
    for w in words:
        assert w in err, (w, err)


def small_store(tmp_path, table):
    """A 4-shard grid store whose manifest holds ``table`` as its checksum table (``...``: none)."""
    from slip_env.sweep.store import ShardStore

    root = tmp_path / "store"
    root.mkdir(exist_ok=True)
    manifest = {"n_runs": 16, "shard_runs": 4, "n_shards": 4, "shape": {"w_k": 2, "w_theta": 2, "w_f": 2, "e_ref_j": 2}}
    if table is not ...:
        manifest["shard_sha256"] = table
    (root / "manifest.json").write_text(json.dumps(manifest))
    return ShardStore(root, 4, lambda i: 4)
