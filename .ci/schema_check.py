#!/usr/bin/env python3
"""Validates every scenario file against `dzlab schema` with an independent validator (issue 23).

Usage: schema_check.py [--dzlab BIN] [--self-test] [FILE ...]

What it does, from the repository root:
  - runs `BIN schema` (default target/release/dzlab of the checkout) and checks that its output is
    a valid JSON Schema (draft 2020-12, `jsonschema`'s meta-schema check);
  - reads every `scenarios/**/*.toml` (or the FILEs given) with Python's `tomllib` and validates
    it against the schema with `jsonschema` (Draft202012Validator); a file that does not validate
    is reported with the failing key's path and the validator's message.

--self-test: first, for every file, makes copies with one key misspelt (its last two letters
swapped, or `_x` appended to a short key) in every table of the file at every depth (the top
level, `[controller]`, `[controller.sliding]`, `[plant]`, `[[actuator]]`'s `dead_zone`, …; the
free-form key paths of `[montecarlo.draws]` excepted) and requires each copy to fail validation:
the schema refuses a misspelt key everywhere, as the loaders do (`deny_unknown_fields`), not only
at the top level. Then the real check runs.

Exit status: 0 every file validates (and, with --self-test, every misspelt copy fails); 1 a file
failed or a misspelt copy validated; 2 a usage or setup error (no dzlab binary, no jsonschema).
Needs Python 3.11 (tomllib) and jsonschema (CI: target/venv, jsonschema==4.26.0).
"""

from __future__ import annotations

import argparse
import copy
import json
import subprocess
import sys
import tomllib
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent

# Tables whose keys are free-form (any key path may be a key): a "misspelt" key there is a new key.
FREE_FORM = {("montecarlo", "draws")}


def load_schema(dzlab: Path) -> dict:
    if not dzlab.exists():
        print(f"error: {dzlab}: no such binary (cargo build --release -p dzlab)", file=sys.stderr)
        sys.exit(2)
    out = subprocess.run([str(dzlab), "schema"], check=True, capture_output=True, text=True).stdout
    try:
        return json.loads(out)
    except json.JSONDecodeError as e:
        print(f"error: `{dzlab} schema` did not print JSON: {e}", file=sys.stderr)
        sys.exit(1)


def path_text(path) -> str:
    out = ""
    for p in path:
        out += f"[{p}]" if isinstance(p, int) else (f".{p}" if out else str(p))
    return out or "(top level)"


def misspell(key: str) -> str:
    if len(key) >= 3 and key[-1] != key[-2]:
        return key[:-2] + key[-1] + key[-2]
    return key + "_x"


def tables(doc, path=()):
    """Every table (dict) of a parsed TOML document with its path, depth first."""
    if isinstance(doc, dict):
        yield path, doc
        for k, v in doc.items():
            yield from tables(v, path + (k,))
    elif isinstance(doc, list):
        for i, v in enumerate(doc):
            yield from tables(v, path + (i,))


def get(doc, path):
    for p in path:
        doc = doc[p]
    return doc


def misspelt_copies(doc):
    """(description, copy) for every table of `doc`: its first key misspelt."""
    for path, table in tables(doc):
        if not table or tuple(p for p in path if not isinstance(p, int)) in FREE_FORM:
            continue
        key = next(iter(table))
        bad = misspell(key)
        if bad in table:
            continue
        d = copy.deepcopy(doc)
        t = get(d, path)
        # Same position in the table, so the copy differs only by the name.
        items = [(bad if k == key else k, v) for k, v in t.items()]
        t.clear()
        t.update(items)
        yield f"{path_text(path + (key,))} -> {bad!r}", d


def self_test(validator, files) -> bool:
    ok, tried = True, 0
    for f in files:
        doc = tomllib.loads(f.read_text())
        n = 0
        for what, bad in misspelt_copies(doc):
            n += 1
            if validator.is_valid(bad):
                print(f"SELF-TEST FAILED: {rel(f)}: misspelt key {what} validates")
                ok = False
        tried += n
        if n == 0:
            print(f"SELF-TEST FAILED: {rel(f)}: no table to misspell a key in")
            ok = False
    # [montecarlo] (no shipped file has one): an arm file with the table validates, and a misspelt
    # key in the table or in an inline distribution does not.
    arm = next((f for f in files if "plant" in (d := tomllib.loads(f.read_text()))
                and d["plant"].get("kind") != "master_slave"), None)
    if arm is None:
        print("SELF-TEST FAILED: no arm scenario to add a [montecarlo] table to")
        ok = False
    else:
        doc = tomllib.loads(arm.read_text())
        doc["montecarlo"] = {"draws": {"seed": "uniform(0, 1)",
                                       "duration": {"dist": "normal", "mu": 1.0, "sigma": 0.1, "truncate": [0.5, 2]}}}
        if not validator.is_valid(doc):
            print(f"SELF-TEST FAILED: {rel(arm)} with a [montecarlo] table does not validate: "
                  f"{next(validator.iter_errors(doc)).message}")
            ok = False
        for what, bad in misspelt_copies(doc):
            if not what.startswith("montecarlo"):
                continue
            tried += 1
            if validator.is_valid(bad):
                print(f"SELF-TEST FAILED: {rel(arm)} + [montecarlo]: misspelt key {what} validates")
                ok = False
    # The three tables the acceptance names, checked by name (not only as part of "every table").
    named = {"(top level)": False, "controller": False, "plant": False}
    for f in files:
        doc = tomllib.loads(f.read_text())
        for path, _ in tables(doc):
            p = path_text(path)
            if p in named:
                named[p] = True
    for p, seen in named.items():
        if not seen:
            print(f"SELF-TEST FAILED: no file has a {p} table to misspell a key in")
            ok = False
    print(f"self-test: {tried} copies of {len(files)} files with one key misspelt (every table, every depth): "
          f"{'all rejected' if ok else 'NOT all rejected'}")
    return ok


def explain(e):
    """A oneOf error of a tagged table (`kind = "two_link"`, …) as the error of the variant its tag
    names ("not valid under any of the given schemas" names no key)."""
    import jsonschema
    while e.validator in ("oneOf", "anyOf") and e.context and isinstance(e.instance, dict):
        chosen = None
        for i, v in enumerate(e.validator_value):
            for k, p in v.get("properties", {}).items():
                if isinstance(p, dict) and "const" in p and e.instance.get(k) == p["const"]:
                    chosen = i
        subs = [c for c in e.context if c.relative_schema_path and c.relative_schema_path[0] == chosen]
        if chosen is None or not subs:
            break
        e = jsonschema.exceptions.best_match(subs)
    return e


def file_kind(doc: dict) -> str:
    """The root kind of a parsed file: a servo replay has [motor], the rig [plant] kind = "master_slave",
    study D's study file [[case]] and `controllers`."""
    if "case" in doc and "controllers" in doc:
        return "ServoCompensationStudy"
    if "motor" in doc and "plant" not in doc:
        return "ServoScenario"
    plant = doc.get("plant")
    if isinstance(plant, dict) and plant.get("kind") == "master_slave":
        return "TeleopScenario"
    return "Scenario"


def rel(f: Path) -> str:
    try:
        return str(f.resolve().relative_to(ROOT))
    except ValueError:
        return str(f)


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--dzlab", type=Path, default=ROOT / "target" / "release" / "dzlab")
    ap.add_argument("--self-test", action="store_true")
    ap.add_argument("files", nargs="*", type=Path)
    a = ap.parse_args()
    try:
        import jsonschema
    except ImportError:
        print("error: the Python package jsonschema is not installed (pip install jsonschema==4.26.0)",
              file=sys.stderr)
        return 2
    schema = load_schema(a.dzlab)
    jsonschema.Draft202012Validator.check_schema(schema)
    validator = jsonschema.Draft202012Validator(schema)
    files = a.files or sorted((ROOT / "scenarios").rglob("*.toml"))
    if not files:
        print("error: no scenario files found", file=sys.stderr)
        return 2
    ok = True
    if a.self_test:
        ok = self_test(validator, files)
    bad = 0
    for f in files:
        doc = tomllib.loads(f.read_text())
        if not validator.is_valid(doc):
            bad += 1
            # The root is a oneOf of the kinds, whose "not valid under any" hides the key: report
            # against the kind the file is (as `dzlab` detects it) instead.
            kind = file_kind(doc)
            one = jsonschema.Draft202012Validator({"$ref": f"#/$defs/{kind}", "$defs": schema["$defs"]})
            e = jsonschema.exceptions.best_match(one.iter_errors(doc)) or \
                jsonschema.exceptions.best_match(validator.iter_errors(doc))
            e = explain(e)
            print(f"{rel(f)}: does not validate (as a {kind}): at {path_text(e.absolute_path)}: {e.message}")
    print(f"schema check: {len(files) - bad} of {len(files)} scenario files validate against `dzlab schema` "
          f"(jsonschema, Draft 2020-12)")
    return 0 if ok and bad == 0 else 1


if __name__ == "__main__":
    sys.exit(main())
