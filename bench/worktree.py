"""A past commit's code beside this checkout's, for benches that compare the two in one run.

`baseline_tree` makes (once) a git worktree of a commit; `run_in_tree` runs Python code in a
subprocess that imports the packages of a tree: this checkout through its editable installs, a
worktree through PYTHONPATH set to its src/<package> folders. The code leaves its figures in a
dict `result`; the files of our packages it imported must all lie in the tree (checked), so a
bench never times this checkout's code as the baseline's.
"""

import json
import os
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def baseline_tree(path: Path, commit: str) -> Path:
    """A git worktree of `commit` at `path` (added when missing)."""
    if not (path / 'src').is_dir():
        subprocess.run(['git', '-C', str(ROOT), 'worktree', 'add', '--detach', str(path),
                        commit], check=True, capture_output=True)
    return path


# Appended to a run's code: `result` and the files of our packages imported, one JSON line.
_REPORT = """
import json as _json, sys as _sys
result['modules'] = sorted(m.__file__ for n, m in list(_sys.modules.items())
                           if n.split('.')[0].startswith('mi_') and getattr(m, '__file__', None))
print(_json.dumps(result))
"""


def run_in_tree(tree: Path, code: str, args: list[str]) -> dict:
    """Run `code` (which sets a dict `result`) with argv `args` by the code of `tree`;
    `result`, with its `modules`."""
    env = {k: v for k, v in os.environ.items() if k != 'PYTHONPATH'}
    if tree.resolve() != ROOT:
        env['PYTHONPATH'] = os.pathsep.join(
            str(p.parent.parent) for p in sorted((tree / 'src').glob('*/*/__init__.py'))
            if p.parent.name == p.parent.parent.name)
    done = subprocess.run([sys.executable, '-c', code + _REPORT, *args], env=env, check=True,
                          capture_output=True, text=True, cwd=tree)
    result = json.loads(done.stdout.splitlines()[-1])
    foreign = [m for m in result['modules'] if not Path(m).resolve().is_relative_to(
        tree.resolve())]
    if foreign:
        raise SystemExit(f'the run of {tree} imported modules outside it: {foreign[:3]}')
    return result
