"""The native model-file reader cannot be crashed: mutated and truncated model files with
valid checksums (a checksum protects against accidents, not against a malformed file) are
refused with a message naming the file and line, under AddressSanitizer and UBSan."""

from __future__ import annotations

import shutil
import subprocess
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import numpy as np
import pytest
from native_host import CC, SANITIZE, sanitizer_env

from fmu_src.native_build import NATIVE
from fmu_src.track_runtime.model_file import sealed

#: Values a mutation puts in place of a number: non-finite, huge, negative, zero, counts
#: far beyond the data.
NASTY = [
    "nan",
    "inf",
    "-inf",
    "1e308",
    "-1e308",
    "0",
    "-1",
    "-7",
    "3",
    "65",
    "100000",
    "2147483647",
    "-2147483648",
    "1e-320",
    "x",
    "",
]


HARNESSES = Path(__file__).resolve().parent / "native"
VEHICLE_NATIVE = Path(__file__).resolve().parent.parent / "vehicle_demo" / "native"


def _compile_harness(folder, which: str):
    """The fuzz harness ``fuzz_<which>.c`` compiled with the sanitizers into ``folder``."""
    exe = folder / f"fuzz_{which}"
    if which == "model":
        src = [NATIVE / f for f in ("curvetrack_hold.c", "curvetrack_model.c", "sealed_file.c")]
    else:
        src = [VEHICLE_NATIVE / "vehicle_model.c", NATIVE / "sealed_file.c"]
    cmd = [CC, "-std=c99", "-O1", *SANITIZE, f"-I{NATIVE}", f"-I{VEHICLE_NATIVE}"]
    cmd += [str(HARNESSES / f"fuzz_{which}.c"), *map(str, src), "-o", str(exe), "-lm"]
    subprocess.run(cmd, check=True, capture_output=True, text=True)
    return exe


@pytest.fixture(scope="module")
def harness(tmp_path_factory):
    """``harness(which)``: the sanitized harness of ``which`` ("model" or "vehicle"),
    compiled once per module (about 5 s each)."""
    built = {}

    def get(which: str = "model"):
        if which not in built:
            built[which] = _compile_harness(tmp_path_factory.mktemp(f"fuzz_{which}"), which)
        return built[which]

    return get


def mutate(lines: list[str], rng: np.random.Generator) -> list[str]:
    """One to three random edits of a model file's body lines (the crc32 line excluded)."""
    out = list(lines)
    for _ in range(int(rng.integers(1, 4))):
        if not out:
            break
        i = int(rng.integers(0, len(out)))
        op = int(rng.integers(0, 7))
        words = out[i].split(" ")
        if op == 0:  # a word replaced by a nasty value
            words[int(rng.integers(0, len(words)))] = NASTY[int(rng.integers(0, len(NASTY)))]
            out[i] = " ".join(words)
        elif op == 1:  # a line deleted
            del out[i]
        elif op == 2:  # a line repeated
            out.insert(i, out[i])
        elif op == 3:  # a line cut short
            out[i] = out[i][: int(rng.integers(0, len(out[i]) + 1))]
        elif op == 4:  # a word dropped or added
            if len(words) > 1 and rng.random() < 0.5:
                del words[int(rng.integers(0, len(words)))]
            else:
                words.insert(
                    int(rng.integers(0, len(words) + 1)), NASTY[int(rng.integers(0, len(NASTY)))]
                )
            out[i] = " ".join(words)
        elif op == 5:  # the file truncated
            out = out[:i]
        else:  # two lines swapped
            j = int(rng.integers(0, len(out)))
            out[i], out[j] = out[j], out[i]
    return out


def _fuzz(exe, seed_texts: list[str], n: int, tmp_path, seed: int) -> list[str]:
    """The harness's verdict on ``n`` mutations of ``seed_texts`` (in order), in batches of
    500 files: the next batch is written while the harness reads the previous ones (two
    at a time), each batch's folder removed once read."""
    rng = np.random.default_rng(seed)
    bodies = [t.rstrip("\n").split("\n")[:-1] for t in seed_texts]
    batch = 500

    def run(folder: Path, paths: list[str]) -> list[str]:
        res = subprocess.run(
            [str(exe), *paths], capture_output=True, text=True, env=sanitizer_env(), timeout=600
        )
        shutil.rmtree(folder)
        assert (
            res.returncode == 0
            and "ERROR: AddressSanitizer" not in res.stderr
            and "runtime error" not in res.stderr
        ), res.stderr[-3000:]
        lines = res.stdout.splitlines()
        assert len(lines) == len(paths), res.stderr[-2000:]
        return lines

    futures = []
    with ThreadPoolExecutor(max_workers=2) as pool:
        for b, first in enumerate(range(0, n, batch)):
            if len(futures) >= 2:
                futures[-2].result()  # at most two batches on disk and in flight
            folder = tmp_path / f"batch{b}"
            folder.mkdir()
            paths = []
            for k in range(first, min(n, first + batch)):
                p = folder / f"case{k - first}.txt"
                text = sealed(mutate(bodies[k % len(bodies)], rng))
                p.write_text(text, encoding="ascii", errors="replace")
                paths.append(str(p))
            futures.append(pool.submit(run, folder, paths))
        return [line for f in futures for line in f.result()]


@pytest.fixture(scope="module")
def model_texts(native_fmu, rolling_native_fmu):
    import zipfile

    from fmu_src.build import read_fmu_model  # noqa: F401 - the model files themselves

    texts = []
    for fmu in (native_fmu, rolling_native_fmu):
        with zipfile.ZipFile(fmu) as zf:
            texts.append(zf.read("resources/curvetrack_model.txt").decode("ascii"))
    return texts


def test_mutated_model_files_are_refused_not_crashed(harness, model_texts, tmp_path):
    """2,000 mutated model files (stationary and rolling; numbers replaced by NaN, inf,
    huge or negative values and absurd counts, lines deleted, repeated, cut, swapped, the
    file truncated), each resealed with a valid CRC-32: the reader and the track built on
    what it accepts run under ASan and UBSan with no report, and every refusal names the
    file and the line (or the end of the file, or its schema line). (The slow suite runs
    10⁵.)"""
    results = _fuzz(harness("model"), model_texts, 2000, tmp_path, seed=1)
    refused = [r for r in results if r.startswith("refused")]
    assert len(refused) > len(results) // 2  # the mutations mostly break the file
    where = ("line", "at its end", "schema")
    bad = [
        r
        for r in refused
        if "out of memory" not in r and not ("case" in r and any(w in r for w in where))
    ]
    assert not bad, bad[:5]


@pytest.mark.slow
def test_mutated_model_files_are_refused_not_crashed_1e5(harness, model_texts, tmp_path):
    """The same with 10⁵ mutated files (slow suite)."""
    _fuzz(harness("model"), model_texts, 100_000, tmp_path, seed=2)


@pytest.mark.parametrize(
    "edit, expect",
    [
        ("channels 16|+contacts 0.3 0.6 0.9 1.2 1.5 1.8 2.1 2.4", "second contacts record"),
        ("+channels 8", "second channels record"),
        ("radius_m nan", "bad radius at line"),
        ("fastener_spacing_m -0.6", "bad fastener spacing at line"),
    ],
    ids=["channels16-extra-contacts", "second-channels", "radius-nan", "negative-spacing"],
)
def test_crafted_model_files_are_refused(harness, model_texts, tmp_path, edit, expect):
    """The malformed files reported against the reader (a second contacts record with
    channels raised to 16, which crashed the host; a second channels record, which would
    outgrow every array sized by the first; a NaN radius, which was accepted; a negative
    spacing), resealed with a valid CRC-32, are refused naming the problem and the line."""
    body = model_texts[0].rstrip("\n").split("\n")[:-1]
    for part in edit.split("|"):
        if part.startswith("+"):
            key = part[1:].split(" ")[0]
            i = next(k for k, line in enumerate(body) if line.split(" ")[0] == key)
            body.insert(i + 1, part[1:])
        else:
            key = part.split(" ")[0]
            body = [part if line.split(" ")[0] == key else line for line in body]
    path = tmp_path / "crafted.txt"
    path.write_text(sealed(body), encoding="ascii")
    res = subprocess.run(
        [str(harness("model")), str(path)], capture_output=True, text=True, env=sanitizer_env()
    )
    assert res.returncode == 0 and res.stdout.startswith("refused"), res.stdout + res.stderr
    assert expect in res.stdout and "crafted.txt" in res.stdout


@pytest.mark.parametrize("how", ["rank-too-high", "not-orthonormal", "real-pole-complex-row",
                                 "before-weights"])
def test_bad_state_basis_is_refused_by_the_native_reader(harness, model_texts, tmp_path, how):
    """The state bases the Python reader refuses (`test_state_basis`), resealed, are
    refused by the native reader too, naming the record and the file: the C runtime
    relies on Q Qᴴ = I to realise x = Qᴴ z."""
    from test_state_basis import _basis_edit

    path = tmp_path / "basis.txt"
    path.write_text(_basis_edit(model_texts[0], how), encoding="ascii")
    res = subprocess.run(
        [str(harness("model")), str(path)], capture_output=True, text=True, env=sanitizer_env()
    )
    assert res.returncode == 0 and res.stdout.startswith("refused"), res.stdout + res.stderr
    assert "basis.txt" in res.stdout and "state_basis" in res.stdout.replace(
        "state basis", "state_basis"
    ), res.stdout


@pytest.fixture(scope="module")
def vehicle_texts():
    """The native vehicle's configuration files of every roughness type, on one and two
    rails."""
    import dataclasses

    from vehicle_demo.native_vehicle import config_text
    from vehicle_demo.scenario import builtin, load

    texts = [config_text(load(builtin(n))) for n in ("default", "sinusoid", "dipped_joint")]
    texts.append(config_text(dataclasses.replace(load(builtin("smooth_rail")), rails=2)))
    return texts


def test_mutated_vehicle_configurations_are_refused_not_crashed(harness, vehicle_texts, tmp_path):
    """2,000 mutated vehicle configurations (every roughness type, one and two rails),
    resealed: the reader and the vehicle built on what it accepts run under ASan and UBSan
    with no report, and every refusal names the file. (The slow suite runs 10⁵.)"""
    _check_vehicle_fuzz(_fuzz(harness("vehicle"), vehicle_texts, 2000, tmp_path, seed=3))


@pytest.mark.slow
def test_mutated_vehicle_configurations_are_refused_not_crashed_1e5(
    harness, vehicle_texts, tmp_path
):
    """The same with 10⁵ mutated configurations (slow suite)."""
    _check_vehicle_fuzz(_fuzz(harness("vehicle"), vehicle_texts, 100_000, tmp_path, seed=4))


def _check_vehicle_fuzz(results: list[str]) -> None:
    refused = [r for r in results if r.startswith("refused")]
    assert refused and all("case" in r for r in refused if "out of memory" not in r)
