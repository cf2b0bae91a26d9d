"""Running an argparse recipe of ``recipes/`` in the test process, and reading its refusal."""

import runpy
import sys

import pytest


def run_recipe(monkeypatch, recipe: str, *args) -> None:
    """``python RECIPE ARGS...``, in this process (``sys.argv`` patched)."""
    monkeypatch.setattr(sys, "argv", [recipe, *args])
    runpy.run_path(recipe, run_name="__main__")


def refused(monkeypatch, capsys, recipe: str, *args) -> str:
    """The recipe's refusal: exit status 2 and one ``error: ...`` line (returned)."""
    capsys.readouterr()
    with pytest.raises(SystemExit) as exit_:
        run_recipe(monkeypatch, recipe, *args)
    err = capsys.readouterr().err.strip()
    assert exit_.value.code == 2 and err.startswith("error: ") and len(err.splitlines()) == 1, err
    return err
