#!/usr/bin/env python3
"""Checks the pages: README.md length, no data files under docs/, every data file under
results/ named by its study's README, relative links that resolve, and every command line in
the pages' shell code blocks parses against the real binary.

Usage: python3 scripts/check_pages.py --bin target/release/singulate [--root DIR]

A command line is a line of a ```sh / ```bash / ``` block in README.md, results/**/README.md
or docs/*.md that starts (after `&&`, `;`, `|` or `&`, and after joining `\\` continuations)
with `singulate ` or `cargo run --release -- `. Each is run as `BIN ARGS --help` (clap rejects
unknown subcommands and flags before it prints help), and, when it has --config or --set,
as `BIN [--config F] [--set K=V ...] scene --write /dev/null` (the config and its keys must
load). Exits 1 with one line per problem (file:line: what), 0 when all pass. Python 3 stdlib.
"""
import argparse
import os
import re
import shlex
import subprocess
import sys

DATA_EXT = (".jsonl", ".json", ".csv", ".svg", ".png", ".mcap")
MAX_README_LINES = 200
SHELL_LANGS = ("", "sh", "bash", "shell", "console")
OPERATORS = {"&&", "||", ";", "|", "&", ";;"}
REDIRECTS = {">", ">>", "<", ">&", "&>", "<<"}


def rel(root, path):
    return os.path.relpath(path, root)


def pages(root):
    """The pages whose code blocks and links are checked."""
    out = [os.path.join(root, "README.md")]
    for d, _, files in os.walk(os.path.join(root, "results")):
        out += [os.path.join(d, f) for f in sorted(files) if f.endswith(".md")]
    docs = os.path.join(root, "docs")
    if os.path.isdir(docs):
        out += [os.path.join(docs, f) for f in sorted(os.listdir(docs)) if f.endswith(".md")]
    return [p for p in out if os.path.isfile(p)]


def check_readme_length(root, problems):
    p = os.path.join(root, "README.md")
    n = sum(1 for _ in open(p, encoding="utf-8"))
    if n > MAX_README_LINES:
        problems.append(f"README.md:{n}: {n} lines, more than {MAX_README_LINES}")


def check_docs_data(root, problems):
    for d, _, files in os.walk(os.path.join(root, "docs")):
        for f in sorted(files):
            if f.lower().endswith(DATA_EXT):
                problems.append(f"{rel(root, os.path.join(d, f))}: a data file under docs/ "
                                "(move it to results/<study>/ or config/)")


def check_results_named(root, problems):
    base = os.path.join(root, "results")
    for d, _, files in os.walk(base):
        for f in sorted(files):
            if not f.lower().endswith(DATA_EXT):
                continue
            path = os.path.join(d, f)
            parts = os.path.relpath(path, base).split(os.sep)
            if len(parts) < 2:
                problems.append(f"{rel(root, path)}: a data file outside a study folder "
                                "(results/<study>/)")
                continue
            readme = os.path.join(base, parts[0], "README.md")
            if not os.path.isfile(readme):
                problems.append(f"{rel(root, path)}: its study has no {rel(root, readme)}")
                continue
            if f not in open(readme, encoding="utf-8").read():
                problems.append(f"{rel(root, path)}: not named in {rel(root, readme)}")


LINK = re.compile(r"\]\(([^)\s]+)\)")


def check_links(root, problems):
    for page in pages(root) + [os.path.join(root, "results", "INDEX.md")]:
        if not os.path.isfile(page):
            continue
        in_code = False
        for i, line in enumerate(open(page, encoding="utf-8"), 1):
            if line.lstrip().startswith("```"):
                in_code = not in_code
                continue
            if in_code:
                continue
            for target in LINK.findall(line):
                if re.match(r"^[a-z]+:", target) or target.startswith("#"):
                    continue
                t = target.split("#")[0]
                if t and not os.path.exists(os.path.join(os.path.dirname(page), t)):
                    problems.append(f"{rel(root, page)}:{i}: link to {target}, which does not exist")


def code_lines(page):
    """(line number, logical line) of the shell code blocks of a page."""
    lang, buf, start = None, "", 0
    for i, line in enumerate(open(page, encoding="utf-8"), 1):
        s = line.rstrip("\n")
        if s.lstrip().startswith("```"):
            lang = s.strip()[3:].strip().lower() if lang is None else None
            buf = ""
            continue
        if lang is None or lang not in SHELL_LANGS:
            continue
        if not buf:
            start = i
        if s.endswith("\\"):
            buf += s[:-1] + " "
            continue
        yield start, buf + s
        buf = ""


def segments(line):
    """The simple commands of a shell line: split at operators, redirections dropped."""
    lex = shlex.shlex(line, posix=True, punctuation_chars=True)
    lex.whitespace_split = True
    lex.commenters = "#"
    toks = list(lex)
    out, cur, skip = [], [], False
    for k, t in enumerate(toks):
        if skip:
            skip = False
            continue
        if t in OPERATORS:
            out.append(cur)
            cur = []
        elif t in REDIRECTS or (t.isdigit() and k + 1 < len(toks) and toks[k + 1] in REDIRECTS):
            if t.isdigit():
                continue  # the redirection operator follows; it drops its target
            skip = True
        else:
            cur.append(t)
    out.append(cur)
    return [c for c in out if c]


VAR = re.compile(r"\$\{?[A-Za-z_][A-Za-z_0-9]*\}?")


def singulate_args(cmd):
    """The arguments after `singulate` or `cargo run --release --`, else None."""
    if cmd[0] == "singulate":
        return cmd[1:]
    if cmd[:4] == ["cargo", "run", "--release", "--"]:
        return cmd[4:]
    return None


def config_flags(args):
    flags, k = [], 0
    while k < len(args):
        a = args[k]
        if a in ("--config", "--set") and k + 1 < len(args):
            flags += [a, args[k + 1]]
            k += 2
            continue
        for name in ("--config=", "--set="):
            if a.startswith(name):
                flags += [name[:-1], a[len(name):]]
        k += 1
    return flags


def run(argv, cwd):
    try:
        p = subprocess.run(argv, cwd=cwd, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                           stdin=subprocess.DEVNULL, timeout=60)
    except subprocess.TimeoutExpired:
        return 1, "timed out after 60 s"
    msg = (p.stderr or p.stdout).decode("utf-8", "replace").strip().splitlines()
    return p.returncode, (msg[0] if msg else "")


def check_commands(root, binary, problems):
    checked = 0
    for page in pages(root):
        made_dirs = set()  # --out DIRs of `tune` commands: their best.toml appears later
        for lineno, line in code_lines(page):
            try:
                cmds = segments(line)
            except ValueError as e:
                if line.lstrip().startswith(("singulate ", "cargo run --release -- ")):
                    problems.append(f"{rel(root, page)}:{lineno}: cannot split `{line.strip()}`: {e}")
                continue
            for cmd in cmds:
                args = singulate_args(cmd)
                if args is None:
                    continue
                args = [VAR.sub("0", a) for a in args]
                shown = " ".join(cmd)
                checked += 1
                if args and args[0] == "tune" and "--out" in args:
                    made_dirs.add(os.path.normpath(args[args.index("--out") + 1]).split(os.sep)[0])
                helped = args[: args.index("--")] + ["--help"] + args[args.index("--"):] \
                    if "--" in args else args + ["--help"]
                rc, msg = run([binary] + helped, root)
                if rc != 0:
                    problems.append(f"{rel(root, page)}:{lineno}: `{shown}` does not parse "
                                    f"(exit {rc}): {msg}")
                    continue
                flags = config_flags(args)
                if not flags:
                    continue
                cfgs = [flags[k + 1] for k in range(0, len(flags), 2) if flags[k] == "--config"]
                if any(not os.path.exists(os.path.join(root, c))
                       and os.path.normpath(c).split(os.sep)[0] in made_dirs for c in cfgs):
                    continue  # a config an earlier command of the page writes
                rc, msg = run([binary] + flags + ["scene", "--write", os.devnull], root)
                if rc != 0:
                    problems.append(f"{rel(root, page)}:{lineno}: `{shown}`: its config does "
                                    f"not load (exit {rc}): {msg}")
    return checked


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--bin", default="target/release/singulate", help="the singulate binary")
    ap.add_argument("--root", default=os.path.dirname(os.path.dirname(os.path.abspath(__file__))),
                    help="the repository (default: this script's)")
    a = ap.parse_args()
    root = os.path.abspath(a.root)
    binary = os.path.abspath(a.bin) if os.sep in a.bin else a.bin
    if os.sep in a.bin and not os.access(binary, os.X_OK):
        sys.exit(f"check_pages: {a.bin}: no such executable (build it: cargo build --release)")
    problems = []
    check_readme_length(root, problems)
    check_docs_data(root, problems)
    check_results_named(root, problems)
    check_links(root, problems)
    n = check_commands(root, binary, problems)
    for p in problems:
        print(p, file=sys.stderr)
    if problems:
        print(f"check_pages: {len(problems)} problem(s)", file=sys.stderr)
        return 1
    print(f"check_pages: ok ({n} command lines parsed, README.md within {MAX_README_LINES} lines, "
          "docs/ without data, every results/ data file named by its study)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
