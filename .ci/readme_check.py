#!/usr/bin/env python3
"""Runs every command block of README.md and of the user guide, and checks the output they show (issues 22, 27).

Usage: readme_check.py [--python PY] [--self-test] [--readme FILE ...] [--dzlab BIN]
                       [--replace OLD NEW ...] [--only N ...] [--skip N ...] [--list]

The files: README.md, then the chapters of the user guide in the order of docs/guide/SUMMARY.md
(every `[title](file.md)` link there; a chapter file that SUMMARY.md does not list is an error, so
no page escapes the check). `--readme FILE` (repeatable) checks those files instead. Blocks are
numbered 1, 2, ... over all the files in that order (`--list` shows the numbers).

What it does, file by file, in each file's order, from the repository root:
  - Every fenced block is found (``` or ~~~ fences at the start of a line); its info string is
    `LANG [DIRECTIVE [REASON]]`.
  - ```sh blocks: the block's text, `\\` continuations joined into one command each, runs as one
    `bash -euo pipefail` script (so a `cd` or a variable carries to the block's next lines, not to
    other blocks). A failing command is reported with its file and line.
  - ```python blocks of one file run, in order, in one interpreter (`--python`, default this one)
    sharing one namespace, as a reader pastes a page's blocks into one session: the Monte Carlo
    block uses the `sc` of the block before it. Each file has its own session. A block whose
    exception escapes stops the Python blocks after it in its file.
  - A ```text block whose opening fence follows a runnable block's closing fence with nothing but
    blank lines between (in the same file) is that block's expected stdout. It is compared line by line (trailing
    spaces and trailing blank lines ignored); a line that is exactly `...` matches any number of
    lines, trycmd's convention. A mismatch prints a unified diff and fails the check.
  - `sh norun REASON` / `python norun REASON`: the block is not run, and is listed with its reason
    (a norun without a reason is an error). `sh requires=PROG[,PROG] [REASON]`: the block runs only
    when every PROG is on PATH; otherwise it is listed as skipped, naming the missing program.
    Blocks of other languages (toml, text not attached to a block) are listed as data.
    Nothing is skipped without a line saying so.

Environment of the blocks (documented substitutions, nothing else is rewritten):
  - the placeholder `/path/to/dzlab` in a block is replaced by the binary's absolute path
    (`--dzlab`, default target/release/dzlab of the checkout); `--replace OLD NEW` adds a literal
    replacement (for local runs, e.g. `--replace 'cargo build --release' 'cargo build --release
    -p dzlab'`; every replacement made is printed);
  - PATH starts with the directory of `--python`, so `python3` in a sh block is that venv's;
  - MPLBACKEND=Agg (plt.show() draws nothing and returns);
  - TMPDIR is a fresh temporary folder, removed at the end (so `mktemp -d` in a block lands
    there).

Outputs: the blocks' commands write under out/. dzlab refuses a non-empty folder without a dzlab
manifest, so the check starts from a clean out/: if out/ (under the repository root) exists, it is
removed when it holds nothing but dzlab output folders (each entry a directory with a
manifest.json, no symlinks); otherwise the check stops with an error before running anything.
The folders are left after the check for inspection.

--self-test: first runs this check (a subprocess, only the blocks the expected outputs need) on a
copy of the first file that has a checked expected output, with one expected-output line
deliberately altered, and asserts that it fails on that block's output; then runs the real check.

Exit status: 0 all blocks ran and matched; 1 a block failed or its output did not match (or the
self-test did not see the failure it expected); 2 a usage or setup error (a file malformed, a
chapter missing from SUMMARY.md, out/ holds something else).
Python standard library only.
"""

from __future__ import annotations

import argparse
import difflib
import json
import os
import re
import shutil
import subprocess
import sys
import tempfile
import time
from dataclasses import dataclass, field
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
PLACEHOLDER = "/path/to/dzlab"
RUNNABLE = ("sh", "python")
MISMATCH = "OUTPUT MISMATCH"  # the self-test looks for this marker


class SetupError(Exception):
    pass


@dataclass
class Block:
    index: int  # 1-based, over all fenced blocks of all the files checked
    line: int  # line of the opening fence in its file (1-based)
    end_line: int  # line of the closing fence
    info: str
    lang: str
    directive: str  # "" | "norun" | "requires=..."
    reason: str
    body: list[str]
    expected: Block | None = None  # the ```text block right after it
    expected_of: Block | None = None  # for a ```text block: the block it is the output of
    file: str = "README.md"  # the file, as shown (relative to the repository root when inside it)

    @property
    def body_line(self) -> int:
        return self.line + 1

    def label(self) -> str:
        return f"block {self.index} ({self.file}:{self.line}, ```{self.lang}{' ' + self.directive if self.directive else ''})"


@dataclass
class Result:
    block: Block
    status: str  # "ok" | "failed" | "mismatch" | "skipped" | "not run"
    seconds: float = 0.0
    note: str = ""
    stdout: str = ""
    stderr: str = ""
    replacements: list[str] = field(default_factory=list)


FENCE = re.compile(r"^( {0,3})(`{3,}|~{3,})(.*)$")


def parse(text: str, file: str = "README.md", first_index: int = 1) -> list[Block]:
    """The fenced blocks of one file, numbered from `first_index`."""
    lines = text.split("\n")
    blocks: list[Block] = []
    i = 0
    while i < len(lines):
        m = FENCE.match(lines[i])
        if not m:
            i += 1
            continue
        indent, fence, info = m.group(1), m.group(2), m.group(3).strip()
        if fence[0] == "`" and "`" in info:
            i += 1  # not a fence (inline code)
            continue
        start = i
        body: list[str] = []
        i += 1
        close = re.compile(r"^ {0,3}" + re.escape(fence[0]) + "{" + str(len(fence)) + r",}\s*$")
        while i < len(lines) and not close.match(lines[i]):
            body.append(lines[i][len(indent):] if lines[i].startswith(indent) else lines[i].lstrip())
            i += 1
        if i >= len(lines):
            raise SetupError(f"{file} line {start + 1}: fenced block never closed")
        parts = info.split(None, 1)
        lang = parts[0] if parts else ""
        rest = parts[1] if len(parts) > 1 else ""
        directive, reason = "", ""
        if rest:
            d = rest.split(None, 1)
            if d[0] == "norun" or d[0].startswith("requires="):
                directive, reason = d[0], (d[1].strip() if len(d) > 1 else "")
            else:
                reason = rest
        if directive == "norun" and not reason:
            raise SetupError(f"{file} line {start + 1}: ```{info}: norun needs a reason in the info string")
        if directive.startswith("requires=") and not directive[len("requires="):]:
            raise SetupError(f"{file} line {start + 1}: ```{info}: requires= names no program")
        blocks.append(Block(first_index + len(blocks), start + 1, i + 1, info, lang, directive, reason, body,
                            file=file))
        i += 1
    # Expected outputs: a ```text block right after a sh/python block (only blank lines between).
    for prev, b in zip(blocks, blocks[1:]):
        if b.info == "text" and prev.lang in RUNNABLE:
            between = lines[prev.end_line : b.line - 1]
            if all(not s.strip() for s in between):
                prev.expected, b.expected_of = b, prev
    return blocks


def match_lines(expected: list[str], actual: list[str]) -> bool:
    """Line-by-line match; an expected line `...` matches any number (0 or more) of lines."""
    memo: dict[tuple[int, int], bool] = {}

    def go(i: int, j: int) -> bool:
        key = (i, j)
        if key in memo:
            return memo[key]
        if i == len(expected):
            r = j == len(actual)
        elif expected[i] == "...":
            r = go(i + 1, j) or (j < len(actual) and go(i, j + 1))
        else:
            r = j < len(actual) and expected[i] == actual[j] and go(i + 1, j + 1)
        memo[key] = r
        return r

    sys.setrecursionlimit(max(sys.getrecursionlimit(), 4 * (len(expected) + len(actual)) + 100))
    return go(0, 0)


def normalise(text: str) -> list[str]:
    lines = [s.rstrip() for s in text.split("\n")]
    while lines and not lines[-1]:
        lines.pop()
    return lines


def substitute(text: str, dzlab: Path, replace: list[tuple[str, str]]) -> tuple[str, list[str]]:
    done = []
    pairs = [(PLACEHOLDER, str(dzlab))] + replace
    for old, new in pairs:
        if old in text:
            n = text.count(old)
            text = text.replace(old, new)
            done.append(f"{old!r} -> {new!r} ({n}x)")
    return text, done


def sh_script(b: Block, text: str) -> str:
    """The block as one bash script: continuations joined, each command tagged with its file's line."""
    src = text.split("\n")
    out = [f'trap \'echo "{b.file}:$__readme_line: command failed (exit $?)" >&2\' ERR']
    k = 0
    while k < len(src):
        first = k
        cmd = src[k]
        while cmd.endswith("\\") and k + 1 < len(src):
            k += 1
            cmd = cmd[:-1] + " " + src[k].lstrip()
        k += 1
        if cmd.strip() and not cmd.lstrip().startswith("#"):
            out.append(f"__readme_line={b.body_line + first}")
        out.append(cmd)
    return "\n".join(out) + "\n"


PY_DRIVER = r'''
import json, os, sys, time, traceback
blocks = json.load(open(sys.argv[1]))
status = open(sys.argv[2], "w")
g = {"__name__": "__main__"}
for b in blocks:
    sys.stdout.flush()
    fd = os.open(b["stdout"], os.O_WRONLY | os.O_CREAT | os.O_TRUNC)
    saved = os.dup(1)
    os.dup2(fd, 1)
    os.close(fd)
    ok, t0 = True, time.perf_counter()
    try:
        # Padded so that tracebacks give the file's line numbers.
        exec(compile("\n" * (b["line"] - 1) + b["code"], b["file"], "exec"), g)
    except (Exception, SystemExit):
        ok = False
        sys.stdout.flush()
        traceback.print_exc()
    finally:
        sys.stdout.flush()
        os.dup2(saved, 1)
        os.close(saved)
    status.write(json.dumps({"index": b["index"], "ok": ok, "seconds": time.perf_counter() - t0}) + "\n")
    status.flush()
    if not ok:
        break
'''


def clean_out(root: Path) -> None:
    out = root / "out"
    if not out.exists() and not out.is_symlink():
        return
    if out.is_symlink() or not out.is_dir():
        raise SetupError(f"{out} is not a plain folder: not removing it (move it away)")
    bad = []
    for e in sorted(out.iterdir()):
        if e.is_symlink() or not e.is_dir() or not (e / "manifest.json").is_file():
            bad.append(e.name)
    if bad:
        raise SetupError(
            f"{out} holds entries that are not dzlab output folders (no manifest.json): "
            f"{', '.join(bad[:5])}{' …' if len(bad) > 5 else ''}; not removing it (move them away)"
        )
    shutil.rmtree(out)
    print(f"removed {out} (dzlab output folders only) to start clean")


GUIDE = ROOT / "docs" / "guide"
SUMMARY_LINK = re.compile(r"\]\(([^)#\s]+\.md)(?:#[^)]*)?\)")


def shown(path: Path) -> str:
    """A file's name as the check prints it: relative to the repository root when inside it."""
    try:
        return str(path.resolve().relative_to(ROOT))
    except ValueError:
        return str(path.resolve())


def default_files() -> list[Path]:
    """README.md, then every chapter of docs/guide/SUMMARY.md in its order (each once)."""
    files = [ROOT / "README.md"]
    summary = GUIDE / "SUMMARY.md"
    if not summary.is_file():
        return files
    listed: list[Path] = []
    for m in SUMMARY_LINK.finditer(summary.read_text(encoding="utf-8")):
        p = (GUIDE / m.group(1)).resolve()
        if not p.is_file():
            raise SetupError(f"{shown(summary)}: `{m.group(1)}` does not exist")
        if p not in listed:
            listed.append(p)
    unlisted = sorted(shown(p) for p in GUIDE.glob("*.md") if p.name != "SUMMARY.md" and p.resolve() not in listed)
    if unlisted:
        raise SetupError(f"{shown(summary)} does not list {', '.join(unlisted)}: add the chapter (its blocks run)")
    return files + listed


def parse_files(paths: list[Path]) -> list[Block]:
    """The blocks of every file, numbered over all of them in order."""
    blocks: list[Block] = []
    for p in paths:
        blocks += parse(p.read_text(encoding="utf-8"), shown(p), len(blocks) + 1)
    return blocks


def run_check(args: argparse.Namespace) -> int:
    root = ROOT
    files = [Path(f).resolve() for f in args.readme] if args.readme else default_files()
    blocks = parse_files(files)
    dzlab = Path(args.dzlab).resolve()
    python = Path(args.python).absolute()
    only = set(args.only or [])

    selected: set[int] = set()
    for b in blocks:
        if b.lang not in RUNNABLE:
            continue
        if args.only_checked:
            if b.expected is not None:
                selected.add(b.index)
                if b.lang == "python":  # the session's earlier blocks (same file) define its names
                    selected |= {p.index for p in blocks if p.lang == "python" and p.file == b.file and p.index < b.index}
        elif not only or b.index in only:
            selected.add(b.index)

    results: dict[int, Result] = {}
    for b in blocks:
        if b.lang not in RUNNABLE:
            continue
        if b.directive == "norun":
            results[b.index] = Result(b, "skipped", note=f"norun: {b.reason}")
        elif b.directive.startswith("requires="):
            missing = [p for p in b.directive[len("requires="):].split(",") if shutil.which(p) is None]
            if missing:
                results[b.index] = Result(b, "skipped", note=f"{', '.join(missing)} not on PATH"
                                          + (f" ({b.reason})" if b.reason else ""))
        if b.index not in results and b.index in args.skip:
            results[b.index] = Result(b, "skipped", note="--skip on the command line")
        if b.index not in results and b.index not in selected:
            results[b.index] = Result(b, "not run", note="not selected (--only / --only-checked)")

    if args.list:
        for b in blocks:
            print(describe(b, results.get(b.index)))
        return 0

    if not dzlab.is_file():
        raise SetupError(f"{dzlab}: no dzlab binary (cargo build --release -p dzlab)")
    if not python.is_file():
        raise SetupError(f"{python}: no such Python (--python)")
    clean_out(root)

    t_all = time.perf_counter()
    with tempfile.TemporaryDirectory(prefix="readme-check-") as tmp:
        tmpdir = Path(tmp)
        blocktmp = tmpdir / "tmp"
        blocktmp.mkdir()
        env = dict(os.environ)
        env["PATH"] = f"{python.parent}{os.pathsep}{env.get('PATH', '')}"
        env["MPLBACKEND"] = "Agg"
        env["TMPDIR"] = str(blocktmp)
        env.pop("PYTHONPATH", None)

        py_done: dict[int, Result] = {}
        py_started: set[str] = set()
        for b in blocks:
            if b.lang not in RUNNABLE or b.index in results:
                continue
            if b.lang == "sh":
                results[b.index] = run_sh(b, root, env, dzlab, args.replace, args.timeout, tmpdir)
            else:
                if b.file not in py_started:  # the file's whole session once, at its first block's turn
                    py_started.add(b.file)
                    py_blocks = [p for p in blocks if p.lang == "python" and p.file == b.file and p.index not in results]
                    py_done.update(run_python(py_blocks, root, env, python, dzlab, args.replace, args.timeout, tmpdir))
                results[b.index] = py_done[b.index]
            r = results[b.index]
            if r.status == "ok" and b.expected is not None:
                check_output(r)
            print(f"{describe(b, r)}", flush=True)
            if r.status in ("failed", "mismatch"):
                show_failure(r)
    total = time.perf_counter() - t_all

    print(f"\n== blocks of {', '.join(dict.fromkeys(b.file for b in blocks))}")
    for b in blocks:
        print("  " + describe(b, results.get(b.index)))
    failed = [r for r in results.values() if r.status in ("failed", "mismatch")]
    ran = [r for r in results.values() if r.status in ("ok", "failed", "mismatch")]
    skipped = [r for r in results.values() if r.status == "skipped"]
    checked = [r for r in ran if r.block.expected is not None]
    print(
        f"README and guide check: {len(ran)} blocks run ({len(checked)} with expected output), {len(skipped)} skipped "
        f"(listed above with their reasons), {len(failed)} failed; {total:.1f} s"
    )
    return 1 if failed else 0


def describe(b: Block, r: Result | None) -> str:
    head = b.label()
    if b.lang in RUNNABLE and r is None:
        return f"{head}: to run" + (f", output checked against block {b.expected.index}" if b.expected else "")
    if b.lang in RUNNABLE and r is not None:
        s = f"{head}: {r.status}"
        if r.status in ("ok", "failed", "mismatch"):
            s += f" in {r.seconds:.2f} s"
            if b.expected is not None:
                s += f", output checked against block {b.expected.index}"
        if r.note:
            s += f" — {r.note}"
        if r.replacements:
            s += f" [replaced: {'; '.join(r.replacements)}]"
        return s
    if b.expected_of is not None:
        return f"{head}: expected output of block {b.expected_of.index}"
    return f"{head}: data, not a command block"


def run_sh(b: Block, root: Path, env: dict, dzlab: Path, replace, timeout: float, tmpdir: Path) -> Result:
    text, done = substitute("\n".join(b.body), dzlab, replace)
    script = tmpdir / f"block{b.index}.sh"
    script.write_text(sh_script(b, text))
    t0 = time.perf_counter()
    try:
        p = subprocess.run(["bash", "-euo", "pipefail", str(script)], cwd=root, env=env,
                           capture_output=True, text=True, timeout=timeout)
    except subprocess.TimeoutExpired as e:
        return Result(b, "failed", time.perf_counter() - t0, f"timed out after {timeout:.0f} s",
                      _s(e.stdout), _s(e.stderr), done)
    dt = time.perf_counter() - t0
    status = "ok" if p.returncode == 0 else "failed"
    note = "" if p.returncode == 0 else f"exit status {p.returncode}"
    return Result(b, status, dt, note, p.stdout, p.stderr, done)


def _s(x) -> str:
    if x is None:
        return ""
    return x.decode(errors="replace") if isinstance(x, bytes) else x


def run_python(blocks: list[Block], root: Path, env: dict, python: Path, dzlab: Path, replace,
               timeout: float, tmpdir: Path) -> dict[int, Result]:
    spec, subs = [], {}
    for b in blocks:
        code, done = substitute("\n".join(b.body), dzlab, replace)
        subs[b.index] = done
        spec.append({"index": b.index, "line": b.body_line, "code": code + "\n", "file": b.file,
                     "stdout": str(tmpdir / f"block{b.index}.out")})
    session = blocks[0].index if blocks else 0  # one session per file: its files named by its first block
    (tmpdir / f"py{session}.json").write_text(json.dumps(spec))
    (tmpdir / "driver.py").write_text(PY_DRIVER)
    status_file = tmpdir / f"py{session}.status"
    t0 = time.perf_counter()
    note = ""
    try:
        p = subprocess.run([str(python), str(tmpdir / "driver.py"), str(tmpdir / f"py{session}.json"), str(status_file)],
                           cwd=root, env=env, capture_output=True, text=True, timeout=timeout)
        stderr = p.stderr
        if p.returncode != 0:
            note = f"the Python session exited with status {p.returncode}"
    except subprocess.TimeoutExpired as e:
        stderr = _s(e.stderr)
        note = f"the Python session timed out after {timeout:.0f} s"
    wall = time.perf_counter() - t0
    statuses = {}
    if status_file.exists():
        for line in status_file.read_text().splitlines():
            s = json.loads(line)
            statuses[s["index"]] = s
    out: dict[int, Result] = {}
    for b in blocks:
        s = statuses.get(b.index)
        stdout_file = tmpdir / f"block{b.index}.out"
        stdout = stdout_file.read_text(errors="replace") if stdout_file.exists() else ""
        if s is None:
            out[b.index] = Result(b, "failed", 0.0, note or "not reached (an earlier Python block failed)",
                                  stdout, "", subs[b.index])
        elif s["ok"]:
            out[b.index] = Result(b, "ok", s["seconds"], "", stdout, "", subs[b.index])
        else:
            out[b.index] = Result(b, "failed", s["seconds"], "exception (traceback below)", stdout, stderr,
                                  subs[b.index])
    # The session's own stderr (warnings) goes with the last block that ran, when it failed.
    where = blocks[0].file if blocks else "?"
    print(f"(Python session of {where}: {len(statuses)} of {len(blocks)} blocks, {wall:.2f} s wall, "
          "interpreter start included)")
    return out


def check_output(r: Result) -> None:
    exp = r.block.expected
    assert exp is not None
    want = normalise("\n".join(exp.body))
    got = normalise(r.stdout)
    if match_lines(want, got):
        return
    r.status = "mismatch"
    r.note = f"{MISMATCH}: stdout differs from block {exp.index} ({exp.file}:{exp.line})"
    diff = difflib.unified_diff(want, got, f"{exp.file}:{exp.line + 1} (expected; `...` = any lines)",
                                f"stdout of block {r.block.index}", lineterm="")
    r.stderr = "\n".join(diff) + "\n" + r.stderr


def show_failure(r: Result) -> None:
    if r.status == "failed":
        tail = r.stdout.splitlines()[-20:]
        if tail:
            print("  --- stdout (last 20 lines)")
            print("\n".join("  " + s for s in tail))
    if r.stderr.strip():
        print("  --- " + ("diff" if r.status == "mismatch" else "stderr (last 40 lines)"))
        lines = r.stderr.splitlines()
        print("\n".join("  " + s for s in (lines if r.status == "mismatch" else lines[-40:])))
    sys.stdout.flush()


def self_test(args: argparse.Namespace) -> int:
    """The check on a file with one expected line altered must fail on that output."""
    files = [Path(f).resolve() for f in args.readme] if args.readme else default_files()
    exp, readme = None, None
    for f in files:
        targets = [b for b in parse(f.read_text(encoding="utf-8"), shown(f))
                   if b.expected_of is not None and b.expected_of.directive == ""]
        if targets:
            exp, readme = targets[0], f
            break
    if exp is None or readme is None:
        print(f"self-test: none of {', '.join(shown(f) for f in files)} has a checked expected output", file=sys.stderr)
        return 1
    text = readme.read_text(encoding="utf-8")
    k = next((i for i, s in enumerate(exp.body) if s.strip() and s.strip() != "..."), None)
    if k is None:
        print(f"self-test: block {exp.index} has no literal line to alter", file=sys.stderr)
        return 1
    lines = text.split("\n")
    at = exp.line + k  # 0-based index of the body line k
    original = lines[at]
    lines[at] = original + "  <- deliberately wrong (readme_check.py --self-test)"
    with tempfile.TemporaryDirectory(prefix="readme-selftest-") as tmp:
        altered = Path(tmp) / readme.name
        altered.write_text("\n".join(lines), encoding="utf-8")
        cmd = [sys.executable, str(Path(__file__).resolve()), "--readme", str(altered), "--python", args.python,
               "--dzlab", args.dzlab, "--only-checked", "--timeout", str(args.timeout)]
        for old, new in args.replace:
            cmd += ["--replace", old, new]
        print(f"== self-test: {exp.file}:{at + 1} altered ({original.strip()[:60]!r} + a suffix); "
              f"the check must fail on block {exp.expected_of.index}'s output")
        t0 = time.perf_counter()
        p = subprocess.run(cmd, cwd=ROOT, capture_output=True, text=True)
        dt = time.perf_counter() - t0
    # The subprocess checks the altered file alone, numbered from 1 as parse() above numbered it.
    wanted = f"block {exp.expected_of.index} ({shown(altered)}:{exp.expected_of.line}"
    saw = [s for s in p.stdout.splitlines() if MISMATCH in s and wanted in s]
    if p.returncode == 1 and saw:
        print(f"self-test passed in {dt:.1f} s: exit status 1, {saw[0].strip()}")
        return 0
    print(p.stdout[-6000:])
    print(p.stderr[-3000:], file=sys.stderr)
    print(f"self-test FAILED: the altered {exp.file} gave exit status {p.returncode} "
          f"and {'no' if not saw else 'a'} mismatch line for block {exp.expected_of.index}")
    return 1


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--python", default=sys.executable, help="the Python that runs the ```python blocks "
                    "(a venv with the dzlab wheel); its directory goes first on PATH")
    ap.add_argument("--dzlab", default=str(ROOT / "target" / "release" / "dzlab"),
                    help=f"the binary that {PLACEHOLDER} stands for")
    ap.add_argument("--readme", action="append", metavar="FILE",
                    help="check this file (repeatable) instead of README.md and the chapters of docs/guide/SUMMARY.md")
    ap.add_argument("--replace", nargs=2, action="append", default=[], metavar=("OLD", "NEW"),
                    help="a literal replacement in every block (printed when made)")
    ap.add_argument("--only", type=int, action="append", help="run only block N (repeatable; see --list)")
    ap.add_argument("--skip", type=int, action="append", default=[],
                    help="do not run block N (repeatable; listed as skipped by --skip)")
    ap.add_argument("--only-checked", action="store_true",
                    help="run only the blocks with expected output (and the Python blocks before them)")
    ap.add_argument("--timeout", type=float, default=900, help="seconds per sh block / the Python session")
    ap.add_argument("--list", action="store_true", help="list the blocks and what would be done")
    ap.add_argument("--self-test", action="store_true",
                    help="first check that a deliberately wrong expected line fails, then the real check")
    args = ap.parse_args()
    args.replace = [tuple(x) for x in args.replace]
    try:
        if args.self_test:
            if self_test(args) != 0:
                return 1
            print("== the real check")
        return run_check(args)
    except SetupError as e:
        print(f"readme_check: {e}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
