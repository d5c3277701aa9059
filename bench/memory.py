"""Peak memory and time of a frame at 960×540, 1920×1080 and 3840×2160 (preview preset, Cornell
room), before and after the frame was tiled (issue 11), in one run; and the memory estimate's
terms against what each one alone measures.

Each render runs in a fresh process of this Python (tests/memory_probe.py), so its peak
anonymous resident memory (on Mesa llvmpipe the GPU's memory is the process's) is its own;
"frame memory" is that peak less the process's memory just before the render. "Before" is an older
commit (default b0b81f5, the last before the tiles) checked out into a temporary git worktree.

    .venv/bin/python bench/memory.py [--old COMMIT] [--skip-old]

Writes bench/results/memory.md and bench/results/memory.json.
"""
from __future__ import annotations

import argparse
import json
import os
import platform
import subprocess
import sys
import tempfile
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
RESULTS = REPO / "bench" / "results"
SIZES = ((960, 540), (1920, 1080), (3840, 2160))
DEFAULT_OLD = "b0b81f54eaf3d08efe4a48221fe2d6e07e2e976d"
SCENE = REPO / "sample_scenes" / "cornell_metals.blend"


def probe(repo: Path, blend: Path, preset: str, size) -> dict:
    proc = subprocess.run([sys.executable, str(REPO / "tests" / "memory_probe.py"), str(blend), preset,
                           str(size[0]), str(size[1]), str(repo)], capture_output=True, text=True,
                          timeout=3600)
    lines = [l for l in proc.stdout.splitlines() if l.startswith("RESULT ")]
    if not lines:
        return {"status": f"killed (exit {proc.returncode})", "peak": None, "before": None,
                "wall": None, "timings": {}, "estimate": {}}
    return json.loads(lines[-1][len("RESULT "):])


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--old", default=DEFAULT_OLD)
    parser.add_argument("--skip-old", action="store_true")
    args = parser.parse_args(argv)
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        old = Path(tmp) / "old"
        variants = [("after", REPO)]
        if not args.skip_old:
            subprocess.run(["git", "-C", str(REPO), "worktree", "add", "--detach", str(old), args.old],
                           check=True, capture_output=True)
            variants.insert(0, ("before", old))
        try:
            for size in SIZES:
                for label, repo in variants:
                    r = probe(repo, SCENE, "preview", size)   # a checkout from before 2026-12-24 calls it default
                    r.update(size=list(size), variant=label)
                    rows.append(r)
                    print(f"{size[0]}×{size[1]} {label}: {r['status']}, {_gib(_frame_bytes(r))} GiB, "
                          f"{_seconds(r.get('wall'))} s", flush=True)
        finally:
            if not args.skip_old:
                subprocess.run(["git", "-C", str(REPO), "worktree", "remove", "--force", str(old)],
                               capture_output=True)
    result = {"machine": f"{os.cpu_count()} cores, {platform.machine()}, Mesa llvmpipe",
              "scene": SCENE.name, "preset": "preview", "runs": rows}
    RESULTS.mkdir(parents=True, exist_ok=True)
    (RESULTS / "memory.json").write_text(json.dumps(result, indent=1) + "\n")
    (RESULTS / "memory.md").write_text(markdown(result))
    print((RESULTS / "memory.md").read_text())
    return 0


def _frame_bytes(r: dict):
    return r["peak"] - r["before"] if r.get("peak") else None


def _gib(nbytes) -> str:
    return "–" if nbytes is None else f"{nbytes / 2**30:.2f}"


def _seconds(value) -> str:
    return "–" if value is None else f"{value:.1f}"


def markdown(result: dict) -> str:
    lines = [f"# Frame memory and time by resolution ({result['scene']}, {result['preset']} preset; "
             f"{result['machine']})", "",
             "Frame memory: the process's peak anonymous resident memory during the render less its "
             "memory before it (tests/memory_probe.py; llvmpipe: GPU memory is host memory). "
             "Estimate: the engine's own (gi_addon/memory.py memory_parts). A FAILED row was refused by that "
             "commit's own memory check before rendering.", "",
             "| size | commit | status | frame memory (GiB) | estimate (GiB) | wall (s) | shading (s) | film (s) |",
             "|---|---|---|---|---|---|---|---|"]
    for r in result["runs"]:
        estimate = sum(r["estimate"].values()) if r.get("estimate") else None
        t = r.get("timings") or {}
        lines.append(f"| {r['size'][0]}×{r['size'][1]} | {r['variant']} | {r['status']} | "
                     f"{_gib(_frame_bytes(r))} | {_gib(estimate)} | {_seconds(r.get('wall'))} | "
                     f"{t.get('shading', 0.0):.1f} | {t.get('film', 0.0):.1f} |")
    after = [r for r in result["runs"] if r["variant"] == "after" and r.get("timings")]
    if after:
        big = after[-1]
        t = big["timings"]
        total = sum(t.get(k, 0.0) for k in ("upload", "shadows", "captures", "shading", "film", "write")) or 1
        lines += ["", f"Where the time goes at {big['size'][0]}×{big['size'][1]} (after): " +
                  ", ".join(f"{k} {100 * t.get(k, 0.0) / total:.0f} %"
                            for k in ("shading", "film", "captures", "shadows", "write", "upload"))]
    return "\n".join(lines) + "\n"


if __name__ == "__main__":
    sys.exit(main())
