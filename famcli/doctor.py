"""What famcli runs on: versions, OpenCV's video support, BLAS, the cache, data, a C compiler.

:func:`environment_report` gathers it as a dict (``famcli doctor --json`` prints it); :func:`format_report`
is the text ``famcli doctor`` prints, for a bug report or a new machine (like rasterio's ``rio env``).
Nothing here changes the environment: the video check writes a few frames in a temporary folder.
"""

from __future__ import annotations

import os
import platform
import re
import shutil
import subprocess
import sys
import sysconfig
import tempfile
from importlib import metadata
from pathlib import Path
from typing import Any

__all__ = ["environment_report", "format_report", "dependency_names", "VIDEO_CODECS"]

#: The containers and FourCC codes the video check writes and reads back: (container suffix, FourCC).
VIDEO_CODECS = (("avi", "MJPG"), ("mp4", "mp4v"), ("avi", "XVID"), ("mp4", "avc1"), ("mkv", "FFV1"))


def dependency_names(extras: bool = False) -> list[str]:
    """The distributions famcli's metadata requires (without ``extras``: the unconditional ones), in order."""
    try:
        requires = metadata.requires("famcli") or []
    except metadata.PackageNotFoundError:
        return []
    names = []
    for req in requires:
        if ";" in req and not extras:
            continue
        name = re.match(r"[A-Za-z0-9][A-Za-z0-9._-]*", req.strip())
        if name and name.group(0) not in names:
            names.append(name.group(0))
    return names


def _version(name: str) -> str | None:
    try:
        return metadata.version(name)
    except metadata.PackageNotFoundError:
        return None


def _video_check(folder: Path) -> list[dict[str, Any]]:
    """Write 4 frames of 32x24 with each codec of :data:`VIDEO_CODECS` and read them back."""
    import cv2
    import numpy as np

    from famcli.sources.video import _FFmpegLog  # FFmpeg writes to fd 2 itself: keep its lines for the report

    frames = [np.full((24, 32, 3), 40 * k, np.uint8) for k in range(4)]
    results = []
    level = cv2.utils.logging.getLogLevel()
    cv2.utils.logging.setLogLevel(cv2.utils.logging.LOG_LEVEL_SILENT)
    try:
        for suffix, fourcc in VIDEO_CODECS:
            path = folder / f"check-{fourcc}.{suffix}"
            log = _FFmpegLog()
            try:
                with log.capture():
                    writer = cv2.VideoWriter(str(path), cv2.CAP_FFMPEG, cv2.VideoWriter_fourcc(*fourcc), 10.0, (32, 24))
                    wrote = bool(writer.isOpened())
                    if wrote:
                        for frame in frames:
                            writer.write(frame)
                    writer.release()
                    read = 0
                    if wrote and path.exists():
                        capture = cv2.VideoCapture(str(path), cv2.CAP_FFMPEG)
                        while capture.isOpened():
                            ok, _ = capture.read()
                            if not ok:
                                break
                            read += 1
                        capture.release()
                said = log.last()
            finally:
                log.close()
            results.append({"container": suffix, "fourcc": fourcc, "writes": wrote, "frames_read": read,
                            "works": wrote and read == len(frames), "ffmpeg_said": said or None})
    finally:
        cv2.utils.logging.setLogLevel(level)
    return results


def _opencv() -> dict[str, Any]:
    import cv2
    from cv2 import videoio_registry as registry

    build = cv2.getBuildInformation()
    ffmpeg = re.search(r"^\s*FFMPEG:\s*(\S+)", build, re.M)
    codecs = re.findall(r"^\s*(avcodec|avformat|avutil|swscale):\s*(.+)$", build, re.M)
    with tempfile.TemporaryDirectory(prefix="famcli-doctor-") as tmp:
        videos = _video_check(Path(tmp))
    return {
        "version": cv2.__version__,
        "ffmpeg": bool(ffmpeg and ffmpeg.group(1) == "YES"),
        "ffmpeg_libraries": {name: re.sub(r"^YES \((.*)\)$", r"\1", value.strip()) for name, value in codecs},
        "video_backends": list(dict.fromkeys(registry.getBackendName(b) for b in registry.getBackends())),
        "video_writer_backends": list(dict.fromkeys(registry.getBackendName(b) for b in registry.getWriterBackends())),
        "video_codecs": videos,
        "threads": cv2.getNumThreads(),
    }


def _blas() -> list[dict[str, Any]]:
    from threadpoolctl import threadpool_info

    import numpy  # noqa: F401  (load the BLAS numpy uses, so that threadpoolctl sees it)

    return [{key: info.get(key) for key in ("user_api", "internal_api", "version", "num_threads", "threading_layer",
                                            "architecture", "filepath")}
            for info in threadpool_info()]


def _threads() -> dict[str, Any]:
    from famcli.infra.threads import thread_report

    import cv2  # noqa: F401  (load OpenCV, so that its pool and its BLAS are reported)
    import numpy  # noqa: F401

    return thread_report()


def _cache() -> dict[str, Any]:
    from famcli import catalog

    cache = catalog.default_cache_dir()
    entries = [e for e in catalog.entries() if e["kind"] != "world"]
    cached = [e["name"] for e in entries if catalog.cached_path(e, cache) is not None]
    writable = os.access(cache if cache.exists() else cache.parent if cache.parent.exists() else Path.home(), os.W_OK)
    path_env = os.environ.get("FAMCLI_DATASETS_PATH", "")
    folders = [p for p in path_env.split(os.pathsep) if p]
    return {
        "folder": str(cache),
        "from": "FAMCLI_CACHE" if os.environ.get("FAMCLI_CACHE") else "the OS cache folder",
        "exists": cache.is_dir(),
        "writable": writable,
        "catalogue_datasets": len(entries),
        "cached": cached,
        "datasets_path": [{"folder": p, "exists": Path(p).is_dir()} for p in folders],
    }


def _compiler() -> dict[str, Any]:
    """The C compiler Python was built with (sysconfig CC), else cc, gcc or clang on the PATH."""
    candidates = []
    cc = (sysconfig.get_config_var("CC") or "").split()
    if cc:
        candidates.append(cc[0])
    candidates += [os.environ["CC"]] if os.environ.get("CC") else []
    candidates += ["cc", "gcc", "clang"]
    for name in dict.fromkeys(candidates):
        path = shutil.which(name)
        if path is None:
            continue
        try:
            out = subprocess.run([path, "--version"], capture_output=True, text=True, timeout=10)
            first = (out.stdout or out.stderr).strip().splitlines()
        except (OSError, subprocess.SubprocessError):
            first = []
        return {"found": True, "command": name, "path": path, "version": first[0] if first else None}
    return {"found": False, "command": None, "path": None, "version": None}


def _failed(exc: BaseException) -> dict[str, Any]:
    detail = str(exc).strip().splitlines()[0] if str(exc).strip() else ""
    return {"error": f"{type(exc).__name__}: {detail}" if detail else type(exc).__name__}


def _section(gather) -> Any:
    """``gather()``, or ``{"error": "…"}`` when it fails: doctor diagnoses a broken install, so it must survive one
    (an OpenCV that cannot load its libraries, a BLAS threadpoolctl cannot inspect, an unreadable cache)."""
    try:
        return gather()
    except Exception as exc:  # any import or runtime failure of the library inspected
        return _failed(exc)


def environment_report() -> dict[str, Any]:
    """Everything ``famcli doctor`` reports, as a JSON-ready dict.

    Returns
    -------
    dict
        ``famcli`` (version, location), ``python`` (version, implementation, executable, platform),
        ``dependencies`` (name → installed version or None, for every distribution famcli requires, then
        the optional ones), ``opencv`` (version, FFmpeg, video back-ends, which codecs write and read back
        4 frames), ``blas`` (threadpoolctl's libraries and their threads), ``threads`` (the thread policy and every pool's
        threads, :func:`famcli.infra.threads.thread_report`), ``cache`` (the dataset cache
        folder, which catalogue datasets it holds, ``$FAMCLI_DATASETS_PATH``), ``c_compiler``. A section
        that cannot be gathered (OpenCV fails to import, …) is ``{"error": "ImportError: …"}``.
    """
    import famcli

    required = dependency_names()
    optional = [n for n in dependency_names(extras=True) if n not in required]
    return {
        "famcli": {"version": famcli.__version__, "location": str(Path(famcli.__file__).parent)},
        "python": {"version": platform.python_version(), "implementation": platform.python_implementation(),
                   "executable": sys.executable, "platform": platform.platform()},
        "dependencies": {name: _version(name) for name in required},
        "optional_dependencies": {name: _version(name) for name in optional},
        "opencv": _section(_opencv),
        "blas": _section(_blas),
        "threads": _section(_threads),
        "cache": _section(_cache),
        "c_compiler": _section(_compiler),
    }


def _yes(flag: bool) -> str:
    return "yes" if flag else "no"


def format_report(report: dict[str, Any]) -> str:
    """The text of ``famcli doctor`` for an :func:`environment_report` dict."""
    lines = [f"famcli      {report['famcli']['version']}  ({report['famcli']['location']})"]
    py = report["python"]
    lines.append(f"python      {py['version']} {py['implementation']}  ({py['executable']})")
    lines.append(f"platform    {py['platform']}")
    lines.append("dependencies")
    width = max([len(n) for n in (*report["dependencies"], *report["optional_dependencies"])] + [10])
    for name, version in report["dependencies"].items():
        lines.append(f"  {name:<{width}}  {version or 'NOT INSTALLED'}")
    for name, version in report["optional_dependencies"].items():
        lines.append(f"  {name:<{width}}  {version or 'not installed'} (optional)")
    lines += _opencv_lines(report["opencv"])
    lines += _blas_lines(report["blas"])
    lines += _threads_lines(report["threads"])
    lines += _cache_lines(report["cache"])
    cc = report["c_compiler"]
    if "error" in cc:
        lines.append(f"c compiler  cannot be checked: {cc['error']}")
    else:
        lines.append("c compiler  " + (f"{cc['command']} ({cc['path']}): {cc['version']}" if cc["found"]
                                       else "none found (cc, gcc, clang)"))
    return "\n".join(lines)


def _opencv_lines(cv: dict[str, Any]) -> list[str]:
    if "error" in cv:
        return [f"opencv      CANNOT BE IMPORTED: {cv['error']} (reinstall opencv-python-headless, or install the "
                "system libraries it names)"]
    lines = []
    lines.append(f"opencv      {cv['version']}, FFmpeg {_yes(cv['ffmpeg'])}"
                 + (f" ({', '.join(f'{k} {v}' for k, v in cv['ffmpeg_libraries'].items())})" if cv["ffmpeg_libraries"] else ""))
    lines.append(f"  video readers  {', '.join(cv['video_backends']) or 'none'}")
    lines.append(f"  video writers  {', '.join(cv['video_writer_backends']) or 'none'}")
    for c in cv["video_codecs"]:
        state = "works" if c["works"] else (f"wrote, read {c['frames_read']} of 4 frames" if c["writes"] else "cannot write")
        if not c["works"] and c.get("ffmpeg_said"):
            state += f" (FFmpeg: {c['ffmpeg_said']})"
        lines.append(f"  {c['fourcc']:<4} .{c['container']:<4} {state}")
    return lines


def _blas_lines(blas: Any) -> list[str]:
    if isinstance(blas, dict) and "error" in blas:
        return [f"blas        cannot be inspected: {blas['error']}"]
    lines = ["blas" + ("" if blas else "        none found by threadpoolctl")]
    for b in blas:
        lines.append(f"  {b['internal_api']} {b['version']}, {b['num_threads']} threads ({b['threading_layer']}; "
                     f"{Path(str(b['filepath'])).name})")
    return lines


def _threads_lines(threads: dict[str, Any]) -> list[str]:
    if "error" in threads:
        return [f"threads     cannot be inspected: {threads['error']}"]
    policy = threads["policy"]
    head = (f"threads     {policy['threads']} for every pool ({policy['source']})" if policy["threads"] is not None
            else f"threads     {policy['source']}")
    pools = [f"{lib['internal_api']} {lib['num_threads']} ({lib['file']})" for lib in threads["libraries"] or []]
    if threads["opencv"] is not None:
        pools.append(f"opencv {threads['opencv']}")
    return [head + f"; {threads['cpus']} CPUs", "  " + ", ".join(pools)]


def _cache_lines(cache: dict[str, Any]) -> list[str]:
    if "error" in cache:
        return [f"cache       cannot be inspected: {cache['error']}"]
    lines = []
    lines.append(f"cache       {cache['folder']}  ({cache['from']}; "
                 + ("exists" if cache["exists"] else "not created yet") + f", writable {_yes(cache['writable'])})")
    lines.append(f"  data      {len(cache['cached'])} of {cache['catalogue_datasets']} catalogue datasets cached"
                 + (f": {', '.join(cache['cached'])}" if cache["cached"] else " (famcli datasets fetch NAME)"))
    for folder in cache["datasets_path"]:
        lines.append(f"  FAMCLI_DATASETS_PATH {folder['folder']}" + ("" if folder["exists"] else " (missing)"))
    return lines
