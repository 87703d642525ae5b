"""pytest suite of the Python package `sibap` (run by crates/python/ci.sh)."""

import json
import os
import pathlib
import pickle
import re
import struct
import zlib

import numpy as np
import pytest

import sibap

REPO = pathlib.Path(__file__).resolve().parents[3]
SUITE = REPO / "conformance"
MANIFEST = json.loads((SUITE / "manifest.json").read_text())


@pytest.fixture(scope="session")
def corpus():
    """The CMU corpus beside the repository (never copied into it): a test that needs
    it fails under CI=true when it is absent, and is skipped (counted in pytest's
    summary line) elsewhere. SIBAP_CORPUS_DIR points elsewhere, as for the Rust tests."""
    d = pathlib.Path(os.environ.get("SIBAP_CORPUS_DIR") or REPO.parent / "shared" / "corpus")
    if not d.is_dir():
        if os.environ.get("CI") == "true":
            pytest.fail(f"CI=true but the CMU corpus is missing at {d}")
        pytest.skip(f"needs the CMU corpus at {d}")
    return d


def amc_excerpt(src, frames, dst):
    """The first `frames` frames of an AMC file (a frame starts at a line holding only
    its number), written to `dst`."""
    out = []
    for line in src.read_text().splitlines(keepends=True):
        if line.strip().isdigit() and int(line.strip()) > frames:
            break
        out.append(line)
    dst.write_text("".join(out))
    return dst


@pytest.fixture(scope="session")
def walk20(corpus, tmp_path_factory):
    """35_01.amc cut to 20 frames, with its ASF."""
    d = tmp_path_factory.mktemp("walk20")
    return amc_excerpt(corpus / "amc" / "35_01.amc", 20, d / "35_01-20.amc"), corpus / "amc" / "35.asf"


def test_versions():
    assert re.fullmatch(r"\d+\.\d+\.\d+", sibap.__version__)
    assert sibap.SPEC_VERSION.startswith("SIB ")
    assert sibap.MODES == ("predictive", "prefix", "improved", "paper")


# ---------------------------------------------------------------------------------
# The conformance suite, every vector, through Python


def ulps(a, b):
    """Units in the last place between float32 arrays (as int64 distances)."""
    def key(x):
        i = x.view(np.int32).astype(np.int64)
        return np.where(i < 0, -(i & 0x7FFFFFFF), i)
    return np.abs(key(a) - key(b))


@pytest.mark.parametrize("entry", MANIFEST["vectors"], ids=[e["name"] for e in MANIFEST["vectors"]])
@pytest.mark.parametrize("as_path", [True, False], ids=["path", "bytes"])
def test_conformance_vector(entry, as_path):
    path = SUITE / entry["file"]
    data = path if as_path else path.read_bytes()
    expect = entry["expect"]
    if expect["result"] == "decode":
        frames = sibap.decode(data)
        assert frames.dtype == np.float32
        assert frames.shape == (expect["frames"], expect["dofs"])
        want = (SUITE / expect["output"]).read_bytes()
        got = frames.astype("<f4").tobytes()
        if expect["tolerance_ulps"] == 0:
            assert got == want
        else:
            w = np.frombuffer(want, dtype="<f4").reshape(frames.shape)
            assert ulps(frames, w).max() <= expect["tolerance_ulps"]
    else:
        with pytest.raises(sibap.SibError) as info:
            sibap.decode(data)
        assert (info.value.code, info.value.offset) == (expect["error"], expect["offset"])
        assert str(info.value).startswith(f"{expect['error']} at byte {expect['offset']}: ")


def test_every_vector_passes_summary():
    """One line in the style of the runner: N passed, N failed."""
    passed = failed = 0
    for e in MANIFEST["vectors"]:
        x = e["expect"]
        try:
            got = sibap.decode(SUITE / e["file"]).astype("<f4").tobytes()
            ok = x["result"] == "decode" and got == (SUITE / x["output"]).read_bytes()
        except sibap.SibError as err:
            ok = x["result"] == "reject" and (err.code, err.offset) == (x["error"], x["offset"])
        passed, failed = passed + ok, failed + (not ok)
    print(f"conformance through Python: {passed} passed, {failed} failed of {len(MANIFEST['vectors'])}")
    assert failed == 0


def test_validate_agrees_with_the_manifest():
    for e in MANIFEST["vectors"]:
        report = sibap.validate(SUITE / e["file"])
        x = e["expect"]
        if x["result"] == "decode":
            assert report["valid"], e["name"]
        else:
            assert not report["valid"], e["name"]
            errors = [(i["code"], i["offset"]) for i in report["issues"] if i["severity"] == "error"]
            assert errors, e["name"]
        assert report["errors"] == sum(i["severity"] == "error" for i in report["issues"])


def test_read_header():
    e = next(v for v in MANIFEST["vectors"] if v["expect"]["result"] == "decode")
    h = sibap.read_header(SUITE / e["file"])
    assert (h["frame_count"], h["source_dofs"]) == (e["expect"]["frames"], e["expect"]["dofs"])
    assert h["version"] in ("1.0", "1.1")
    assert len(h["initial_pose"]) == h["source_dofs"]


# ---------------------------------------------------------------------------------
# Exceptions


def test_exceptions_carry_code_offset_and_message():
    good = (SUITE / next(v for v in MANIFEST["vectors"] if v["expect"]["result"] == "decode")["file"]).read_bytes()
    with pytest.raises(sibap.SibError) as info:
        sibap.decode(good[:-3])
    e = info.value
    assert isinstance(e, ValueError)
    assert e.code == "TRUNCATED" and e.offset == len(good) - 3 and e.message
    assert str(e) == f"TRUNCATED at byte {len(good) - 3}: {e.message}"
    assert e.args == ("TRUNCATED", len(good) - 3, e.message)
    again = pickle.loads(pickle.dumps(e))
    assert (again.code, again.offset, again.message) == (e.code, e.offset, e.message)
    with pytest.raises(sibap.SibError, match="BAD_SIGNATURE at byte 0"):
        sibap.decode(b"not a SIB file")
    with pytest.raises(sibap.SibError) as info:
        sibap.read_header(b"")
    assert info.value.code == "TRUNCATED"
    # Other input kinds.
    assert sibap.decode(bytearray(good)).shape == sibap.decode(memoryview(good)).shape
    assert sibap.decode(str(SUITE / "vectors" / "v-anc-before-skel.sib")).shape[0] > 0
    with pytest.raises(OSError):
        sibap.decode("/nonexistent/file.sib")
    with pytest.raises(TypeError):
        sibap.decode(12345)
    # The class itself: constructible like any exception.
    err = sibap.SibError("BAD_CRC", 118, "chunk CRC does not match")
    assert str(err) == "BAD_CRC at byte 118: chunk CRC does not match"
    assert sibap.SibError.__module__ == "sibap"


# ---------------------------------------------------------------------------------
# Compact files (SIB 1.5)


def sib_chunk(kind, payload):
    return struct.pack("<I", len(payload)) + kind + payload + struct.pack("<I", zlib.crc32(kind + payload))


def doc_example_sib():
    """The format crate's doc example (2 DOFs, 3 frames, one dense segment), by hand."""
    head = bytes([1, 0, 0, 8]) + struct.pack("<IIIHHHH", 30, 1, 3, 2, 2, 1, 2) + bytes([0b11])
    head += struct.pack("<HHff", 0, 1, 0.0, 10.0)
    segm = struct.pack("<IHBBI", 1, 2, 0, 0, 2) + struct.pack("<ff", -1.0, 2.0) + struct.pack("<fBfB", 0.5, 1, 0.25, 0)
    return b"\x8aSIB\r\n\x1a\n" + sib_chunk(b"HEAD", head) + sib_chunk(b"SEGM", segm) + sib_chunk(b"DONE", b"")


def doc_example_compact():
    """The same file as a compact file, by hand from the layout of spec 14: form 0x20
    (index_bits and fdf written, dof_mask, sorted columns, the whole pose), then
    index_bits, rate_num, frame_count, M, fdf, segment_frames as varints, the mask, the
    pose; one segment: mode_flags, table_len, the SEGM payload after its offset 12; CRC."""
    body = b"\x8aSIc" + bytes([0x20, 8, 30, 3, 2, 1, 2, 0b11]) + struct.pack("<ff", 0.0, 10.0)
    body += bytes([0x00, 2]) + struct.pack("<ff", -1.0, 2.0) + struct.pack("<fBfB", 0.5, 1, 0.25, 0)
    return body + struct.pack("<I", zlib.crc32(body))


def test_compact_files_decode_to_their_sib_files_frames(tmp_path):
    sib, compact = doc_example_sib(), doc_example_compact()
    want = sibap.decode(sib)
    assert want.shape == (3, 2)
    assert sibap.decode(compact).tobytes() == want.tobytes()
    path = tmp_path / "doc.sibc"
    path.write_bytes(compact)
    assert sibap.decode(path).tobytes() == want.tobytes()
    h = sibap.read_header(compact)
    assert (h["frame_count"], h["source_dofs"], h["fdf"], h["version"]) == (3, 2, 1, "1.4")
    report = sibap.validate(compact)
    assert report["valid"] and report["container"] == "compact" and report["file_size"] == len(compact)
    # A byte changed under the CRC: BAD_CRC at the CRC, the last 4 bytes.
    bad = bytearray(compact)
    bad[6] ^= 1
    with pytest.raises(sibap.SibError) as info:
        sibap.decode(bytes(bad))
    assert (info.value.code, info.value.offset) == ("BAD_CRC", len(compact) - 4)
    report = sibap.validate(bytes(bad))
    assert not report["valid"] and report["expansion_bytes"] is None
    assert [(i["code"], i["offset"]) for i in report["issues"]] == [("BAD_CRC", len(compact) - 4)]


# ---------------------------------------------------------------------------------
# Motion files


def test_read_motion_asf_amc(walk20):
    amc, asf = walk20
    m = sibap.read_motion(amc, asf=asf)
    n, dofs = m["frames"].shape
    assert m["frames"].dtype == np.float32 and n == 20 and dofs == len(m["dof_names"]) == 62
    assert m["frame_rate"] == (120, 1)
    assert m["skeleton"]["convention"] == "Acclaim"
    names = [j["name"] for j in m["skeleton"]["joints"]]
    assert names[0] == "root" and "lfemur" in names
    assert m["bap_ids"] is None
    assert sibap.read_motion(amc, asf=asf, fps="60")["fps"] == 60.0
    assert sibap.read_motion(amc, asf=asf, fps=(30000, 1001))["frame_rate"] == (30000, 1001)


def test_read_motion_bvh_and_bap(corpus):
    b = sibap.read_motion(corpus / "bvh" / "Swagger.bvh")
    root = b["skeleton"]["joints"][0]
    assert b["skeleton"]["convention"] == "Bvh" and b["frames"].shape[1] == len(b["dof_names"]) and b["frames"].shape[0] > 1
    assert b["dof_names"][0].startswith(root["name"] + ".") and root["channels"]
    p = sibap.read_motion(corpus / "bap" / "yes.bap")
    assert p["frames"].shape[0] == 4 and p["bap_ids"] and len(p["bap_ids"]) == p["frames"].shape[1]
    assert p["skeleton"] is None
    with pytest.raises(ValueError, match="unknown motion file extension"):
        sibap.read_motion(SUITE / "manifest.json")


# ---------------------------------------------------------------------------------
# Round trips


def wave(n=240, dofs=6):
    t = np.arange(n, dtype=np.float64)[:, None] / 120.0
    return (30.0 * np.sin(2 * np.pi * (0.5 + np.arange(dofs)) * t / 2.0) + 5.0 * np.arange(dofs)).astype(np.float32)


@pytest.mark.parametrize("mode", ["predictive", "prefix", "improved", "paper"])
def test_round_trip_every_mode(mode):
    x = wave()
    data = sibap.encode(x, 120, max_def_cm=0.5, mode=mode)
    assert isinstance(data, bytes) and data[:4] == b"\x8aSIB"
    assert sibap.validate(data)["valid"]
    y = sibap.decode(data)
    assert y.shape == x.shape and y.dtype == np.float32
    # Without a skeleton DEF is the per-frame sum of value errors: each error is below it.
    assert np.abs(y - x).max() <= 0.5 + 1e-4
    assert len(data) < x.nbytes


def test_prefix_mode_decodes_to_the_predictive_frames():
    # Mode 3 codes mode 2's residuals: the same frames, bit for bit; the file says 1.4.
    x = wave()
    rans = sibap.encode(x, 120, max_def_cm=0.5, mode="predictive")
    prefix = sibap.encode(x, 120, max_def_cm=0.5, mode="prefix")
    assert prefix[16 + 1] == 4 and rans != prefix
    assert sibap.decode(prefix).tobytes() == sibap.decode(rans).tobytes()


def test_round_trip_with_a_skeleton_from_read_motion(walk20):
    amc, asf = walk20
    m = sibap.read_motion(amc, asf=asf)
    data = sibap.encode(m["frames"], m["frame_rate"], skeleton=m["skeleton"], max_def_cm=1.0, dof_names=m["dof_names"])
    y = sibap.decode(data)
    # Decoded frames are in source DOF order: the encoder may add or reorder columns.
    assert y.shape[0] == m["frames"].shape[0]
    assert sibap.read_header(data)["frame_rate"] == (120, 1)


def test_fixed_parameters_and_option_errors():
    x = wave(60, 3)
    y = sibap.decode(sibap.encode(x.astype(np.float64), 30, mode="improved", fdf=3, segment_frames=10, k=0))
    assert np.abs(y - x).max() < 1e-3  # every column float-coded, no sparsing
    with pytest.raises(ValueError, match="options of the 1.0 modes"):
        sibap.encode(x, 30, k=0)
    with pytest.raises(ValueError, match="unknown mode"):
        sibap.encode(x, 30, mode="zip")
    with pytest.raises(ValueError, match="2 dimensions"):
        sibap.encode(x[0], 30)
    with pytest.raises(ValueError, match="dof_names"):
        sibap.encode(x, 30, dof_names=["a"])
    with pytest.raises(ValueError):
        sibap.encode(x, 0)
    with pytest.raises(ValueError, match="not both"):
        sibap.encode(x, 30, max_def_cm=1, max_error_cm=1)


# ---------------------------------------------------------------------------------
# The example of docs/bindings-python.md, run as it is


def test_docs_example_runs(corpus, tmp_path, capsys):
    md = (REPO / "docs" / "bindings-python.md").read_text()
    after = md.split("<!-- tested example: crates/python/tests/test_sibap.py -->", 1)[1]
    code = after.split("```python\n", 1)[1].split("\n```", 1)[0]
    cwd = os.getcwd()
    os.chdir(REPO)
    try:
        exec(compile(code, "docs/bindings-python.md", "exec"), {})
    finally:
        os.chdir(cwd)
    out = capsys.readouterr().out
    assert "(25, 6) float32" in out and "TRUNCATED" in out and "True" in out
