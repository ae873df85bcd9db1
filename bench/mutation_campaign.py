#!/usr/bin/env python3
"""Mutation campaign through `inspire index`: N mutated mesh files in one folder, indexed in one
run, then again. Prints a JSON summary: how many files were indexed or refused, how many
refusals were parser crashes or time-outs caught in the worker, whether inspire itself crashed
or hung, and whether every file is accounted for (in the library or listed as refused).

Usage: bench/mutation_campaign.py --inspire build/inspire --out DIR [--count 2000] [--seed 27]
       [--seeds DIR ...] [--timeout 3600]
Seeds: tests/fuzz/corpus (every format) plus any --seeds folders (e.g. a few real models).
"""
import argparse
import json
import os
import random
import re
import shutil
import subprocess
import sys
import time

EXTS = ("obj", "off", "ply", "stl", "glb", "gltf", "fbx", "dae", "3ds")
NUMBER = re.compile(rb"\d+(\.\d+)?")


def mutate(data, rng):
    """One to three random edits of the kinds that break readers."""
    data = bytearray(data)
    for _ in range(rng.randint(1, 3)):
        kind = rng.randrange(7)
        if not data:
            data = bytearray(b"\0")
        if kind == 0:  # flip bits
            for _ in range(rng.randint(1, 16)):
                i = rng.randrange(len(data))
                data[i] ^= 1 << rng.randrange(8)
        elif kind == 1:  # truncate
            data = data[: rng.randrange(len(data) + 1)]
        elif kind == 2:  # a number in the header made huge, negative or fractional
            head = bytes(data[:1024])
            nums = list(NUMBER.finditer(head))
            if nums:
                m = rng.choice(nums)
                new = rng.choice([b"100000000", b"4294967295", b"-1", b"0.5", b"1e30", b"0", b"nan"])
                data = data[: m.start()] + new + data[m.end():]
        elif kind == 3:  # insert random bytes
            i = rng.randrange(len(data) + 1)
            data = data[:i] + bytes(rng.randrange(256) for _ in range(rng.randint(1, 64))) + data[i:]
        elif kind == 4:  # delete a run
            i = rng.randrange(len(data))
            del data[i: i + rng.randint(1, 64)]
        elif kind == 5:  # duplicate a run
            i = rng.randrange(len(data))
            data = data[:i] + data[i: i + rng.randint(1, 256)] * rng.randint(2, 8) + data[i:]
        else:  # overwrite a run with an extreme value
            i = rng.randrange(len(data))
            fill = rng.choice([b"\xff", b"\x00", b"\x7f", b"\x80"])
            n = rng.randint(1, 16)
            data[i: i + n] = fill * n
    return bytes(data)


def seeds(dirs):
    found = []
    for d in dirs:
        for root, _, names in os.walk(d):
            for n in sorted(names):
                ext = n.rsplit(".", 1)[-1].lower()
                p = os.path.join(root, n)
                if ext in EXTS and os.path.getsize(p) <= 4 << 20:
                    found.append((p, ext))
    return found


def run_index(inspire, folder, library, timeout):
    t0 = time.time()
    try:
        p = subprocess.run([inspire, "index", folder, "--library", library, "--json", "--quiet", "--samples", "500"],
                           stdout=subprocess.PIPE, stderr=subprocess.PIPE, timeout=timeout)
    except subprocess.TimeoutExpired:
        return {"hung": True, "seconds": time.time() - t0}
    out = {"exit": p.returncode, "crashed": p.returncode < 0 or p.returncode >= 128, "hung": False,
           "seconds": round(time.time() - t0, 1)}
    try:
        out["summary"] = json.loads(p.stdout)
    except ValueError:
        out["summary"] = None
        out["stderr_tail"] = p.stderr.decode(errors="replace")[-2000:]
    return out


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--inspire", required=True)
    ap.add_argument("--out", required=True)
    ap.add_argument("--count", type=int, default=2000)
    ap.add_argument("--seed", type=int, default=27)
    ap.add_argument("--seeds", nargs="*", default=[])
    ap.add_argument("--timeout", type=float, default=3600)
    a = ap.parse_args()
    here = os.path.dirname(os.path.abspath(__file__))
    pool = seeds([os.path.join(here, "..", "tests", "fuzz", "corpus")] + a.seeds)
    if not pool:
        sys.exit("no seed files")
    rng = random.Random(a.seed)
    folder = os.path.join(a.out, "mutants")
    shutil.rmtree(a.out, ignore_errors=True)
    os.makedirs(os.path.join(folder, "Mut"))
    by_ext = {}
    for k in range(a.count):
        path, ext = pool[k % len(pool)]
        with open(path, "rb") as f:
            data = mutate(f.read(), rng)
        with open(os.path.join(folder, "Mut", "%04d.%s" % (k, ext)), "wb") as f:
            f.write(data)
        by_ext[ext] = by_ext.get(ext, 0) + 1
    library = os.path.join(a.out, "mutants.inspire")
    first = run_index(a.inspire, folder, library, a.timeout)
    second = run_index(a.inspire, folder, library, a.timeout)
    s = first.get("summary") or {}
    refused = s.get("refused", [])
    messages = [r["message"] for r in refused]
    report = {
        "files": a.count,
        "by_format": by_ext,
        "seed_files": len(pool),
        "first_run": {k: v for k, v in first.items() if k != "summary"},
        "indexed": s.get("added", 0),
        "refused": s.get("failed", 0),
        "accounted_for": s.get("added", 0) + s.get("failed", 0) == a.count,
        "parser_crashes_caught": sum("parser crashed" in m for m in messages),
        "parser_timeouts_caught": sum("time limit" in m for m in messages),
        "parser_memory_caught": sum("memory" in m for m in messages),
        "second_run": {k: v for k, v in second.items() if k != "summary"},
        "second_refused_before": (second.get("summary") or {}).get("refused_before"),
        "second_unchanged": (second.get("summary") or {}).get("unchanged"),
    }
    kinds = {}
    for m in messages:
        key = re.sub(r"[0-9]+", "N", m.split(" (")[0])[:90]
        kinds[key] = kinds.get(key, 0) + 1
    report["top_refusals"] = sorted(kinds.items(), key=lambda kv: -kv[1])[:15]
    print(json.dumps(report, indent=2))
    return 0 if not first.get("crashed") and not first.get("hung") and report["accounted_for"] else 1


if __name__ == "__main__":
    sys.exit(main())
