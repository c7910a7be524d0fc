"""The dataset catalog: manifests vs the real files, fetch --from, fetch over HTTP (a local server)."""

from __future__ import annotations

import contextlib
import functools
import hashlib
import http.server
import shutil
import threading
from pathlib import Path

import pytest

from famcli import catalog
from famcli.infra.errors import DatasetError, InputError
from conftest import assert_user_error

# From ../shared/datasets/README.md (the folder's own description), not from the manifests.
INDOOR = {"empty_warehouse_01", "lebombo", "st_fagans_interior", "studio_small_03", "adams_place_bridge"}
OUTDOOR = {"dikhololo_night", "forest_slope", "immenstadter_horn", "kiara_1_dawn", "potsdamer_platz",
           "rooitou_park", "venice_sunset"}


def _sha(path: Path) -> str:
    return hashlib.sha256(Path(path).read_bytes()).hexdigest()


def _leftovers(cache: Path) -> list[Path]:
    return [p for p in cache.rglob("*") if p.is_file()] if cache.exists() else []


# -- manifests ----------------------------------------------------------------------------


def test_polyhaven_manifests_match_the_shared_files(shared):
    folder = shared("polyhaven-hdri")
    files = sorted(folder.glob("*_1k.hdr"))
    assert len(files) == 12
    for f in files:
        name = f.name[: -len("_1k.hdr")]
        e = catalog.get_entry(name)
        assert e["kind"] == "panorama" and e["file"] == f.name
        assert e["sha256"] == _sha(f), name
        assert e["size_bytes"] == f.stat().st_size
        assert e["url"] == f"https://dl.polyhaven.org/file/ph-assets/HDRIs/hdr/1k/{name}_1k.hdr"
        assert e["licence"] == "CC0-1.0"
        assert e["indoor"] is (name in INDOOR), name
        assert name in INDOOR | OUTDOOR


def test_other_manifests_match_the_shared_files(shared):
    pano = shared("pannellum-jordan-pond/examplepano.jpg")
    e = catalog.get_entry("jordan-pond")
    assert e["sha256"] == _sha(pano) and e["licence"] == "CC-BY-SA-3.0" and "Petroff" in e["attribution"]
    assert e["indoor"] is False
    for db in ("example_grid", "example_route"):
        folder = shared(f"bob-example-databases/{db}")
        e = catalog.get_entry(f"bob-{db.replace('_', '-')}")
        listed = {f["file"]: f["sha256"] for f in e["files"]}
        on_disk = {f"{db}/{p.name}": _sha(p) for p in folder.iterdir()}
        assert listed == on_disk
    world = catalog.get_entry("photo-room")
    assert world["kind"] == "world" and world["files"] == []


# From ../shared/datasets/README.md's provenance paragraph and the licence files beside the data.
_SINGLE_FILES = {
    "bebop-movinghand": ("bebop-cyberzoo/Bebop_color_movinghand.avi", "video", "MIT",
                         "Huizerd/AE4317_Autonomous_Flight_of_MAVs/", "/opencv_tryout/Bebop_color_movinghand.avi"),
    "bebop-cyberzoo-frame": ("bebop-cyberzoo/cyberzoo.png", "image", "MIT",
                             "Huizerd/AE4317_Autonomous_Flight_of_MAVs/", "/ground_color/cyberzoo.png"),
    "ctu-spot-raw": ("ctu-spot-bags/raw.bag", "bag", "CC0-1.0", "ctu-vras/qoi_image_transport/", "/test/data/raw.bag"),
    "ctu-spot-compressed": ("ctu-spot-bags/compressed.bag", "bag", "CC0-1.0", "ctu-vras/qoi_image_transport/",
                            "/test/data/compressed.bag"),
}


def test_video_image_and_bag_manifests_match_the_shared_files(shared):
    assert "MIT License" in shared("bebop-cyberzoo/LICENSE_MIT.txt").read_text()
    assert "SPDX-License-Identifier: CC0-1.0" in shared("ctu-spot-bags/raw.bag.license").read_text()
    for name, (rel, kind, licence, repo, tail) in _SINGLE_FILES.items():
        f = shared(rel)
        e = catalog.get_entry(name)
        assert (e["kind"], e["licence"], e["collection"], e["file"]) == (kind, licence, *rel.split("/")), name
        assert e["sha256"] == _sha(f) and e["size_bytes"] == f.stat().st_size, name
        assert e["url"].startswith("https://raw.githubusercontent.com/" + repo) and e["url"].endswith(tail), name


def test_gantry_metadata_manifest_matches_the_shared_files(shared):
    folder = shared("bob-metadata-samples/gantry-2016-02-05_001")
    e = catalog.get_entry("bob-gantry-metadata")
    assert e["kind"] == "bob-metadata" and e["licence"] == "GPL-2.0" and e["collection"] == "bob-metadata-samples"
    listed = {f["file"]: (f["sha256"], f["size_bytes"]) for f in e["files"]}
    on_disk = {f"gantry-2016-02-05_001/{p.name}": (_sha(p), p.stat().st_size) for p in folder.iterdir()}
    assert listed == on_disk
    assert all("BrainsOnBoard/robot_gantry_matlab/" in f["url"] and "/imdb/2016-02-05_001/" in f["url"]
               for f in e["files"])


def test_every_collection_is_a_folder_of_the_shared_copy(shared_datasets):
    # so that `fetch --from ../shared/datasets` (DIR/<collection>/<file>) finds every entry
    for e in catalog.entries():
        for f in e["files"]:
            assert (shared_datasets / e["collection"] / f["file"]).is_file(), (e["name"], f["file"])


def test_collection_names_expand_to_their_entries():
    assert catalog.expand_names(["ctu-spot-bags"]) == ["ctu-spot-compressed", "ctu-spot-raw"]
    assert len(catalog.expand_names(["polyhaven-hdri"])) == 12
    assert catalog.expand_names(["lebombo", "polyhaven_hdri"])[0] == "lebombo"  # order kept, no duplicates
    assert len(catalog.expand_names(["lebombo", "polyhaven-hdri"])) == 12
    every = catalog.expand_names(fetch_all=True)
    assert sorted(every) == sorted(n for n in catalog.entry_names() if n != "photo-room")
    with pytest.raises(InputError, match="collections: .*ctu-spot-bags"):
        catalog.expand_names(["spot-bags"])


def test_fetch_all_from_the_shared_copy(cli, shared_datasets, tmp_path):
    cache = tmp_path / "cache"
    r = cli("-q", "datasets", "fetch", "--all", "--from", shared_datasets, "--cache", cache)
    assert r.exit_code == 0, r.stderr
    printed = [Path(p) for p in r.stdout.split()]
    assert len(printed) == len(catalog.entry_names()) - 1  # every entry but the built-in world
    for e in catalog.entries():
        for f in e["files"]:
            assert _sha(cache / e["collection"] / f["file"]) == f["sha256"], f["file"]
    r = cli("datasets", "fetch", "--cache", cache)
    assert_user_error(r, "name at least one dataset, or use --all")


def test_indoor_room_boxes_are_consistent():
    for name in sorted(INDOOR):
        e = catalog.get_entry(name)
        xmin, xmax, ymin, ymax, zmin, zmax = e["room_box_m"]
        # The box is relative to the capture point: the camera sits inside it, its floor is the
        # capture height below.
        assert xmin < 0 < xmax and ymin < 0 < ymax and zmin < 0 < zmax, name
        assert zmin == pytest.approx(-e["capture_height_m"]), name
        assert 1.0 <= e["capture_height_m"] <= 2.0, name
        assert e["room_box_approximate"] is True and e["room_box_reasoning"]
    for name in sorted(OUTDOOR):
        assert "room_box_m" not in catalog.get_entry(name)


def test_names_are_forgiving_and_unknown_names_list_the_known_ones():
    assert catalog.get_entry("lebombo_1k.hdr")["name"] == "lebombo"
    assert catalog.get_entry("Jordan_Pond")["name"] == "jordan-pond"
    with pytest.raises(InputError) as err:
        catalog.get_entry("no-such-set")
    msg = str(err.value)
    for n in ("lebombo", "photo-room", "jordan-pond", "bob-example-grid"):
        assert n in msg


# -- fetch --from --------------------------------------------------------------------------


def test_fetch_from_local_copy(cli, shared, tmp_path):
    src = shared("polyhaven-hdri/lebombo_1k.hdr")
    cache = tmp_path / "cache"
    # DIR/<collection>/<file>
    r = cli("datasets", "fetch", "lebombo", "--from", src.parent.parent, "--cache", cache)
    assert r.exit_code == 0, r.stderr
    got = cache / "polyhaven-hdri" / "lebombo_1k.hdr"
    assert r.stdout.strip() == str(got)
    assert got.read_bytes() == src.read_bytes()
    # DIR/<file>, into another cache, for a multi-file BoB database
    cache2 = tmp_path / "cache2"
    db = shared("bob-example-databases")
    r = cli("datasets", "fetch", "bob-example-grid", "--from", db, "--cache", cache2)
    assert r.exit_code == 0, r.stderr
    out = cache2 / "bob-example-databases" / "example_grid"
    assert sorted(p.name for p in out.iterdir()) == sorted(p.name for p in (db / "example_grid").iterdir())
    assert all(_sha(p) == _sha(db / "example_grid" / p.name) for p in out.iterdir())
    # resolve_panorama finds the cached copy by name, and knows a path's entry
    path, entry = catalog.resolve_panorama("lebombo", cache_dir=cache)
    assert path == got and entry["name"] == "lebombo"
    path, entry = catalog.resolve_panorama(str(src))
    assert path == src and entry["sha256"] == _sha(src)


def test_list_shows_sizes_and_cache_state(cli, shared, tmp_path):
    src = shared("polyhaven-hdri/lebombo_1k.hdr")
    cache = tmp_path / "cache"
    assert cli("datasets", "fetch", "lebombo", "--from", src.parent, "--cache", cache).exit_code == 0
    r = cli("datasets", "list", "--cache", cache)
    assert r.exit_code == 0, r.stderr
    rows = {line.split()[0]: line.split() for line in r.stdout.splitlines()[1:] if line.strip() and
            not line.startswith("cache:")}
    assert set(rows) == set(catalog.entry_names())
    mb = f"{src.stat().st_size / 2**20:.1f}"
    assert rows["lebombo"][-4:] == [mb, "MB", "yes", "yes"]  # size, indoor, cached
    assert rows["forest_slope"][-2:] == ["no", "no"]
    assert rows["photo-room"][-1] == "built-in"


def test_fetch_from_rejects_a_corrupt_copy_and_keeps_nothing(cli, shared, tmp_path):
    src = shared("polyhaven-hdri/lebombo_1k.hdr")
    bad = tmp_path / "copy"
    bad.mkdir()
    data = bytearray(src.read_bytes())
    data[1000] ^= 0xFF
    (bad / src.name).write_bytes(bytes(data))
    cache = tmp_path / "cache"
    r = cli("datasets", "fetch", "lebombo", "--from", bad, "--cache", cache)
    assert_user_error(r, "checksum mismatch", str(bad / src.name))
    assert _leftovers(cache) == []


def test_fetch_errors_keep_nothing(cli, tmp_path):
    cache = tmp_path / "cache"
    empty = tmp_path / "empty"
    empty.mkdir()
    r = cli("datasets", "fetch", "lebombo", "--from", empty, "--cache", cache)
    assert_user_error(r, "lebombo_1k.hdr not found in", str(empty / "polyhaven-hdri" / "lebombo_1k.hdr"))
    assert _leftovers(cache) == []
    r = cli("datasets", "fetch", "lebombo", "--from", tmp_path / "missing", "--cache", cache)
    assert_user_error(r, "the --from folder does not exist")
    r = cli("datasets", "fetch", "nope", "--cache", cache)
    assert_user_error(r, "unknown dataset 'nope'", "lebombo")
    r = cli("datasets", "fetch", "photo-room", "--cache", cache)
    assert_user_error(r, "built-in world")
    assert _leftovers(cache) == []


def test_resolve_panorama_not_fetched(tmp_path, monkeypatch, shared):
    monkeypatch.delenv("FAMCLI_DATASETS_PATH", raising=False)
    with pytest.raises(InputError, match="famcli datasets fetch lebombo"):
        catalog.resolve_panorama("lebombo", cache_dir=tmp_path)
    with pytest.raises(InputError, match="not a panorama"):
        catalog.resolve_panorama("bob-example-grid", cache_dir=tmp_path)
    with pytest.raises(InputError, match="catalog panoramas: .*lebombo"):
        catalog.resolve_panorama(tmp_path / "nothing.hdr", cache_dir=tmp_path)
    root = shared("polyhaven-hdri").parent
    monkeypatch.setenv("FAMCLI_DATASETS_PATH", str(root))
    path, entry = catalog.resolve_panorama("studio_small_03", cache_dir=tmp_path)
    assert path == root / "polyhaven-hdri" / "studio_small_03_1k.hdr" and entry["indoor"] is True


# -- fetch over HTTP (a local server on 127.0.0.1) -------------------------------------------


class _Quiet(http.server.SimpleHTTPRequestHandler):
    def log_message(self, *args):  # keep pytest output clean
        pass


@contextlib.contextmanager
def _serve(folder: Path):
    handler = functools.partial(_Quiet, directory=str(folder))
    server = http.server.ThreadingHTTPServer(("127.0.0.1", 0), handler)
    thread = threading.Thread(target=server.serve_forever, daemon=True)
    thread.start()
    try:
        yield f"http://127.0.0.1:{server.server_address[1]}"
    finally:
        server.shutdown()
        server.server_close()
        thread.join(5)


@pytest.fixture
def no_proxy(monkeypatch):
    for var in ("HTTP_PROXY", "http_proxy", "HTTPS_PROXY", "https_proxy", "ALL_PROXY", "all_proxy"):
        monkeypatch.delenv(var, raising=False)
    monkeypatch.setenv("NO_PROXY", "127.0.0.1,localhost")


def test_fetch_over_http(cli, shared, tmp_path, monkeypatch, no_proxy):
    src = shared("polyhaven-hdri/lebombo_1k.hdr")
    served = tmp_path / "www"
    served.mkdir()
    shutil.copyfile(src, served / src.name)  # a temporary copy, never committed
    cache = tmp_path / "cache"
    with _serve(served) as url:
        monkeypatch.setenv("FAMCLI_CATALOG_BASE_URL", url)
        r = cli("--quiet", "datasets", "fetch", "lebombo", "--cache", cache)
        assert r.exit_code == 0, r.stderr
        got = cache / "polyhaven-hdri" / src.name
        assert got.read_bytes() == src.read_bytes()
        # A second fetch finds the verified copy; removing the server's file shows no download happens.
        (served / src.name).unlink()
        r = cli("--quiet", "datasets", "fetch", "lebombo", "--cache", cache)
        assert r.exit_code == 0 and r.stdout.strip() == str(got)
    assert _leftovers(cache) == [got]


def test_fetch_over_http_checksum_mismatch_keeps_nothing(cli, shared, tmp_path, no_proxy):
    src = shared("polyhaven-hdri/lebombo_1k.hdr")
    served = tmp_path / "www"
    served.mkdir()
    data = bytearray(src.read_bytes())
    data[-1] ^= 0x01
    (served / src.name).write_bytes(bytes(data))
    cache = tmp_path / "cache"
    with _serve(served) as url:
        r = cli("--quiet", "datasets", "fetch", "lebombo", "--cache", cache, "--base-url", url)
        assert_user_error(r, "checksum mismatch", f"{url}/lebombo_1k.hdr", catalog.get_entry("lebombo")["sha256"])
        assert _leftovers(cache) == []
        r = cli("--quiet", "datasets", "fetch", "forest_slope", "--cache", cache, "--base-url", url)
        assert_user_error(r, "could not download", f"{url}/forest_slope_1k.hdr")
    assert _leftovers(cache) == []


def test_fetch_library_raises_dataset_error_on_mismatch(shared, tmp_path, no_proxy):
    src = shared("polyhaven-hdri/lebombo_1k.hdr")
    served = tmp_path / "www"
    served.mkdir()
    (served / src.name).write_bytes(b"not an hdr")
    with _serve(served) as url, pytest.raises(DatasetError):
        catalog.fetch("lebombo", cache_dir=tmp_path / "c", base_url=url)
    assert _leftovers(tmp_path / "c") == []
