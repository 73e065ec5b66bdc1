"""lazyrig.cli.code_cache: the methods dataclasses generates compiled once, kept for the next
process, the same methods; a rig of its own process uses it, a library caller never."""
from __future__ import annotations

import subprocess
import sys
from pathlib import Path

from lazyrig.cli.code_cache import CodeCache
from lazyrig.sample import write_sample

CLASSES = '''
import dataclasses
@dataclasses.dataclass(frozen=True)
class Point:
    """A point."""
    x: float
    y: float = 2.0
    tags: tuple = ()
@dataclasses.dataclass(eq=False)
class Box:
    """A box."""
    size: int
    def area(self):
        return self.size * self.size
p, q = Point(1.0), Point(1.0, tags=("a",))
try:
    p.x = 3.0
    frozen = False
except dataclasses.FrozenInstanceError:
    frozen = True
b = Box(3)
b.size = 4
facts = (repr(p), p == Point(1.0), p == q, hash(p) == hash(Point(1.0)), frozen, b.area(), b == Box(4),
         str(__import__("inspect").signature(Point)), Point.__init__.__code__.co_filename)
'''


def _run(path: Path, install: bool = True, env_extra: dict | None = None) -> str:
    """What a fresh interpreter prints defining CLASSES with the cache at `path` installed."""
    probe = ("import sys\nfrom pathlib import Path\nfrom lazyrig.cli.code_cache import install\n"
             + (f"cache = install(Path({str(path)!r}))\n" if install else "cache = None\n")
             + CLASSES
             + "print(facts, None if cache is None else cache.new)\n")
    import os

    env = {k: v for k, v in os.environ.items() if k != "PYTHONDONTWRITEBYTECODE"}
    env.update(env_extra or {})
    done = subprocess.run([sys.executable, "-c", probe], capture_output=True, text=True, env=env)
    assert done.returncode == 0, done.stderr
    return done.stdout.strip()


def test_the_kept_code_gives_the_same_methods_and_is_compiled_once(tmp_path):
    path = tmp_path / "codes.bin"
    plain = _run(path, install=False)
    first = _run(path)
    assert path.is_file()
    again = _run(path)
    facts = plain.rsplit(" ", 1)[0]
    assert first.rsplit(" ", 1)[0] == facts and again.rsplit(" ", 1)[0] == facts  # the same methods
    assert int(first.rsplit(" ", 1)[1]) > 0 and again.rsplit(" ", 1)[1] == "0"  # compiled once, then kept


def test_no_file_is_written_while_bytecode_writing_is_off(tmp_path):
    path = tmp_path / "codes.bin"
    out = _run(path, env_extra={"PYTHONDONTWRITEBYTECODE": "1"})
    assert int(out.rsplit(" ", 1)[1]) > 0 and not path.exists()


def test_a_foreign_or_damaged_file_is_ignored_and_replaced(tmp_path):
    path = tmp_path / "codes.bin"
    for junk in (b"", b"not marshal at all", CodeCache.__module__.encode()):
        path.write_bytes(junk)
        assert CodeCache(path).codes == {}
    plain = _run(path, install=False).rsplit(" ", 1)[0]
    out = _run(path)
    assert out.rsplit(" ", 1)[0] == plain and int(out.rsplit(" ", 1)[1]) > 0
    assert _run(path).rsplit(" ", 1)[1] == "0"


def test_the_exec_compiles_as_exec_does(tmp_path):
    cache = CodeCache(tmp_path / "none.bin")
    ns_a, ns_b = {}, {}
    text = "def f(a, b=2):\n return (a, b, __name__)\n"
    cache.exec(text, {"__name__": "m"}, ns_a)
    cache.exec(text, {"__name__": "n"}, ns_b)  # the kept code, other globals
    exec(text, {"__name__": "m"}, ns_plain := {})  # noqa: S102
    assert ns_a["f"](1) == ns_plain["f"](1) == (1, 2, "m") and ns_b["f"](1) == (1, 2, "n")
    assert ns_a["f"].__code__.co_code == ns_plain["f"].__code__.co_code and cache.new == 1
    assert ns_a["f"].__code__.co_filename == "<string>"
    assert not (cache.codes[text].co_flags & 0x1000000)  # no `annotations` future flag inherited


def test_a_rig_of_its_own_process_installs_it_and_a_library_caller_does_not(tmp_path):
    sample = write_sample(tmp_path / "sample", pose="A")
    argv = ["rig", str(sample["mesh"]), str(sample["motion"]), "-o", str(tmp_path / "r.glb"), "--no-cache"]
    own = ("import atexit, sys, dataclasses\n"
           "atexit.register(lambda: print(type(vars(dataclasses).get('exec')).__name__))\n"
           f"sys.argv = ['lazyrig', *{argv!r}]\n"
           "from lazyrig.cli.main import main\nsys.exit(main())\n")
    done = subprocess.run([sys.executable, "-c", own], capture_output=True, text=True)
    assert done.returncode == 0, done.stderr
    assert done.stdout.strip().splitlines()[-1] == "method"  # CodeCache.exec, bound
    caller = ("import dataclasses\nfrom lazyrig.cli.main import main\n"
              f"code = main({argv!r})\nprint(code, 'exec' in vars(dataclasses))\n")
    done = subprocess.run([sys.executable, "-c", caller], capture_output=True, text=True)
    assert done.returncode == 0, done.stderr
    assert done.stdout.strip().splitlines()[-1] == "0 False"
