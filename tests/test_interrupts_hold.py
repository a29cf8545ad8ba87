"""Importing the command module again while a command runs (``python -m senmp.cli`` runs it
as ``__main__``; an extension importing ``senmp.cli`` makes a second copy) must not hold
Ctrl-C again: it would be deferred for the rest of the command."""

from __future__ import annotations

from senmp import interrupts


def test_hold_if_command_inside_a_running_command_holds_nothing(monkeypatch) -> None:
    monkeypatch.setattr(interrupts, "is_command", lambda: True)
    with interrupts.handling():
        interrupts.release()
        interrupts.hold_if_command()  # what `import senmp.cli` does at its first line
        held = interrupts._held
        interrupts.release()
    assert held is False
