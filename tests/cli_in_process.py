"""Running the shadowcheck CLI inside the test process (faster than a subprocess)."""

import contextlib
import io


def run(args) -> tuple[int, str, str]:
    """(exit code, stdout, stderr) of `shadowcheck ARGS`."""
    from shadowcheck.cli import main

    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        try:
            main(list(args))
            code = 0
        except SystemExit as exc:
            code = exc.code if isinstance(exc.code, int) else 1
    return code, out.getvalue(), err.getvalue()
