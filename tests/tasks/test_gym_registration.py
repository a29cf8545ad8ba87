"""The Gymnasium environments are registered by ``import senmp`` and found by
``gymnasium.make("senmp:<id>")`` with no senmp import at all (fresh interpreters)."""

from __future__ import annotations

import subprocess
import sys

import pytest

from senmp.tasks.envs import DOUBLE_POLE, ENVS, NAVIGATION


def python(code: str) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                          timeout=300)


MAKE = ("e = gymnasium.make({id!r}, render_mode='rgb_array'); o, _ = e.reset(seed=0); "
        "f = e.render(); assert f.dtype.name == 'uint8' and f.ndim == 3, f; "
        "print(e.spec.id, e.spec.max_episode_steps)")


@pytest.mark.parametrize("env_id", [DOUBLE_POLE, NAVIGATION])
def test_no_senmp_import_needed(env_id):
    """Gymnasium imports the module named before the colon; nothing else is imported."""
    code = ("import sys, gymnasium; assert 'senmp' not in sys.modules; "
            + MAKE.format(id=f"senmp:{env_id}"))
    done = python(code)
    assert done.returncode == 0, done.stderr
    assert done.stdout.split() == [env_id, str(ENVS[env_id]["max_episode_steps"])]


@pytest.mark.parametrize("first", ["import senmp", "import senmp.tasks.envs"])
def test_import_senmp_registers_both(first):
    code = (f"{first}; import gymnasium; "
            + "; ".join(MAKE.format(id=env_id) for env_id in (DOUBLE_POLE, NAVIGATION)))
    done = python(code)
    assert done.returncode == 0, done.stderr
    assert "NamespaceNotFound" not in done.stderr and done.stdout.count("senmp/") == 2


def test_registration_does_not_import_the_tasks():
    """Registering is cheap: the environments' modules load only when one is made."""
    done = python("import sys, senmp; print(sorted(m for m in sys.modules "
                  "if m.startswith('senmp.tasks.')))")
    assert done.returncode == 0, done.stderr
    assert "double_pole" not in done.stdout and "navigation" not in done.stdout
