"""A fitted familiarity model as dependency-free C99: ``PREFIX_model.h``, ``PREFIX_model.c``, ``PREFIX_main.c``.

The C does what :class:`famcli.model.FamiliarityModel` and
:class:`famcli.homing.strategies.WindowStrategy` do, step by step:

- **raw**: greyscale as OpenCV's ``COLOR_RGB2GRAY`` for uint8 (``(9798 R + 19235 G + 3735 B + 2¹⁴) >> 15``),
  ``INTER_AREA`` resize as OpenCV computes it for uint8 (its three paths: 2×2 sums rounded half up,
  other whole factors averaged in float, other factors weighed by overlap in float), ÷ 255 in
  float32, optional z-score in double;
- **textons**: each patch labelled by the float64 argmax of famcli's float32 scores
  (as :func:`famcli.features.textons._best_textons` labels it); all patches by per-column
  cumulative counts, or ``patches_per_image`` sampled by PCG32 as :mod:`famcli.features.sampling`
  samples them (the same positions), each label computed once per frame when first needed;
- **edges**: the greyscale and resize of raw, then the 3×3 Sobel x-derivative with OpenCV's
  reflected border, column sums of its absolute values (exact integers), divided by their sum in
  float32 or z-scored in double;
- **hsv**: OpenCV's integer ``COLOR_RGB2HSV_FULL`` (its division tables), the saturation threshold
  and bins of :class:`famcli.features.hsv.HsvHistogram`;
- **perfect memory**: −min SSD over the stored vectors, in double; **Infomax**: −Σ|W x'| of the
  standardised input, in double; the stored views / weights float32 (value-major, for the window
  step's vectorised float32 ranking, whose near-ties are rescored in double: docs/export-c.md), or
  uint8 codes with one offset and scale (``uint8=True``);
- **window step**: the crop's columns by the crop rule in exact rationals, windows every
  ``step_px`` columns placed symmetrically about them, yaw by the pinhole model, ties to the
  smallest turn then the leftmost.

Templates are text files in ``templates/`` (``string.Template``: ``${P}`` is the prefix); the
model's arrays are written as ``static const`` data.
"""

from __future__ import annotations

import os
import string
from fractions import Fraction
from pathlib import Path
from typing import Any, Mapping

import numpy as np

from famcli.infra.errors import ParameterError
from famcli.infra.limits import MAX_FRAME_PIXELS

__all__ = ["SUPPORTED", "c_sources", "write_c_model", "check_prefix", "quantise_uint8"]

_TEMPLATES = Path(__file__).with_name("templates")
#: The representations and memories an export covers.
SUPPORTED = {"representation": ("raw", "textons", "hsv", "edges"), "memory": ("perfect", "infomax")}
_REPRESENTATION_IDS = {"raw": 1, "textons": 2, "hsv": 3, "edges": 4}
_MEMORY_IDS = {"perfect": 1, "infomax": 2}
#: Why a memory kind has no export (the one Error: line says it).
_NOT_EXPORTED = {
    "mb": "its C template (the Kenyon-cell wiring as index arrays, a top-k or threshold code per window) is not "
          "written yet; score and simulate it in Python",
}
_MAX_DENOMINATOR = 1_000_000  # as famcli.features.crop
_CHUNK = 8  # windows the C scores together (templates/model.c CHUNK)
#: The C refuses frames above famcli's own cap (famcli.infra.limits) and wider or higher than this (int sums
#: of a column or row of pixels, and OpenCV's own limit on an image's side, stay far from overflowing).
MAX_FRAME_SIDE = 32767


def _template(name: str) -> string.Template:
    return string.Template((_TEMPLATES / name).read_text())


def check_prefix(name: str) -> str:
    """``name`` if it can prefix C identifiers: an ASCII letter, then letters, digits and underscores.

    Not an underscore first: the generated names (``NAME_model``, ``NAME_UP_VECTOR_LEN``) would then begin
    with ``__`` or ``_`` and a capital, which C reserves for the implementation (C99 §7.1.3).
    """
    if not (isinstance(name, str) and name.isascii() and name[:1].isalpha()
            and all(c.isalnum() or c == "_" for c in name)):
        raise ParameterError("name", f"name {name!r} is not a C identifier prefix: an ASCII letter first, then "
                                     "letters, digits and _ (a leading _ makes names C reserves)")
    return name


def _c_float(text: str) -> str:
    # "0" and "1" need a point to take the f suffix
    return (text if any(c in text for c in ".e") else text + ".0") + "f"


def _initialiser(items: list[str], per_line: int) -> str:
    """C array initialiser items, ``per_line`` to an indented line."""
    return "    " + ",\n    ".join(", ".join(items[i:i + per_line]) for i in range(0, len(items), per_line))


def _floats(values: np.ndarray, per_line: int = 8) -> str:
    """float32 values as C literals that read back exactly (9 significant digits)."""
    items = [_c_float(f"{float(v):.9g}") for v in np.asarray(values, dtype=np.float32).ravel()]
    return _initialiser(items, per_line) if items else "    0.0f"


def _doubles(values: np.ndarray, per_line: int = 4) -> str:
    """float64 values as C literals that read back exactly (Python's shortest round-trip repr)."""
    return _initialiser([repr(float(v)) for v in np.asarray(values, dtype=np.float64).ravel()], per_line)


def _crop_fractions(crop) -> tuple[int, int, int, int]:
    if crop is None:
        return 0, 1, 1, 1
    x0, x1 = (Fraction(v).limit_denominator(_MAX_DENOMINATOR) for v in crop)
    return x0.numerator, x0.denominator, x1.numerator, x1.denominator


def _checked_size(size) -> tuple[int, int]:
    from famcli.infra.limits import MAX_FRAME_PIXELS

    if not (isinstance(size, (list, tuple)) and len(size) == 2
            and all(isinstance(v, (int, np.integer)) and not isinstance(v, bool) and v > 0 for v in size)
            and int(size[0]) * int(size[1]) <= MAX_FRAME_PIXELS):
        raise ParameterError("memory", f"the memory's size {size!r} is not [width, height] in whole pixels of at "
                                       f"most {MAX_FRAME_PIXELS:,} pixels")
    return int(size[0]), int(size[1])


def _comment(lines: list[str]) -> str:
    return "\n".join(f" * {line}".rstrip() for line in lines)


def _gray_parts(model, P: str) -> dict[str, Any]:
    """raw and edges: greyscale, the area resize (templates/area.c), then the representation's own step."""
    rep = model.representation
    kind = rep.name
    size = rep.get_params().get("size") or (model.memory.metadata or {}).get("image_size")
    if not size:
        raise ParameterError("memory", f"the {kind} memory records no image size; rebuild it with famcli build-memory")
    vw, vh = _checked_size(size)
    if rep.normalise == "clahe":
        raise ParameterError("memory", "the exported C has no CLAHE: export a memory built without normalise clahe")
    zscore = rep.normalise == "zscore"
    length = vw * vh if kind == "raw" else vw
    code = _template("area.c").substitute(P=P, P_UP=P.upper(), VW=vw, VH=vh)
    if kind == "raw":
        code += _template("raw.c").substitute(P=P, P_UP=P.upper(), VW=vw, VH=vh, zscore=int(zscore),
                                              zscore_note=", z-scored (mean 0, s.d. 1, in double)" if zscore else "")
    else:
        code += _template("edges.c").substitute(P=P, P_UP=P.upper(), VW=vw, VH=vh, zscore=int(zscore),
                                                normalise_note="z-scored (mean 0, s.d. 1, in double)" if zscore else
                                                "divided by their sum in float32 (all zeros without an edge)")
    # gray + small + tables (2 entries per source column and row, 12 bytes each, 16 allowed) + sums + vector
    # + the batch of a step's windows (templates/area.c prepare_windows): their small images, two rows of sums, the
    # frame in float32 (or a resized strip), a strip's x table
    work = (f"(((size_t)(width) * (size_t)(height) + 7u) + ({vw * vh}u + 7u) + 24u + 32u * ((size_t)(width) + (size_t)(height)) "
            f"+ 16u + {8 * vw}u + 8u + {4 * length}u + 8u + 24u + ((size_t)(width) + 1u) * {vw * vh + 8 * vw}u + 16u "
            f"+ 4u * (size_t)(width) * (size_t)(height) + 8u + 32u * (size_t)(width) + 8u)")
    return {"code": code, "vector_len": length, "vector_len_expr": "VW * VH" if kind == "raw" else "VW", "work": work,
            "describe": f"{kind} {vw}x{vh}" + (" z-scored" if zscore else ""),
            "defines": [f"#define {P.upper()}_{kind.upper()}_WIDTH {vw}", f"#define {P.upper()}_{kind.upper()}_HEIGHT {vh}"]}


def _ints(values, per_line: int = 12) -> str:
    return _initialiser([str(int(v)) for v in values], per_line)


def _hsv_parts(model, P: str) -> dict[str, Any]:
    from famcli.features.hsv import saturation_threshold_u8

    rep = model.representation
    i = np.arange(1, 256, dtype=np.float64)
    # OpenCV's tables (saturate_cast<int> of a double: round half to even, as np.rint)
    sdiv = np.concatenate([[0], np.rint((255 << 12) / i)]).astype(np.int64)
    hdiv = np.concatenate([[0], np.rint((256 << 12) / (6.0 * i))]).astype(np.int64)
    code = _template("hsv.c").substitute(P=P, P_UP=P.upper(), bins=rep.bins, s_min=saturation_threshold_u8(rep.min_saturation),
                                         min_saturation=f"{rep.min_saturation:g}", sdiv=_ints(sdiv), hdiv=_ints(hdiv))
    work = f"(((size_t)(width) + 1u) * {8 * rep.bins}u + 8u + {8 * rep.bins}u + 8u)"
    return {"code": code, "vector_len": 2 * rep.bins, "vector_len_expr": "2 * BINS", "work": work,
            "describe": rep.describe(),
            "defines": [f"#define {P.upper()}_HSV_BINS {rep.bins}"]}


def _rounded_up_l1(rows: np.ndarray) -> np.ndarray:
    """sum_j |r_ij| of float32 rows, in float64, as the float32 just above: an upper bound for a C error bound."""
    l1 = np.abs(np.asarray(rows, dtype=np.float32).astype(np.float64)).sum(axis=1) * (1.0 + 1e-12)
    return np.nextafter(l1.astype(np.float32), np.float32(np.inf))


def _texton_score_errors(aug: np.ndarray) -> np.ndarray:
    """Per texton, a bound on |float32 score − exact score| of a patch of 0–255 pixels (templates/textons.c).

    The C sums ``offset + Σ_j p_j t_j`` in float32 in value order: Higham's γ_(n+2) (n values, their
    products and the offset) of ``255 Σ_j |t_j| + |offset|``, with 1 % for this bound's own rounding.
    """
    n = aug.shape[1] - 1
    u = 2.0 ** -24
    gamma = (n + 2) * u / (1 - (n + 2) * u)
    scale = 255.0 * _rounded_up_l1(aug[:, :-1]).astype(np.float64) + np.abs(aug[:, -1].astype(np.float64))
    bound = 1.01 * gamma * scale + 1e-30
    return np.nextafter(bound.astype(np.float32), np.float32(np.inf))


def _textons_parts(model, P: str) -> dict[str, Any]:
    from famcli.features.sampling import SAMPLER

    rep = model.representation
    n_sample = rep.patches_per_image or 0
    d = rep.dictionary
    aug = rep._scaled_augmented()  # [t / 255, -|t|^2 / 2] float32: the scores Python takes the argmax of
    K, n = aug.shape[0], aug.shape[1] - 1
    channels = 1 if d.gray else 3
    seed = int(rep.random_state) % (1 << 64)
    note = ("the patches whose corner lies in it (all patches, as the thesis)" if not n_sample else
            f"{n_sample} patches sampled as famcli samples them ({SAMPLER}, seed {rep.random_state})")
    code = _template("textons.c").substitute(P=P, P_UP=P.upper(), p=d.patch_size, K=K, channels=channels,
                                             patch_kind="greyscale" if d.gray else "RGB", n_sample=n_sample,
                                             sample_note=note, random_state=seed,
                                             textons=_floats(aug[:, :-1].T), offsets=_floats(aug[:, -1]),
                                             texton_error=_floats(_texton_score_errors(aug)),
                                             texton_error_max=repr(float(_texton_score_errors(aug).max())))
    if n_sample:  # image, a label per patch, a bit per position, the pattern, the state, the vector (+ alignment)
        work = (f"((size_t)(width) * (size_t)(height) * {channels + 4}u + ((size_t)(width) * (size_t)(height) + 7u) / 8u "
                f"+ {4 * n_sample + 4 * K + 72}u)")
    else:
        work = (f"((size_t)(width) * (size_t)(height) * {channels}u + 8u + ((size_t)(width) + 1u) * {4 * K}u + 8u "
                f"+ {4 * K}u + 8u)")
    defines = [f"#define {P.upper()}_N_TEXTONS {K}", f"#define {P.upper()}_PATCH_SIZE {d.patch_size}",
               f"#define {P.upper()}_PATCHES_PER_WINDOW {n_sample} /* 0: all */"]
    if n != d.patch_size ** 2 * channels:
        raise ParameterError("textons", f"the texton dictionary holds textons of {n} values, not the {d.patch_size}x"
                                        f"{d.patch_size}x{channels} of its patches")
    return {"code": code, "vector_len": K, "vector_len_expr": "N_TEXTONS", "work": work, "describe": rep.describe(),
            "data_bytes": 4 * K * (n + 1),
            "defines": defines}


def quantise_uint8(values: np.ndarray) -> tuple[np.ndarray, float, float]:
    """``values`` as uint8 codes q with one offset and scale: v ≈ offset + scale · q, |error| ≤ scale / 2.

    offset = min(v), scale = (max(v) − min(v)) / 255 (1 when all values are equal, every code 0).
    """
    v = np.asarray(values, dtype=np.float64)
    lo, hi = float(v.min()), float(v.max())
    scale = (hi - lo) / 255.0 if hi > lo else 1.0
    q = np.clip(np.rint((v - lo) / scale), 0, 255).astype(np.uint8)
    return q, lo, scale


def _align8(n: int) -> int:
    return (n + 7) // 8 * 8


def _size_check(array: str, length: str) -> str:
    """A C99 compile-time check (a negative array size fails) that ``array`` has ``length`` elements."""
    return (f"typedef char {array}length_check[(sizeof {array} / sizeof {array}[0] == ({length})) ? 1 : -1];\n")


def _array(name: str, what: str, values: np.ndarray, P: str, macro: str, uint8: bool) -> tuple[str, int, str]:
    """C data of a (rows, VECTOR_LEN) array read through ``macro(i, j)``: float32, or uint8 with a scale.

    Stored column-major (value j of every row, then value j + 1): the window step's inner loop runs across
    rows (templates/perfect.c, infomax.c).
    """
    rows, cols = values.shape
    index = f"(size_t)(j) * {rows}u + (size_t)(i)"
    values = np.asarray(values).T
    # The array takes its length from its values; the compiler checks it against the sizes the code indexes by.
    check = _size_check(name, f"(size_t){rows}u * {P.upper()}_VECTOR_LEN")
    if not uint8:
        return (f"/* {what}, float32, column-major ({rows} x {cols}: value j of every row, then j + 1) */\n"
                f"static const float {name}[] = {{\n{_floats(values)}\n}};\n{check}"
                f"#define {macro}(i, j) ((double){name}[{index}])\n"), 4 * rows * cols, "float32"
    q, lo, scale = quantise_uint8(values)
    return (f"/* {what}, quantised to uint8: value = {name}_OFFSET + {name}_SCALE * code (|error| <= scale / 2) */\n"
            f"static const unsigned char {name}[] = {{\n{_ints(q.ravel(), per_line=20)}\n}};\n{check}"
            f"static const double {name}_OFFSET = {lo!r}, {name}_SCALE = {scale!r};\n"
            f"#define {macro}(i, j) ({name}_OFFSET + {name}_SCALE * (double){name}[{index}])\n"), rows * cols, \
        f"uint8 (offset {lo:.6g}, scale {scale:.6g})"


def _infomax_parts(model, P: str, uint8: bool = False) -> dict[str, Any]:
    mem = model.memory
    W = np.asarray(mem.weights_, dtype=np.float64)
    m, d = W.shape
    data, nbytes, kind = _array("WEIGHTS_", f"the Infomax weights ({m} units x {d} inputs)", W, P, "WEIGHT", uint8)
    data += f"static const double INFOMAX_OFFSET = {float(mem.offset_)!r}, INFOMAX_SCALE = {float(mem.scale_)!r};\n"
    data += f"#define WEIGHTS_UINT8 {int(uint8)}\n"
    if not uint8:  # each input's weights' L1 norm, rounded up: the error bound of the window step's float32 scores
        data += (f"/* sum_i |W_ij| of the float32 weights, per input j (rounded up) */\n"
                 f"static const float WEIGHTS_L1_[] = {{\n{_floats(_rounded_up_l1(W.T))}\n}};\n"
                 + _size_check("WEIGHTS_L1_", f"(size_t){P.upper()}_VECTOR_LEN"))
    code = _template("infomax.c").substitute(P=P, P_UP=P.upper(), n_units=m, offset=f"{mem.offset_:.6g}",
                                             scale=f"{mem.scale_:.6g}")
    scratch = _align8(8 * d) + _align8(4 * _CHUNK * d)  # x' in double, a chunk's x' in float32
    return {"data": data, "code": code, "defines": [f"#define {P.upper()}_N_UNITS {m}"], "bytes": nbytes,
            "scratch": scratch,
            "describe": f"Infomax of {m} units ({mem.n_samples_seen_} views learned), weights {kind}"}


def _perfect_parts(model, P: str, uint8: bool = False) -> dict[str, Any]:
    vectors = np.asarray(model.memory.vectors_, dtype=np.float32)
    n, d = vectors.shape
    data, nbytes, kind = _array("STORED_", f"the {n} stored views", vectors, P, "STORED", uint8)
    data += (f"#define STORED_UINT8 {int(uint8)}\n"
             + ("#define STORED_OFFSET STORED__OFFSET\n#define STORED_SCALE STORED__SCALE\n" if uint8 else ""))
    if not uint8:  # the window step ranks views by |v|² − 2 x·v (templates/perfect.c)
        norm2 = np.square(vectors.astype(np.float64)).sum(axis=1)  # squares of float32 are exact in float64
        # the largest |v|² and |v| enter only the error bound, whose 1 % margin covers their rounding
        data += (f"/* |v_i|^2 of each stored view in double, and the largest |v|^2 and |v| (the ranking's error "
                 f"bound) */\nstatic const double STORED_NORM2_[] = {{\n{_doubles(norm2)}\n}};\n"
                 + _size_check("STORED_NORM2_", f"(size_t){n}u")
                 + f"static const double STORED_NORM2_MAX = {float(norm2.max())!r}, "
                 f"STORED_NORM_MAX = {float(np.sqrt(norm2.max()))!r};\n")
        nbytes += 8 * n + 16
    code = _template("perfect.c").substitute(P=P, P_UP=P.upper(), n_stored=n)
    scratch = _align8(4 * _CHUNK * n) + _align8(4 * _CHUNK * d) * uint8  # a chunk's float32 SSDs (and queries as codes)
    return {"data": data, "code": code, "defines": [f"#define {P.upper()}_N_STORED {n}"], "bytes": nbytes,
            "scratch": scratch,
            "describe": f"perfect memory of {n} views, {kind}"}


def _check_vector_len(model, vector_len: int) -> None:
    """VECTOR_LEN (from the representation's sizes) must be the length of the vectors the memory stores.

    A header whose size disagrees with its vectors would otherwise give C that reads past its arrays.
    """
    mem = model.memory
    arrays = {"perfect": lambda: np.shape(mem.vectors_), "infomax": lambda: np.shape(mem.weights_)}
    shape = arrays[mem.kind]()
    if len(shape) != 2 or shape[1] != vector_len or mem.n_features_in_ != vector_len:
        raise ParameterError("memory", f"the memory's {model.representation.describe()} gives vectors of "
                                       f"{vector_len:,} values, but its stored {mem.kind} arrays are {shape} "
                                       "(the memory file is damaged); nothing was written")


def _size_check_expr(left: str, right: str) -> str:
    name = left.lower() + "_check"
    return f"typedef char {name}[(({left}) == ({right})) ? 1 : -1]; /* compile-time check */\n"


def c_sources(model, name: str = "famcli", provenance: Mapping[str, Any] | None = None,
              uint8: bool = False) -> dict[str, str]:
    """The C sources of a fitted model: file name → text (``NAME_model.h``, ``NAME_model.c``, ``NAME_main.c``).

    Parameters
    ----------
    model : famcli.model.FamiliarityModel
        Fitted (a memory loaded with :func:`famcli.model.load_model`).
    name : str
        The prefix of every public identifier and file.
    provenance : mapping, optional
        Lines for the header comment (famcli version, source checksums …), ``key: value``.
    uint8 : bool
        Store the perfect memory's views (or the Infomax weights) as uint8 codes with one offset
        and scale (:func:`quantise_uint8`) instead of float32: a quarter of the bytes.
    """
    P = check_prefix(name)
    rep = model.representation.name
    kind = model.memory.kind
    if rep not in SUPPORTED["representation"]:
        raise ParameterError("representation", f"famcli export c covers the {', '.join(SUPPORTED['representation'])} "
                                               f"representation{'s' * (len(SUPPORTED['representation']) > 1)}, not {rep}")
    if kind not in SUPPORTED["memory"]:
        why = _NOT_EXPORTED.get(kind, "no C template is written for it")
        raise ParameterError("memory", f"famcli export c covers {' and '.join(SUPPORTED['memory'])} memories, not "
                                       f"{kind}: {why}")
    r = {"raw": _gray_parts, "edges": _gray_parts, "textons": _textons_parts, "hsv": _hsv_parts}[rep](model, P)
    _check_vector_len(model, r["vector_len"])
    m = {"perfect": _perfect_parts, "infomax": _infomax_parts}[kind](model, P, uint8=uint8)
    # the representation's sizes give VECTOR_LEN (checked by the compiler too)
    r["code"] += _size_check_expr(f"{P.upper()}_VECTOR_LEN", r["vector_len_expr"])
    p0, q0, p1, q1 = _crop_fractions(model.crop)
    lines = [f"{k}: {v}" for k, v in (provenance or {}).items()]
    lines += [f"model: {r['describe']}, {m['describe']}",
              f"model data: {m['bytes'] + r.get('data_bytes', 0):,} bytes of static const arrays"]
    prov = _comment(lines)
    defines = "\n".join(r["defines"] + m["defines"]) + "\n"
    common = dict(P=P, P_UP=P.upper(), provenance=prov)
    header = _template("model.h").substitute(
        **common, representation_id=_REPRESENTATION_IDS[rep], representation_name=rep, memory_id=_MEMORY_IDS[kind],
        memory_name=kind, vector_len=r["vector_len"], header_defines=defines,
        # the representation's part, every window's score and error bound, the memory's scratch
        work_bytes_expr=f"{r['work']} + 16u * ((size_t)(width) + 1u) + {4 * _CHUNK * r['vector_len'] + m['scratch'] + 24}u",
        max_frame_pixels=MAX_FRAME_PIXELS, max_frame_side=MAX_FRAME_SIDE)
    source = _template("model.c").substitute(
        **common, data=m["data"], crop_p0=p0, crop_q0=q0, crop_p1=p1, crop_q1=q1,
        representation_code=r["code"], memory_code=m["code"])
    driver = _template("main.c").substitute(P=P, P_UP=P.upper())
    return {f"{P}_model.h": header, f"{P}_model.c": source, f"{P}_main.c": driver}


def write_c_model(model, out: os.PathLike | str, name: str = "famcli", provenance: Mapping[str, Any] | None = None,
                  uint8: bool = False, overwrite: bool = False) -> list[Path]:
    """Write :func:`c_sources` into the folder ``out`` (built atomically); returns the files written."""
    from famcli.infra.atomic import atomic_dir

    sources = c_sources(model, name=name, provenance=provenance, uint8=uint8)
    with atomic_dir(out, overwrite) as tmp:
        for fname, text in sources.items():
            (tmp / fname).write_text(text)
    return [Path(out) / f for f in sources]
