"""Shared runner of the bench/fuzz_*.py harnesses: atheris (coverage-guided libFuzzer) when it is
installed, else a seeded byte-mutation loop; only a clean InputError may come out of a reader.

Each harness calls :func:`run` with its target and seed inputs. Prints progress every
PROGRESS_EVERY inputs and, at the end, the count, the wall time and the crashes (an uncaught
exception or a hang stops the run; libFuzzer writes the input to ``--artifacts``).
Usage: ``python bench/fuzz_bvh.py [--runs 1000000] [--max-seconds 3600] [--max-len 4096]``.
"""
from __future__ import annotations

import argparse
import os
import random
import sys
import tempfile
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
PROGRESS_EVERY = 100_000  # inputs between progress lines
HANG_SECONDS = 30  # one input taking longer is a hang (libFuzzer -timeout); a 200k-frame resample takes ~3 s
RSS_LIMIT_MB = 3072  # more memory for one small input is a bug (libFuzzer -rss_limit_mb)
DEFAULT_RUNS = 1_000_000  # issue 12: at least a million inputs per reader
DEFAULT_MAX_LEN = 4096  # bytes per input: small inputs reach every branch and run fast


def _args(name: str) -> argparse.Namespace:
    p = argparse.ArgumentParser(description=f"fuzz the {name} reader: only InputError may escape")
    p.add_argument("--runs", type=int, default=DEFAULT_RUNS)
    p.add_argument("--max-seconds", type=int, default=3600)
    p.add_argument("--max-len", type=int, default=DEFAULT_MAX_LEN)
    p.add_argument("--seed", type=int, default=1)
    p.add_argument("--artifacts", default=str(Path(tempfile.gettempdir()) / f"lazyrig_fuzz_{name}"))
    p.add_argument("--no-atheris", action="store_true", help="use the plain mutation loop")
    return p.parse_args()


def _mutate(data: bytes, rng: random.Random, max_len: int, seeds: list[bytes]) -> bytes:
    """One random edit: flip, insert, delete, duplicate a slice, or splice in another seed."""
    b = bytearray(data)
    for _ in range(rng.randint(1, 4)):
        op = rng.randrange(6)
        i = rng.randrange(len(b) + 1)
        if op == 0 and b:
            b[min(i, len(b) - 1)] = rng.randrange(256)
        elif op == 1:
            b[i:i] = bytes([rng.choice(b" \n\t0123456789.-e{}:,") if rng.random() < 0.7 else rng.randrange(256)])
        elif op == 2 and b:
            del b[i:i + rng.randint(1, 16)]
        elif op == 3 and b:
            j = rng.randrange(len(b))
            b[i:i] = b[j:j + rng.randint(1, 64)]
        elif op == 4:
            other = rng.choice(seeds)
            j = rng.randrange(len(other) + 1)
            b[i:] = other[j:]
        elif op == 5 and b:
            del b[i:]
    return bytes(b[:max_len])


def run(name: str, target, seeds: list[bytes], allowed: tuple = ()) -> int:
    """Fuzz `target(data: bytes)`; InputError (and the `allowed` clean error types) may escape."""
    from lazyrig.errors import InputError

    clean = (InputError, *allowed)
    args = _args(name)
    count = 0
    t0 = time.perf_counter()

    def one(data: bytes) -> None:
        nonlocal count
        count += 1
        if count % PROGRESS_EVERY == 0:
            print(f"fuzz {name}: {count} inputs, {time.perf_counter() - t0:.0f} s", flush=True)
        try:
            target(data)
        except clean:
            pass

    try:
        import atheris
    except ImportError:
        atheris = None
    if atheris is not None and not args.no_atheris:
        corpus = Path(tempfile.mkdtemp(prefix=f"lazyrig_fuzz_{name}_corpus_"))
        for k, seed in enumerate(seeds):
            (corpus / f"seed{k}").write_bytes(seed)
        os.makedirs(args.artifacts, exist_ok=True)
        print(f"fuzz {name}: atheris, {args.runs} runs or {args.max_seconds} s, artifacts in {args.artifacts}",
              flush=True)
        atheris.Setup([sys.argv[0], f"-runs={args.runs}", f"-max_total_time={args.max_seconds}",
                       f"-max_len={args.max_len}", f"-timeout={HANG_SECONDS}", f"-rss_limit_mb={RSS_LIMIT_MB}",
                       f"-seed={args.seed}", f"-artifact_prefix={args.artifacts}/", "-print_final_stats=1",
                       str(corpus)], one)
        atheris.Fuzz()  # exits the process; libFuzzer prints "Done N runs in T second(s)"
        return 0
    rng = random.Random(args.seed)
    pool = list(seeds)
    print(f"fuzz {name}: mutation loop, {args.runs} runs or {args.max_seconds} s", flush=True)
    while count < args.runs and time.perf_counter() - t0 < args.max_seconds:
        one(_mutate(rng.choice(pool), rng, args.max_len, seeds))
    print(f"fuzz {name}: done, {count} inputs in {time.perf_counter() - t0:.1f} s, 0 crashes")
    return 0
