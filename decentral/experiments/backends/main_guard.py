"""Refuse worker processes started from the unguarded top level of a script.

decentral's workers are spawned (a fresh interpreter each; ``fork`` is unsafe with torch's
and MuJoCo's threads). A spawned worker first imports the parent's ``__main__`` script again
as ``__mp_main__``: top-level code outside ``if __name__ == "__main__":`` runs once more in
every worker, and a sweep there would start workers of its own, which multiprocessing
refuses, so each worker dies and every episode fails. :func:`check_main_guarded` finds that
call before any process starts.
"""

from __future__ import annotations

import ast
import sys
from pathlib import Path
from types import FrameType

from decentral.errors import ConfigError


def check_main_guarded() -> None:
    """A :class:`ConfigError` when this call runs at the top level of the ``__main__``
    script outside ``if __name__ == "__main__":`` and spawned workers would import that
    script again; nothing otherwise (an interactive session, ``python -c``, a notebook, a
    guarded call, a package's ``__main__``)."""
    main = sys.modules.get("__main__")
    name = getattr(getattr(main, "__spec__", None), "name", None)
    path = getattr(main, "__file__", None)
    if main is None or path is None or (name or "").rpartition(".")[2] == "__main__":
        return  # multiprocessing imports nothing again for these
    frame = _top_level_frame(vars(main))
    if frame is None:
        return  # not called from the script's top level (from a thread, say)
    guarded = _guarded_lines(path)
    if guarded is None or frame.f_lineno in guarded:
        return
    script = Path(path).name
    raise ConfigError(
        f"worker processes started from the top level of {script} (line {frame.f_lineno}): "
        f"each one imports {script} again and would run that line again; put the call "
        'under `if __name__ == "__main__":` (or use workers=1)'
    )


def _top_level_frame(main_globals: dict) -> FrameType | None:
    """The frame running the ``__main__`` module's top level, if it is on this stack."""
    frame = sys._getframe(1)
    while frame is not None:
        if frame.f_code.co_name == "<module>" and frame.f_globals is main_globals:
            return frame
        frame = frame.f_back
    return None


def _guarded_lines(path: str) -> set[int] | None:
    """The lines inside ``if __name__ == "__main__":`` blocks of the script at ``path``;
    None when it cannot be read (then nothing is refused)."""
    try:
        tree = ast.parse(Path(path).read_bytes())
    except (OSError, SyntaxError, ValueError):
        return None
    lines: set[int] = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.If) and _is_main_test(node.test) and node.body:
            lines.update(range(node.body[0].lineno, (node.body[-1].end_lineno or 0) + 1))
    return lines


def _is_main_test(test: ast.expr) -> bool:
    """``__name__ == "__main__"``, either way round."""
    if not (isinstance(test, ast.Compare) and [type(op) for op in test.ops] == [ast.Eq]):
        return False
    sides = (test.left, test.comparators[0])
    names = [side.id for side in sides if isinstance(side, ast.Name)]
    strings = [side.value for side in sides if isinstance(side, ast.Constant)]
    return names == ["__name__"] and strings == ["__main__"]


__all__ = ["check_main_guarded"]
