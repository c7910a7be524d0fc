"""``python -m famcli.bench [--quick] [--only NAME] [--out FILE]``: run every benchmark, print one report."""

from __future__ import annotations

import argparse
import importlib
import pkgutil
import platform
import sys
from pathlib import Path

import famcli.bench as bench_pkg


def main(argv: list[str] | None = None) -> None:
    p = argparse.ArgumentParser(prog="python -m famcli.bench")
    p.add_argument("--quick", action="store_true", help="fewer repeats and smaller cases")
    p.add_argument("--only", action="append", default=[], help="run only bench_NAME (repeatable)")
    p.add_argument("--out", type=Path, default=None, help="also write the report to this Markdown file")
    args = p.parse_args(argv)
    names = sorted(m.name for m in pkgutil.iter_modules(bench_pkg.__path__) if m.name.startswith("bench_"))
    if args.only:
        names = [n for n in names if n.removeprefix("bench_") in args.only or n in args.only]
    try:
        import numpy  # noqa: F401  (loads BLAS so threadpoolctl can see it)
        from threadpoolctl import threadpool_info

        blas = ", ".join(f"{i.get('internal_api')} {i.get('version')} ({i.get('num_threads')} threads)"
                         for i in threadpool_info() if i.get("user_api") == "blas") or "not detected"
    except Exception:  # threadpoolctl is optional here
        blas = "unknown"
    parts = [
        "# famcli benchmarks",
        "",
        f"Machine: {platform.processor() or platform.machine()}, Python {platform.python_version()}, BLAS: {blas}. "
        "Times are medians of repeated runs measured side by side in one run.",
        "",
    ]
    for name in names:
        print(f"running {name} …", file=sys.stderr)
        table = importlib.import_module(f"famcli.bench.{name}").run(quick=args.quick)
        text = table.markdown()
        print(text)
        parts.append(text)
    report = "\n".join(parts)
    if args.out:
        args.out.parent.mkdir(parents=True, exist_ok=True)
        args.out.write_text(report)
        print(f"wrote {args.out}", file=sys.stderr)


if __name__ == "__main__":
    main()
