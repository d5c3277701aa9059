"""The project's two set-up commands, for a fresh machine with Python 3.11 and pip:

    python3 dev.py render          # render the sample Cornell room to renders/ (EXR with all passes + PNG)
    python3 dev.py test            # run the whole test suite (what CI runs)
    python3 dev.py test --quick    # the inner loop: every module and method once, at small sizes
    python3 dev.py docs            # write the README's table of settings from their declaration

Both create (or reuse) the virtual environment .venv with the pinned requirements.txt; the
environment is reinstalled only when requirements.txt changes.
"""
from __future__ import annotations

import hashlib
import os
import subprocess
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent
VENV = ROOT / ".venv"
PYTHON = VENV / "bin" / "python"
STAMP = VENV / ".requirements.sha256"


def ensure_venv() -> None:
    wanted = hashlib.sha256((ROOT / "requirements.txt").read_bytes()).hexdigest()
    if PYTHON.exists() and STAMP.exists() and STAMP.read_text().strip() == wanted:
        return
    if sys.version_info[:2] != (3, 11):
        print(f"note: bpy 5.0.1 needs Python 3.11; this is {sys.version.split()[0]}", file=sys.stderr)
    if not PYTHON.exists():
        subprocess.run([sys.executable, "-m", "venv", str(VENV)], check=True)
    subprocess.run([str(PYTHON), "-m", "pip", "install", "--quiet", "--disable-pip-version-check",
                    "-r", str(ROOT / "requirements.txt")], check=True)
    STAMP.write_text(wanted)


def main(argv: list[str]) -> int:
    command = argv[0] if argv else ""
    if command not in ("render", "test", "docs"):
        print(__doc__)
        return 2
    if command == "docs":
        return write_settings_table()
    ensure_venv()
    env = dict(os.environ, PYTHONUNBUFFERED="1")
    if command == "render":
        out = ROOT / "renders"
        start = time.perf_counter()
        rc = subprocess.run([str(PYTHON), "-m", "gi_addon", "render",
                             str(ROOT / "sample_scenes" / "cornell_metals.blend"),
                             "-o", str(out / "cornell_metals.exr"), "-o", str(out / "cornell_metals.png"),
                             *argv[1:]], cwd=ROOT, env=env).returncode
        if rc == 0:
            print(f"done in {time.perf_counter() - start:.1f} s: {out / 'cornell_metals.exr'} (all passes), "
                  f"{out / 'cornell_metals.png'}")
        return rc
    args = argv[1:]
    return subprocess.run([str(PYTHON), "-m", "pytest", "-q", str(ROOT / "tests"), *args],
                          cwd=ROOT, env=env).returncode


TABLE_START = "<!-- settings table: made by `python3 dev.py docs` from gi_addon/core/quality.py -->"
TABLE_END = "<!-- end of settings table -->"


def settings_table_in(readme: str) -> tuple[str, str]:
    """(the README's settings table, the one the knobs' declaration makes)."""
    from gi_addon.core import quality      # pure Python: no bpy, no virtual environment needed
    start = readme.index(TABLE_START) + len(TABLE_START)
    return readme[start:readme.index(TABLE_END)].strip(), quality.settings_table()


def write_settings_table() -> int:
    path = ROOT / "README.md"
    readme = path.read_text(encoding="utf-8")
    current, made = settings_table_in(readme)
    if current == made:
        print("README.md: the settings table is up to date")
        return 0
    start = readme.index(TABLE_START) + len(TABLE_START)
    path.write_text(readme[:start] + "\n" + made + "\n" + readme[readme.index(TABLE_END):], encoding="utf-8")
    print("README.md: the settings table written from gi_addon/core/quality.py")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
