"""The project's two set-up commands, for a fresh machine with Python 3.11 and pip:

    python3 dev.py render   # render the sample Cornell room to renders/ (EXR with all passes + PNG)
    python3 dev.py test     # run the whole test suite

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
    if command not in ("render", "test"):
        print(__doc__)
        return 2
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
    return subprocess.run([str(PYTHON), "-m", "pytest", "-q", str(ROOT / "tests"), *argv[1:]],
                          cwd=ROOT, env=env).returncode


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
