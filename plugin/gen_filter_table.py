"""Write the plugin's filter table (JSON) from lazyrig's filter registry.

Run at build time by build.sh, so libfilter_lmsa.so exposes exactly the filter names, display
names, parameters and defaults of lazyrig.meshlab.registry.list_filters(). Uses the same
normalisation code (src/lmsa_shim.py) the plugin runs to check its table at run time.

usage: python gen_filter_table.py OUT.json [--registry-module lazyrig.meshlab.registry]
"""
import argparse
import importlib.util
import json
import os
import sys
from pathlib import Path


def load_shim():
    """Import src/lmsa_shim.py by path (it is embedded in the plugin, not installed)."""
    path = Path(__file__).resolve().parent / "src" / "lmsa_shim.py"
    spec = importlib.util.spec_from_file_location("lmsa_shim", path)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("out", type=Path)
    parser.add_argument("--registry-module", default=os.environ.get(
        "LAZYRIG_REGISTRY_MODULE", "lazyrig.meshlab.registry"))
    args = parser.parse_args(argv)
    try:
        table = load_shim().filter_table(args.registry_module)
    except Exception as exc:  # build script prints one clear line
        print(f"gen_filter_table: cannot read {args.registry_module}: {exc}", file=sys.stderr)
        return 1
    text = json.dumps(table, sort_keys=True, indent=1) + "\n"
    if args.out.exists() and args.out.read_text() == text:
        return 0  # unchanged: keep the timestamp so the build does not redo work
    args.out.parent.mkdir(parents=True, exist_ok=True)
    tmp = args.out.with_suffix(".tmp")
    tmp.write_text(text)
    os.replace(tmp, args.out)
    print(f"gen_filter_table: {len(table['filters'])} filters from {args.registry_module} -> {args.out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
